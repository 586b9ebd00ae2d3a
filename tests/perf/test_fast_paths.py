"""Every fast path of the per-iteration step against the reference path it replaces.

The fast paths (joint origins from the world Jacobian, the per-coordinate obstacle pairs,
the bounding-box self-collision prefilter, the in-place objective assembly, the warm QP
backends) must give the reference's answer on random configurations and scenes; most are
bit for bit identical, the QP backends agree to their solver tolerance.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import qpsolvers

from fps_qp.geometry import (first_self_collision, link_obstacle_pairs, link_obstacle_pairs_reference,
                             segment_distances, self_collision_pairs)
from fps_qp.loop import LoopSettings, configuration_faults, configuration_faults_reference, run_loop
from fps_qp.methods.solvers import load_profile, solve_qp
from fps_qp.methods.warm import WARM_BACKENDS, make_warm_backend
from fps_qp.methods.wln import WeightedLeastNorm, total_objective, total_objective_reference
from fps_qp.limits import JointPositionLimit
from fps_qp.robot import Robot, bundled_urdf
from fps_qp.scene import Obstacle, Scene
from fps_qp.tasks import DampingTask, EndEffectorTask, JointLimitTask, ObstacleTask, StepInput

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


NON_PLANAR_URDF = """<robot name="twisted">
  <link name="base"/><link name="l1"/><link name="l2"/><link name="l3"/><link name="tip_link"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><origin xyz="0 0 0.1"/>
    <axis xyz="0 0 1"/><limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0.1 0 0"/>
    <axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
  <joint name="j3" type="revolute"><parent link="l2"/><child link="l3"/><origin xyz="0.1 0 0"/>
    <axis xyz="0 0 1"/><limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
  <joint name="tip" type="fixed"><parent link="l3"/><child link="tip_link"/><origin xyz="0.1 0 0"/></joint>
</robot>"""


# -- kinematics ------------------------------------------------------------------------------

@pytest.mark.parametrize("links", [1, 2, 3, 5, 20, 50])
def test_state_matches_pinocchio_placements(links: int, kernel_path: str) -> None:
    robot = chain(links)
    assert robot._parallel_axis is not None
    rng = np.random.default_rng(links)
    for _ in range(30):
        q = rng.uniform(robot.lower, robot.upper)
        fast, ref = robot.state(q), robot.state_reference(q)
        for name in ("q", "joint_points", "tip", "tip_jacobian", "jacobian_world", "support"):
            np.testing.assert_allclose(getattr(fast, name), getattr(ref, name), rtol=0, atol=1e-14, err_msg=name)


@pytest.mark.parametrize("name", ["planar_5link.urdf", "planar_20link.urdf"])
def test_state_of_bundled_urdfs_matches_reference(name: str, kernel_path: str) -> None:
    robot = Robot.from_urdf(bundled_urdf(name))
    rng = np.random.default_rng(7)
    for _ in range(20):
        q = rng.uniform(robot.lower, robot.upper)
        fast, ref = robot.state(q), robot.state_reference(q)
        np.testing.assert_allclose(fast.joint_points, ref.joint_points, rtol=0, atol=1e-14)
        np.testing.assert_allclose(fast.tip_jacobian, ref.tip_jacobian, rtol=0, atol=1e-14)


RAISED_URDF = """<robot name="raised">
  <link name="base"/><link name="l1"/><link name="l2"/><link name="tip_link"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><origin xyz="0.01 0.02 0.3"/>
    <axis xyz="0 0 1"/><limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0.1 0.01 0.05"/>
    <axis xyz="0 0 1"/><limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
  <joint name="tip" type="fixed"><parent link="l2"/><child link="tip_link"/><origin xyz="0.1 0 0.02"/></joint>
</robot>"""


def test_raised_parallel_axis_arm_matches_reference(kernel_path: str) -> None:
    robot = Robot.from_urdf_string(RAISED_URDF)
    assert robot._parallel_axis is not None
    rng = np.random.default_rng(5)
    for _ in range(30):
        q = rng.uniform(robot.lower, robot.upper)
        fast, ref = robot.state(q), robot.state_reference(q)
        np.testing.assert_allclose(fast.joint_points, ref.joint_points, rtol=0, atol=1e-15)
        np.testing.assert_allclose(fast.tip_jacobian, ref.tip_jacobian, rtol=0, atol=1e-15)


def test_non_parallel_axes_use_the_reference_path() -> None:
    robot = Robot.from_urdf_string(NON_PLANAR_URDF)
    assert robot._parallel_axis is None
    q = np.array([0.3, -0.7, 1.1])
    np.testing.assert_array_equal(robot.state(q).joint_points, robot.state_reference(q).joint_points)


def test_state_does_not_alias_the_callers_q() -> None:
    robot = chain(5)
    q = np.full(5, 0.1)
    state = robot.state(q)
    q[:] = 9.0
    assert np.all(state.q == 0.1)


# -- geometry and checks ---------------------------------------------------------------------

def test_obstacle_pairs_match_reference_bit_for_bit(kernel_path: str) -> None:
    rng = np.random.default_rng(0)
    for trial in range(400):
        n = int(rng.integers(1, 21))
        robot = chain(n)
        scene = random_scene(rng, int(rng.integers(0, 7)))
        state = robot.state(rng.uniform(robot.lower, robot.upper))
        fast, ref = link_obstacle_pairs(state, scene), link_obstacle_pairs_reference(state, scene)
        for name in ("link", "obstacle", "point", "normal", "clearance"):
            np.testing.assert_array_equal(getattr(fast, name), getattr(ref, name), err_msg=name)


def test_obstacle_pairs_follow_a_changed_scene(kernel_path: str) -> None:
    robot = chain(5)
    state = robot.state(np.zeros(5))
    a = Scene(goal=np.zeros(2), obstacles=(Obstacle([0.1, 0.05], 0.01),))
    b = Scene(goal=np.zeros(2), obstacles=(Obstacle([0.2, -0.05], 0.02), Obstacle([0.0, 0.3], 0.01)))
    for scene in (a, b, a):
        np.testing.assert_array_equal(link_obstacle_pairs(state, scene).clearance,
                                      link_obstacle_pairs_reference(state, scene).clearance)


def folded_configurations(n: int, rng: np.random.Generator, count: int) -> list[np.ndarray]:
    """Configurations at multiples of 90 and 180 degrees: links that touch or overlap exactly."""
    steps = np.radians([0.0, 90.0, -90.0, 178.0, -178.0, 179.0])
    return [rng.choice(steps, n) for _ in range(count)]


@pytest.mark.parametrize("links", [3, 4, 5, 8, 20])
def test_configuration_faults_match_reference(links: int, kernel_path: str) -> None:
    robot = chain(links)
    rng = np.random.default_rng(links)
    configs = [rng.uniform(robot.lower, robot.upper) for _ in range(300)] + folded_configurations(links, rng, 200)
    hits = 0
    for q in configs:
        scene = random_scene(rng, int(rng.integers(0, 4)))
        state = robot.state(q)
        pairs = link_obstacle_pairs(state, scene)
        fast = configuration_faults(robot, state, pairs)
        assert fast == configuration_faults_reference(robot, state, pairs)
        hits += fast is not None and fast[0] == "self_collision"
    assert hits > 0   # the comparison saw self-collisions, not only clear configurations


def test_first_self_collision_matches_every_pair_distance_in_3d(kernel_path: str) -> None:
    rng = np.random.default_rng(3)
    for _ in range(500):
        n = int(rng.integers(3, 12))
        pts = np.cumsum(rng.normal(0, 0.1, (n + 1, 3)), axis=0)
        if rng.random() < 0.3:
            pts[:, 2] = 0.0
        if rng.random() < 0.3:   # snap to a grid: exact touches and collinear overlaps
            pts = np.round(pts * 10) / 10
        i, j = self_collision_pairs(n)
        dist = segment_distances(pts[:-1][i], pts[1:][i], pts[:-1][j], pts[1:][j])
        hit = np.flatnonzero(dist <= 1e-9)
        expected = (int(i[hit[0]]), int(j[hit[0]])) if hit.size else None
        assert first_self_collision(pts[:-1], pts[1:]) == expected


# -- assembly --------------------------------------------------------------------------------

def test_in_place_objective_matches_reference(kernel_path: str) -> None:
    rng = np.random.default_rng(1)
    for _ in range(300):
        n = int(rng.integers(1, 21))
        robot = Robot.planar_chain(n, 0.335 / n, 100.0) if n not in (5, 20) else chain(n)
        q = rng.uniform(robot.lower, robot.upper)
        scene = random_scene(rng, int(rng.integers(0, 6)), influence=float(rng.choice([0.0, 0.02, 0.1])))
        state = robot.state(q)
        error = rng.normal(0, 0.01, 2)
        step = StepInput(state=state, pairs=link_obstacle_pairs(state, scene), task_jacobian=state.tip_jacobian[:2],
                         error=error, xdot=10 * error, xdot_feedforward=np.zeros(2), dt=0.01,
                         influence_distance=scene.obstacle_influence)
        tasks = [EndEffectorTask(1e5), ObstacleTask(2e7),
                 JointLimitTask(50, robot.lower, robot.upper, np.radians(10)), DampingTask(50)]
        fast, ref = total_objective(tasks, step), total_objective_reference(tasks, step)
        np.testing.assert_allclose(fast.H, ref.H, rtol=1e-13, atol=1e-9)
        np.testing.assert_allclose(fast.c, ref.c, rtol=1e-13, atol=1e-12)


def test_fused_objective_matches_reference() -> None:
    from fps_qp.tasks import fused

    if not fused.COMPILED:
        pytest.skip("numba not installed (or FPS_QP_NUMBA=0): no fused kernel")
    rng = np.random.default_rng(11)
    for trial in range(300):
        n = int(rng.integers(1, 21))
        robot = chain(n)
        q = rng.uniform(0.7 * robot.lower, 0.7 * robot.upper)
        if trial % 3 == 0:   # some joints inside the joint-limit ramp
            q[rng.random(n) < 0.5] = robot.upper[0] * 0.99
        scene = random_scene(rng, int(rng.integers(0, 6)), influence=float(rng.choice([0.0, 0.02, 0.1])))
        state = robot.state(q)
        error = rng.normal(0, 0.01, 2)
        step = StepInput(state=state, pairs=link_obstacle_pairs(state, scene), task_jacobian=state.tip_jacobian[:2],
                         error=error, xdot=10 * error, xdot_feedforward=np.zeros(2), dt=0.01,
                         influence_distance=scene.obstacle_influence)
        tasks = [EndEffectorTask(1e5), ObstacleTask(2e7),
                 JointLimitTask(50, robot.lower, robot.upper, np.radians(10)), DampingTask(50)]
        subset = [t for t in tasks if rng.random() < 0.8] if trial % 4 == 1 else tasks
        got = fused.fused_objective(subset, step)
        ref = total_objective_reference(subset, step)
        scale = max(np.abs(ref.H).max(), 1.0)
        np.testing.assert_allclose(got.H, ref.H, rtol=0, atol=1e-14 * scale)
        np.testing.assert_allclose(got.c, ref.c, rtol=0, atol=1e-14 * max(np.abs(ref.c).max(), 1.0))


def test_fused_objective_declines_what_it_does_not_know(arm5: Robot, scene: Scene) -> None:
    from fps_qp.tasks import fused
    from fps_qp.tasks.base import Objective, Task

    class Custom(Task):
        def compute_qp_objective(self, step):
            return Objective(np.eye(step.state.q.size), np.ones(step.state.q.size))

    state = arm5.state(np.full(5, 0.2))
    step = StepInput(state=state, pairs=link_obstacle_pairs(state, scene), task_jacobian=state.tip_jacobian[:2],
                     error=np.zeros(2), xdot=np.zeros(2), xdot_feedforward=np.zeros(2), dt=0.01,
                     influence_distance=0.02)
    assert fused.fused_objective([EndEffectorTask(1.0), Custom(1.0)], step) is None
    assert fused.fused_objective([DampingTask(1.0), DampingTask(2.0)], step) is None
    # total_objective then falls back to the per-task sums.
    np.testing.assert_array_equal(total_objective([DampingTask(1.0), Custom(1.0)], step).H, 2 * np.eye(5))


def test_rows_of_matches_select_rows(kernel_path: str) -> None:
    rng = np.random.default_rng(2)
    robot = chain(8)
    for _ in range(100):
        state = robot.state(rng.uniform(robot.lower, robot.upper))
        pairs = link_obstacle_pairs(state, random_scene(rng, 4))
        mask = rng.random(len(pairs)) < 0.5
        for rows in ((0, 1), (0, 1, 2)):
            np.testing.assert_allclose(pairs.rows_of(np.flatnonzero(mask), state, rows),
                                       pairs.select(mask).rows(state, rows), rtol=1e-13, atol=1e-15)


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
        tasks = [EndEffectorTask(1e5), ObstacleTask(2e7),
                 JointLimitTask(50, arm5.lower, arm5.upper, np.radians(10)), DampingTask(50)]
        method = WeightedLeastNorm(tasks, profile, position_limit=JointPositionLimit(arm5.lower, arm5.upper))
        outcomes.append(run_loop(arm5, scene, path, np.zeros(5), method, LoopSettings(max_iterations=3000)))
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


@pytest.mark.parametrize("rows", [(0, 1), (0, 1, 2), (1,)])
def test_tip_jacobian_derivatives_match_np_cross(rows: tuple[int, ...]) -> None:
    from fps_qp.methods.potential import tip_jacobian_derivatives, tip_jacobian_derivatives_reference

    rng = np.random.default_rng(12)
    for _ in range(50):
        robot = chain(int(rng.integers(1, 21)))
        state = robot.state(rng.uniform(robot.lower, robot.upper))
        m = len(rows)
        step = StepInput(state=state, pairs=link_obstacle_pairs(state, Scene(goal=np.zeros(2))),
                         task_jacobian=state.tip_jacobian[list(rows)], error=np.zeros(m), xdot=np.zeros(m),
                         xdot_feedforward=np.zeros(m), dt=0.01, influence_distance=0.02, task_rows=rows)
        np.testing.assert_array_equal(tip_jacobian_derivatives(step), tip_jacobian_derivatives_reference(step))
