"""The tasks' compiled kernels and the methods' fast solver paths against independent references.

Each built-in task writes its term of Eq. (19) once, as a kernel; here the kernel (compiled,
and the same code interpreted) is held to the term written from the equations in numpy
(:mod:`tests.reference_objective`), on planar chains and on the Panda, for position and pose
tasks with per-axis weights. The warm QP backends are held to ``qpsolvers.solve_qp``.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import qpsolvers

import fps_qp
from fps_qp.compiled import COMPILED
from fps_qp.controller import Controller
from fps_qp.geometry import link_obstacle_pairs
from fps_qp.limits import JointPositionLimit
from fps_qp.loop import LoopSettings, run_loop
from fps_qp.methods.potential import tip_jacobian_derivatives
from fps_qp.methods.solvers import load_profile, solve_qp
from fps_qp.methods.warm import WARM_BACKENDS, make_warm_backend
from fps_qp.methods.wln import WeightedLeastNorm
from fps_qp.robot import Robot
from fps_qp.scene import Obstacle, Scene
from fps_qp.task_space import TaskSpace
from fps_qp.tasks import DampingTask, EndEffectorTask, JointLimitTask, Objective, ObstacleTask, Task, Tick
from fps_qp.tasks import assemble_objective, damping, joint_limits, obstacles, primary

from ..conftest import EXPERIMENTS
from .conftest import interpret_kernels
from ..reference_objective import objective_reference, term_reference

WARM = [name for name in sorted(WARM_BACKENDS) if name in qpsolvers.available_solvers]
# How closely a warm backend's step matches qpsolvers.solve_qp on the same problem (relative).
WARM_RTOL = {"daqp": 1e-9, "osqp": 1e-5}
_ROBOTS: dict[int, Robot] = {}


def chain(n: int) -> Robot:
    if n not in _ROBOTS:
        _ROBOTS[n] = Robot.planar_chain(n, 0.335 / n, 179.0)
    return _ROBOTS[n]


def random_scene(rng: np.random.Generator, k: int, influence: float = 0.04) -> Scene:
    return Scene(goal=np.zeros(2), obstacles=tuple(Obstacle(rng.uniform(-0.3, 0.3, 2), rng.uniform(0.005, 0.05))
                                                   for _ in range(k)), obstacle_influence=influence)


def paper_tasks(robot: Robot, space: TaskSpace, rng: np.random.Generator, influence: float) -> list[Task]:
    axes = rng.uniform(0.2, 3.0, space.dim) if rng.random() < 0.5 else None
    return [EndEffectorTask(1e5, space, axes, gain=float(rng.uniform(1, 20)), max_tip_speed=float(rng.uniform(0.01, 1))),
            ObstacleTask(2e7, influence),
            JointLimitTask(50, robot.lower, robot.upper, np.radians(10)), DampingTask(50)]


def _planar_cases(count: int):
    rng = np.random.default_rng(1)
    for trial in range(count):
        n = int(rng.integers(1, 21))
        robot = chain(n)
        q = rng.uniform(0.9 * robot.lower, 0.9 * robot.upper)
        if trial % 3 == 0:   # some joints inside the joint-limit ramp
            q[rng.random(n) < 0.5] = robot.upper[0] * 0.99
        scene = random_scene(rng, int(rng.integers(0, 6)), influence=float(rng.choice([0.0, 0.02, 0.1])))
        state = robot.state(q)
        tasks = paper_tasks(robot, TaskSpace("planar"), rng, scene.obstacle_influence)
        tasks[0].set_target(state.tip[:2] + rng.normal(0, 0.02, 2))
        yield Tick(state, link_obstacle_pairs(state, scene), 0.01), tasks


def _panda_cases(count: int):
    rng = np.random.default_rng(5)
    controller = Controller.from_config(fps_qp.load_config(EXPERIMENTS / "panda_spheres.yaml"))
    robot = controller.robot
    for trial in range(count):
        kind = ("position", "pose")[trial % 2]
        q = np.clip(controller.q0 + rng.normal(0, 0.6, robot.n), robot.lower, robot.upper)
        here = controller.evaluate(q)
        space = TaskSpace(kind)
        tasks = paper_tasks(robot, space, rng, float(rng.choice([0.05, 0.3])))
        target = space.measure(here.state)
        target[:3] += rng.normal(0, 0.03, 3)
        if kind == "pose":
            target[3:] = fps_qp.task_space.quaternion_of(
                fps_qp.task_space.rotation_of(target[3:]) @ fps_qp.task_space.rotation_of(
                    np.r_[rng.normal(0, 0.2, 3), 1.0]))
        tasks[0].set_target(target)
        yield Tick(here.state, here.pairs, 0.01), tasks


@pytest.mark.parametrize("cases", [_planar_cases(200), _panda_cases(40)], ids=["planar", "panda"])
def test_task_kernels_match_the_equations(cases) -> None:
    for tick, tasks in cases:
        for task in tasks:
            got = task.compute_qp_objective(tick)
            H_ref, c_ref = term_reference(task, tick)
            scale = max(np.abs(H_ref).max(), 1.0)
            np.testing.assert_allclose(got.H, H_ref, rtol=0, atol=1e-12 * scale, err_msg=type(task).__name__)
            np.testing.assert_allclose(got.c, c_ref, rtol=0, atol=1e-12 * max(np.abs(c_ref).max(), 1.0))
        H, c = assemble_objective(tasks, tick)
        H_ref, c_ref = objective_reference(tasks, tick)
        np.testing.assert_allclose(H, H_ref, rtol=0, atol=1e-12 * max(np.abs(H_ref).max(), 1.0))


@pytest.mark.skipif(not COMPILED, reason="numba not installed (or FPS_QP_NUMBA=0): nothing compiled")
def test_compiled_kernels_match_their_own_python(monkeypatch) -> None:
    # The same source, run by the interpreter: the no-numba path is the compiled one's code.
    cases = list(_planar_cases(60)) + list(_panda_cases(10))
    fast = [assemble_objective(tasks, tick) for tick, tasks in cases]
    interpret_kernels(monkeypatch, primary, obstacles, joint_limits, damping)
    assert not hasattr(primary.primary_terms, "py_func")
    for (tick, tasks), (H, c) in zip(cases, fast):
        H_py, c_py = assemble_objective(tasks, tick)
        np.testing.assert_allclose(H_py, H, rtol=1e-14, atol=1e-14 * max(np.abs(H).max(), 1.0))
        np.testing.assert_allclose(c_py, c, rtol=1e-14, atol=1e-14 * max(np.abs(c).max(), 1.0))


def test_a_task_without_a_kernel_takes_the_generic_path(arm5: Robot, scene: Scene) -> None:
    class Custom(Task):
        def compute_qp_objective(self, tick):
            return Objective(self.weight * np.eye(tick.n), np.ones(tick.n))

    state = arm5.state(np.full(5, 0.2))
    tick = Tick(state, link_obstacle_pairs(state, scene), 0.01)
    H, c = assemble_objective([DampingTask(1.0), Custom(2.0)], tick)
    np.testing.assert_array_equal(H, 3 * np.eye(5))
    np.testing.assert_array_equal(c, np.ones(5))


# -- warm QP backends ------------------------------------------------------------------------

def random_qp(rng: np.random.Generator, n: int, mode: int):
    A = rng.normal(size=(n, n))
    H = A @ A.T + 0.1 * np.eye(n)
    c = 10 * rng.normal(size=n)
    lb, ub = -np.abs(rng.normal(size=n)), np.abs(rng.normal(size=n))
    G = h = None
    if mode in (2, 3):
        G, h = rng.normal(size=(2, n)), np.abs(rng.normal(size=2))
    if mode in (0, 2):
        lb = ub = None
    return H, c, G, h, lb, ub


@pytest.mark.parametrize("name", WARM)
def test_warm_backend_matches_solve_qp(name: str) -> None:
    profile = load_profile(name)
    warm = make_warm_backend(name, profile.settings)
    rng = np.random.default_rng(4)
    for k in range(160):
        n = (5, 20)[k % 2]
        problem = random_qp(rng, n, (k // 10) % 4)   # shapes change every ten problems
        expected = solve_qp(profile, *problem)
        got = warm.solve(*problem)
        np.testing.assert_allclose(got, expected, rtol=WARM_RTOL[name], atol=WARM_RTOL[name] * np.abs(expected).max())


@pytest.mark.parametrize("name", WARM)
def test_warm_wln_loop_matches_cold(name: str, arm5: Robot) -> None:
    scene = Scene(goal=np.array([0.002, 0.14]), obstacles=(Obstacle([0.17, 0.085], 0.012),), obstacle_influence=0.02)
    path = np.array([[0.3, 0.08], [0.2, 0.15], [0.002, 0.14]])
    outcomes = []
    for warm in (False, True):
        profile = dataclasses.replace(load_profile(name), warm=warm)
        tasks = [EndEffectorTask(1e5), ObstacleTask(2e7, scene.obstacle_influence),
                 JointLimitTask(50, arm5.lower, arm5.upper, np.radians(10)), DampingTask(50)]
        controller = Controller(arm5, scene, tasks, [JointPositionLimit(arm5.lower, arm5.upper)],
                                WeightedLeastNorm(profile))
        outcomes.append(run_loop(controller, path, LoopSettings(max_iterations=3000)))
    cold, warm = outcomes
    assert cold.reason_code == warm.reason_code
    assert cold.iterations == warm.iterations
    np.testing.assert_allclose(warm.trajectory_q, cold.trajectory_q, rtol=0, atol=100 * WARM_RTOL[name])


def test_warm_key_in_profile(tmp_path, monkeypatch) -> None:
    from fps_qp.errors import ConfigError
    from fps_qp.methods import solvers

    monkeypatch.setattr(solvers, "_PROFILES", tmp_path)
    name = WARM[0] if WARM else pytest.skip("no warm backend installed")
    (tmp_path / f"{name}.yaml").write_text("warm: true\n")
    assert solvers.load_profile(name).warm is True
    (tmp_path / f"{name}.yaml").write_text("warm: maybe\n")
    with pytest.raises(ConfigError):
        solvers.load_profile(name)
    others = [s for s in qpsolvers.available_solvers if s not in WARM_BACKENDS]
    if others:
        (tmp_path / f"{others[0]}.yaml").write_text("warm: true\n")
        with pytest.raises(ConfigError, match="no warm path"):
            solvers.load_profile(others[0])


def test_closed_form_solve_matches_numpy() -> None:
    from fps_qp.errors import NoSolutionFound
    from fps_qp.methods.wln import solve_closed_form

    rng = np.random.default_rng(9)
    for n in (1, 2, 5, 20, 50):
        A = rng.normal(size=(n, n))
        H = A @ A.T + np.eye(n)
        c = rng.normal(size=n)
        np.testing.assert_allclose(solve_closed_form(H, c), np.linalg.solve(H, c), rtol=1e-12, atol=1e-14)
    with pytest.raises(NoSolutionFound, match="singular"):
        solve_closed_form(np.zeros((3, 3)), np.ones(3))


def test_daqp_direct_call_is_the_qpsolvers_step_bit_for_bit() -> None:
    if "daqp" not in WARM:
        pytest.skip("daqp not installed")
    profile = load_profile("daqp")
    warm = make_warm_backend("daqp", profile.settings)
    rng = np.random.default_rng(10)
    for k in range(40):
        problem = random_qp(rng, 8, k % 4)
        np.testing.assert_array_equal(warm.solve(*problem), solve_qp(profile, *problem))


def _tip_jacobian_derivatives_reference(state, rows) -> np.ndarray:
    """``dJ/dq`` with ``np.cross`` on all three rows, then the task rows picked."""
    jac = state.tip_jacobian
    omega = state.jacobian_world[3:]
    n = jac.shape[1]
    idx = np.arange(n)
    lo, hi = np.minimum.outer(idx, idx), np.maximum.outer(idx, idx)
    d = np.cross(omega.T[lo], jac.T[hi])         # (k, j, 3)
    return np.transpose(d, (0, 2, 1))[:, list(rows), :]


@pytest.mark.parametrize("rows", [(0, 1), (0, 1, 2), (1,)])
def test_tip_jacobian_derivatives_match_np_cross(rows: tuple[int, ...]) -> None:
    rng = np.random.default_rng(12)
    for _ in range(50):
        robot = chain(int(rng.integers(1, 21)))
        state = robot.state(rng.uniform(robot.lower, robot.upper))
        np.testing.assert_array_equal(tip_jacobian_derivatives(state, rows), _tip_jacobian_derivatives_reference(state, rows))
