"""The controller's fast tick (``fast_tick.py``) is the general path's bit for bit.

Kernel by kernel: ``surely_finite_sum`` never contradicts ``numpy.add.reduce`` (special
values, overflowing sums); ``advance_kernel`` is the singular check, ``Robot.integrate`` and
the finite checks on random ticks; ``FastTick.evaluate`` is ``Robot.state``, the capsule
pairs, ``numpy.minimum.reduce`` of their clearances and the chain's self-collision check on
random configurations of planar arms, the Panda, the UR5 and the Kinova (continuous joints)
among random spheres and cylinders, with and without link radii, compared as int64 bit
patterns. Then whole runs with the fast tick and with it switched off: the same
trajectory, clearances, faults (a collision, a self-collision, a non-finite velocity) and
escapes. Pieces that are not the built-in ones take the general path. Without numba there
is no fast tick (the interpreted kernels are still held to numpy here).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import fps_qp
from fps_qp import fast_tick, tracking
from fps_qp.compiled import COMPILED, interpreted
from fps_qp.faults import CapsulePairs, capsule_pairs
from fps_qp.geometry import first_chain_self_collision, link_obstacle_pairs, scene_arrays
from fps_qp.robot import Robot
from fps_qp.scene import Obstacle, Scene
from fps_qp.singular import SINGULAR_COSINE, SingularEscape, singular_cosine
from fps_qp.methods.wln import WeightedLeastNorm
from fps_qp.tasks import DampingTask, EndEffectorTask
from fps_qp.task_space import TaskSpace

from ..conftest import EXPERIMENTS, REPO

needs_numba = pytest.mark.skipif(not COMPILED, reason="numba not installed (or FPS_QP_NUMBA=0): no fast tick")


def bits(a) -> tuple:
    a = np.ascontiguousarray(a, dtype=np.float64)
    return a.shape, a.view(np.int64).tobytes()


# -- surely_finite_sum and advance_kernel ------------------------------------------------------

HUGE = [1.7976931348623157e308, -1.7976931348623157e308, 1e308, 9e307, 4e307]
SPECIAL = [0.0, -0.0, np.inf, -np.inf, np.nan, 5e-324, 1.0, -3.5, 1e300] + HUGE


@pytest.mark.parametrize("kernel", [fast_tick.surely_finite_sum, interpreted(fast_tick.surely_finite_sum)])
def test_the_finite_check_never_contradicts_numpys_sum(kernel) -> None:
    rng = np.random.default_rng(1)
    answers = {0: 0, 1: 0, -1: 0}
    for _ in range(3000):
        n = int(rng.integers(1, 12))
        v = rng.normal(size=n) * 10.0 ** rng.integers(-3, 4)
        for k in range(n):
            if rng.random() < 0.25:
                v[k] = SPECIAL[int(rng.integers(len(SPECIAL)))]
        with np.errstate(all="ignore"):
            finite = math.isfinite(np.add.reduce(v))
        answer = int(kernel(v))
        answers[answer] += 1
        if answer == 1:
            assert finite, v
        elif answer == 0:
            assert not finite, v
        else:
            assert np.all(np.isfinite(v)) and np.max(np.abs(v)) >= 0.5 * np.finfo(float).max / n, v
    assert min(answers.values()) >= 100, answers
    overflow = np.array([1.7976931348623157e308, 1.7976931348623157e308])   # finite values, an infinite sum
    assert int(kernel(overflow)) == -1


def _advance_reference(q, qdot, dt, J, rows, axes, error, check_singular):
    """What Controller._advance decides without an escape: (done, q_next)."""
    with np.errstate(all="ignore"):
        if not math.isfinite(np.add.reduce(qdot)):
            return False, None
        # SingularEscape.resolve integrates without an escape only above the threshold: a
        # NaN cosine (squares that overflow) is singular there
        if check_singular and not interpreted(singular_cosine)(np.ascontiguousarray(J[:rows]), axes, error) \
                > SINGULAR_COSINE:
            return False, None
        q_next = q + qdot * dt
        return math.isfinite(np.add.reduce(q_next)), q_next


@pytest.mark.parametrize("kernel", [fast_tick.advance_kernel, interpreted(fast_tick.advance_kernel)])
def test_the_advance_kernel_is_the_general_paths(kernel) -> None:
    rng = np.random.default_rng(2)
    seen = {"done": 0, "unsure": 0, "singular": 0, "not finite": 0}
    for trial in range(3000):
        n = int(rng.integers(1, 21))
        rows = int(rng.integers(2, 4))
        q = rng.uniform(-3, 3, n)
        qdot = rng.normal(size=n) * 10.0 ** rng.integers(-8, 3)
        if rng.random() < 0.05:
            qdot[int(rng.integers(n))] = [np.nan, np.inf, 1e308][int(rng.integers(3))]
        dt = float(rng.choice([1e-3, 0.01, 0.02, 0.2, 1e300 if rng.random() < 0.1 else 0.01]))
        J = rng.normal(size=(3, n))
        error = rng.normal(size=rows) * 10.0 ** rng.integers(-6, 0)
        axes = rng.uniform(0.1, 2.0, rows)
        if rng.random() < 0.2:   # an error the Jacobian cannot see: J^T A e = 0 (up to rounding)
            w = axes * error
            J[:rows] -= np.outer(w, w @ J[:rows]) / (w @ w)
        check = bool(rng.random() < 0.8)
        with np.errstate(all="ignore"):
            done, q_next = kernel(q, qdot, dt, J, rows, axes, error, check)
        expected_done, expected = _advance_reference(q, qdot, dt, J, rows, axes, error, check)
        if done:
            assert expected_done and bits(q_next) == bits(expected), trial
            seen["done"] += 1
        elif expected_done:   # the kernel could not tell (a sum near the float range): not a contradiction
            unsure = interpreted(fast_tick.surely_finite_sum)
            assert unsure(qdot) == -1 or unsure(expected) == -1, trial
            seen["unsure"] += 1
        elif expected is None and math.isfinite(np.add.reduce(qdot)):
            seen["singular"] += 1
        else:
            seen["not finite"] += 1
    assert min(seen.values()) >= 20, seen


# -- the evaluation kernel ---------------------------------------------------------------------

def _panda() -> Robot:
    return fps_qp.Controller.from_config(fps_qp.load_config(EXPERIMENTS / "panda_spheres.yaml")).robot


ARMS = {"planar5": lambda: Robot.planar_chain(5, 0.067, 100.0), "planar20": lambda: Robot.planar_chain(20, 0.01675),
        "panda": _panda, "ur5": lambda: Robot.from_example_robot_data("ur5"),
        "kinova": lambda: Robot.from_example_robot_data("kinova")}
_ARMS: dict[str, Robot] = {}


def arm(name: str) -> Robot:
    if name not in _ARMS:
        _ARMS[name] = ARMS[name]()
    return _ARMS[name]


def _configuration(rng, robot: Robot) -> np.ndarray:
    lower = np.where(np.isfinite(robot.lower), robot.lower, -np.pi)
    upper = np.where(np.isfinite(robot.upper), robot.upper, np.pi)
    return rng.uniform(lower, upper)


def _scene(rng, robot: Robot, state) -> Scene:
    """Spheres or cylinders beside (some inside) the links; none, sometimes."""
    count = int(rng.choice([0, 1, 3, 6]))
    obstacles = []
    planar = robot.is_planar
    for _ in range(count):
        i = int(rng.integers(robot.n))
        centre = state.joint_points[i] + rng.uniform(0, 1) * (state.joint_points[i + 1] - state.joint_points[i])
        centre = centre + rng.normal(scale=0.05, size=3)
        radius = float(rng.uniform(0.005, 0.05))
        if planar or rng.random() < 0.3:
            obstacles.append(Obstacle(centre[:2], radius))
        else:
            obstacles.append(Obstacle(centre, radius, shape="sphere"))
    return Scene(goal=state.tip[:2] if planar else state.tip, obstacles=tuple(obstacles))


def _same_evaluation(robot: Robot, scene: Scene, q: np.ndarray, check_self: bool) -> dict:
    pairs_of = capsule_pairs(robot, scene)
    fast = fast_tick.FastTick(robot, pairs_of, EndEffectorTask(1.0), SingularEscape())
    assert fast.evaluates
    buffer, obstacles, smallest, hit = fast.evaluate(np.array(q, dtype=float), check_self)
    state, pairs = fast.state_of(np.array(q, dtype=float), buffer, obstacles), fast.pairs_of(buffer, obstacles)
    expected_state = robot.state(q)
    assert bits(fast.tip(buffer)) == bits(expected_state.tip)
    assert bits(fast.tip_jacobian(buffer)) == bits(expected_state.tip_jacobian)
    for field in ("q", "joint_points", "tip", "tip_jacobian", "jacobian_world", "tip_rotation"):
        assert bits(getattr(state, field)) == bits(getattr(expected_state, field)), field
        assert getattr(state, field).flags.c_contiguous == getattr(expected_state, field).flags.c_contiguous
    assert state.support is expected_state.support
    expected = pairs_of(expected_state)
    assert len(pairs) == len(expected)
    for field in ("link", "obstacle", "point", "normal", "clearance"):
        assert np.asarray(getattr(pairs, field)).dtype == np.asarray(getattr(expected, field)).dtype
        assert bits(getattr(pairs, field)) == bits(getattr(expected, field)), field
    if len(expected):
        assert bits(smallest) == bits(float(np.minimum.reduce(expected.clearance)))
    else:
        assert smallest is None
    starts, ends = robot.solid_link_ends
    if check_self and robot.n >= 3 and starts.size >= 3:
        reference = first_chain_self_collision(expected_state.joint_points, starts, ends)
        assert hit == (reference if reference is not None else (-1, -1))
    else:
        assert hit is None
    return {"pairs": len(expected), "inside": int(len(expected) and smallest < 0), "hit": int(bool(hit and hit[0] >= 0))}


@needs_numba
@pytest.mark.parametrize("name", list(ARMS))
def test_the_evaluation_is_the_state_and_the_pairs(name: str) -> None:
    robot = arm(name)
    rng = np.random.default_rng(len(name))
    seen = {"pairs": 0, "inside": 0, "hit": 0}
    radii = robot.link_radii.copy()
    try:
        for trial in range(150):
            robot.link_radii = radii if trial % 3 else rng.uniform(0.0, 0.05, robot.n)
            q = _configuration(rng, robot)
            if trial % 10 == 0:   # folded onto itself: links crossing
                q = np.where(np.isfinite(robot.upper), robot.upper, np.pi) * rng.choice([-1, 1], robot.n)
            scene = _scene(rng, robot, robot.state(q))
            for key, value in _same_evaluation(robot, scene, q, bool(trial % 4)).items():
                seen[key] += value
    finally:
        robot.link_radii = radii
    assert seen["pairs"] > 100 and seen["inside"] >= 3, seen


@needs_numba
@settings(max_examples=40, deadline=None)
@given(name=st.sampled_from(list(ARMS)), seed=st.integers(0, 2**32 - 1))
def test_hypothesis_evaluations_are_the_state_and_the_pairs(name: str, seed: int) -> None:
    robot = arm(name)
    rng = np.random.default_rng(seed)
    q = _configuration(rng, robot)
    _same_evaluation(robot, _scene(rng, robot, robot.state(q)), q, True)


@needs_numba
@pytest.mark.parametrize("name", ["panda", "ur5", "planar5"])
def test_the_evaluation_kernel_finds_the_chains_self_collisions(name: str) -> None:
    """At contact distances wide enough that random configurations touch (the Panda's
    zero-length links merged away), the kernel's pair is the chain check's."""
    robot = arm(name)
    rng = np.random.default_rng(7)
    starts, ends = robot.solid_link_ends
    J, tip_in, rotation_in, _ = robot._views
    skew, offset, parallel = robot._kernel_axis
    obstacles, radii = scene_arrays(Scene(goal=np.zeros(3)), robot.n, None)
    hits = 0
    for _ in range(200):
        q = _configuration(rng, robot)
        joints = robot._pinocchio_pass(q)
        buffer = np.empty(fast_tick._layout(robot.n, 0)[-1])
        for contact in (0.01, 0.05, 0.12):
            smallest, i, j = fast_tick.evaluation_kernel(J, tip_in, rotation_in, joints, skew, offset, parallel,
                                                         obstacles, radii, starts, ends, True, contact, buffer)
            expected = first_chain_self_collision(robot.state(q).joint_points, starts, ends, contact)
            assert (i, j) == (expected if expected is not None else (-1, -1))
            assert smallest == math.inf
            hits += expected is not None
    assert hits >= 20


# -- whole runs, fast and general ----------------------------------------------------------------

def _general(monkeypatch) -> None:
    monkeypatch.setattr(fast_tick, "COMPILED", False)


RUNS = {
    "case_study_2": ("case_study_2", {}),
    "case_study_1 wln": ("case_study_1", {"controller.method": "wln"}),
    "panda_spheres": ("panda_spheres", {}),
    "panda dampers": ("panda_spheres", {"controller.obstacle_dampers": True, "controller.damper_influence": 0.12}),
    "ur5_shelf": ("ur5_shelf", {}),
    "panda into a sphere": ("panda_spheres", {"planner.algorithm": "none", "weights.obstacle": 0.0}),
    "5 links through an obstacle": ("case_study_2", {"planner.algorithm": "none", "weights.obstacle": 0.0}),
    "5 links closed form": ("case_study_2", {"controller.solver": "closed-form", "controller.hard_joint_limits": False}),
}


def _run(config):
    controller = fps_qp.Controller.from_config(config)
    steps = []
    step = controller.step

    def recorded(q, dt):
        result = step(q, dt)
        steps.append((bits(result.qdot), bits(result.q_next), result.distance, result.min_clearance_m, result.fault,
                      result.reached, result.moved, result.active))
        return result

    controller.step = recorded
    result = fps_qp.run(config, controller=controller)
    return controller, result, steps


@pytest.mark.parametrize("name", list(RUNS))
def test_a_whole_run_is_the_general_paths(name: str, monkeypatch) -> None:
    experiment, overrides = RUNS[name]
    config = fps_qp.load_config(EXPERIMENTS / f"{experiment}.yaml", overrides)
    fast_controller, fast, fast_steps = _run(config)
    used = fast_controller._fast
    assert used.evaluates == COMPILED and used.advances == COMPILED
    with monkeypatch.context() as patch:
        _general(patch)
        general_controller, general, general_steps = _run(config)
        assert not general_controller._fast.evaluates and not general_controller._fast.advances
    assert (fast.status, fast.reason, fast.iterations) == (general.status, general.reason, general.iterations)
    assert bits(np.asarray(fast.trajectory_q)) == bits(np.asarray(general.trajectory_q))
    assert fast_steps == general_steps
    assert repr(fast.min_clearance_m) == repr(general.min_clearance_m)
    if "into" in name or "through" in name:
        assert fast.reason_code == "collision", fast.reason


def test_a_self_collision_is_the_general_paths(monkeypatch) -> None:
    """A 5-link arm with wide joint limits folding onto itself: the same fault at the same tick."""
    def folded():
        robot = Robot.planar_chain(5, 0.067, 170.0)
        controller = fps_qp.Controller(robot, Scene(goal=np.array([0.02, 0.0])),
                                       [EndEffectorTask(1e5), DampingTask(1e-3)], q0=np.radians([0, 100, 100, 30, 0]))
        q, faults = controller.q0, []
        for _ in range(300):
            step = controller.step(q, 0.01)
            faults.append((step.fault, bits(step.q_next), controller.fault_at(step.q_next)))
            if step.fault:
                break
            q = step.q_next
        return faults

    fast = folded()
    with monkeypatch.context() as patch:
        _general(patch)
        general = folded()
    assert fast == general
    assert fast[-1][0] is not None and fast[-1][0][0] == "self_collision", fast[-1][0]


def test_a_non_finite_velocity_and_configuration_are_the_general_paths(monkeypatch) -> None:
    class Blowing(WeightedLeastNorm):
        def __init__(self, value):
            super().__init__(None)
            self.value = value

        def step(self, tick, tasks, limits):
            return np.full(tick.n, self.value)

    def one(value, dt=0.01):
        robot = Robot.planar_chain(5, 0.067)
        controller = fps_qp.Controller(robot, Scene(goal=np.array([0.1, 0.1])), [EndEffectorTask(1e5)],
                                       method=Blowing(value))
        with np.errstate(over="ignore"):   # numpy's sum of values near the float range overflows
            step = controller.step(controller.q0, dt)
        return step.fault, bits(step.q_next), step.moved

    cases = [(np.nan, 0.01), (np.inf, 0.01), (1.7976931348623157e308, 0.01), (1e308, 0.5), (1e307, 1e300)]
    fast = [one(*case) for case in cases]
    with monkeypatch.context() as patch:
        _general(patch)
        general = [one(*case) for case in cases]
    assert fast == general
    assert [f[0][0] if f[0] else None for f in fast][:2] == ["non_finite", "non_finite"]


def test_a_nan_singular_cosine_is_singular_on_both_paths(monkeypatch) -> None:
    """Finite task axes whose squares overflow make the singular cosine NaN: the escape
    reads it as singular (it integrates only above the threshold), and so must the fast tick
    (found by the review: the kernel read NaN as not singular and skipped the escape)."""
    def one():
        robot = Robot.planar_chain(5, 0.067)
        task = EndEffectorTask(1e-195, axes=np.array([1e200, 1e200]))
        controller = fps_qp.Controller(robot, Scene(goal=np.array([0.1, 0.15])), [task, DampingTask(1e-3)],
                                       q0=np.radians([10, 20, 30, 20, 10]))
        state = controller.evaluate(controller.q0).state
        with np.errstate(all="ignore"):
            cosine = singular_cosine(np.ascontiguousarray(task.jacobian(state)), task.axes, task.error(state))
            step = controller.step(controller.q0, 0.01)
        return cosine, bits(step.qdot), step.fault, controller.singular.escapes

    fast = one()
    with monkeypatch.context() as patch:
        _general(patch)
        general = one()
    assert math.isnan(fast[0])
    assert fast[1:] == general[1:]
    assert general[3] == 1          # the escape ran: the case is the one it claims


def test_a_singular_start_escapes_as_the_general_path(monkeypatch) -> None:
    """The stretched arm, its target back along it: the fast tick's check hands the tick to
    the escape (tests/core/test_singular_start.py), as the general path does."""
    def stretched():
        config = fps_qp.load_config(EXPERIMENTS / "case_study_2.yaml", [
            f"robot.urdf={REPO / 'urdf' / 'planar_5link.urdf'}", "robot.initial_q_deg=[0, 0, 0, 0, 0]",
            "scene.obstacles=[]", "controller.method=wln", "controller.solver=closed-form",
            "controller.hard_joint_limits=false"])
        controller = fps_qp.Controller.from_config(config)
        controller.set_target([0.2, 0.0])
        q, qs = controller.q0, []
        for _ in range(50):
            step = controller.step(q, 0.01)
            qs.append(bits(step.q_next))
            q = step.q_next
        return qs, controller.singular.escapes

    fast = stretched()
    with monkeypatch.context() as patch:
        _general(patch)
        general = stretched()
    assert fast == general and fast[1] >= 1


# -- what takes the general path ----------------------------------------------------------------

class MyRobot(Robot):
    def integrate(self, q, qdot, dt):
        return q + qdot * dt


class MyEndEffector(EndEffectorTask):
    pass


@needs_numba
def test_pieces_of_ones_own_take_the_general_path() -> None:
    robot = arm("planar5")
    scene = Scene(goal=np.array([0.1, 0.1]), obstacles=(Obstacle([0.1, 0.0], 0.01),))
    pairs = capsule_pairs(robot, scene)
    assert isinstance(pairs, CapsulePairs)
    task = EndEffectorTask(1e5)
    built_in = fast_tick.FastTick(robot, pairs, task, SingularEscape())
    assert built_in.evaluates and built_in.advances
    assert not fast_tick.FastTick(robot, lambda state: pairs(state), task, SingularEscape()).evaluates
    assert not fast_tick.FastTick(robot, pairs, MyEndEffector(1e5), SingularEscape()).advances
    assert not fast_tick.FastTick(robot, pairs, EndEffectorTask(1e5, TaskSpace("pose")), SingularEscape()).advances
    assert not fast_tick.FastTick(robot, pairs, task, type("Mine", (SingularEscape,), {})()).advances
    mine = MyRobot.planar_chain(5, 0.067)
    assert not fast_tick.FastTick(mine, capsule_pairs(mine, scene), task, SingularEscape()).advances


@needs_numba
def test_a_controller_follows_its_pieces_when_they_are_replaced() -> None:
    robot = arm("planar5")
    scene = Scene(goal=np.array([0.1, 0.1]), obstacles=(Obstacle([0.2, 0.0], 0.01),))
    controller = fps_qp.Controller(robot, scene, [EndEffectorTask(1e5)])
    q = controller.q0
    assert controller.evaluate(q).min_clearance_m is not None and controller._fast.evaluates
    calls = []
    controller.obstacle_pairs = lambda state: calls.append(1) or link_obstacle_pairs(state, scene)
    controller._last = None
    step = controller.step(q, 0.01)
    assert calls and not controller._fast.evaluates and controller._fast.advances
    assert step.min_clearance_m == float(link_obstacle_pairs(step.next_state, scene).clearance.min())
    controller.singular = type("Mine", (SingularEscape,), {})()
    controller.step(step.q_next, 0.01)
    assert not controller._fast.advances


@needs_numba
def test_a_robot_method_swapped_on_the_class_is_called(monkeypatch) -> None:
    """As tests/core/test_controller.py counts evaluations: a swapped ``Robot.state`` or
    ``Robot.integrate`` is what the next tick runs."""
    controller = fps_qp.Controller.from_config(fps_qp.load_config(EXPERIMENTS / "case_study_2.yaml"))
    step = controller.step(controller.q0, 0.01)
    assert controller._fast.evaluates and controller._fast.advances
    calls = []
    real_state, real_integrate = Robot.state, Robot.integrate
    monkeypatch.setattr(Robot, "state", lambda self, q: calls.append("state") or real_state(self, q))
    monkeypatch.setattr(Robot, "integrate", lambda self, *a: calls.append("integrate") or real_integrate(self, *a))
    controller.step(step.q_next, 0.01)
    assert calls == ["integrate", "state"]
    assert not controller._fast.evaluates and not controller._fast.advances


@needs_numba
def test_a_robot_method_set_on_the_instance_is_called() -> None:
    """A ``state`` or ``integrate`` set on the robot itself (not its class) is what the next
    tick runs, as it was before the fast tick (found by the review)."""
    controller = fps_qp.Controller.from_config(fps_qp.load_config(EXPERIMENTS / "case_study_2.yaml"))
    step = controller.step(controller.q0, 0.01)
    assert controller._fast.evaluates and controller._fast.advances
    robot, calls = controller.robot, []
    real_state, real_integrate = robot.state, robot.integrate
    robot.state = lambda q: calls.append("state") or real_state(q)
    robot.integrate = lambda *a: calls.append("integrate") or real_integrate(*a)
    controller.step(step.q_next, 0.01)
    assert calls == ["integrate", "state"]
    assert not controller._fast.evaluates and not controller._fast.advances


@needs_numba
@pytest.mark.parametrize("name, self_collision", [("case_study_2", True), ("case_study_2", False),
                                                  ("panda_spheres", True)])
def test_a_tick_of_the_built_in_pieces_builds_no_state_or_pairs(name: str, self_collision: bool,
                                                                monkeypatch) -> None:
    """The kinematics and pairs stay in the fast tick's buffer: a whole run builds the state
    and pairs objects only at its start (the warm-up's tick) and where the general path takes
    a tick; a reader of ``next_state`` still gets the general path's values."""
    built = {"state": 0, "pairs": 0, "evaluations": 0, "general": 0}

    def counted(key, function):
        def call(*args):
            built[key] += 1
            return function(*args)
        return call

    for key, owner, attribute in [("state", fast_tick.FastTick, "state_of"), ("pairs", fast_tick.FastTick, "pairs_of"),
                                  ("evaluations", fast_tick.FastTick, "evaluate"), ("general", Robot, "state"),
                                  ("evaluations", tracking, "evaluation_kernel")]:   # the fused ticks of track
        monkeypatch.setattr(owner, attribute, counted(key, getattr(owner, attribute)))
    monkeypatch.setattr(fast_tick, "_BUILT_IN", (Robot.state,) + fast_tick._BUILT_IN[1:])   # the counted one
    config = fps_qp.load_config(EXPERIMENTS / f"{name}.yaml", {"controller.self_collision": self_collision})
    controller = fps_qp.Controller.from_config(config)
    result = fps_qp.run(config, controller=controller)
    assert result.status == "reached" and result.iterations > 100 and controller._fast.evaluates
    assert built["evaluations"] >= result.iterations and built["general"] <= 5, (built, result.iterations)  # the checks before the loop
    assert built["state"] <= 3 + controller.singular.escapes and built["pairs"] <= 3, (built, result.iterations)
    step = controller.step(result.trajectory_q[-2], config.controller.dt)
    expected = controller.robot.state(step.q_next)
    assert bits(step.next_state.tip_jacobian) == bits(expected.tip_jacobian)
    assert bits(step.next_state.joint_points) == bits(expected.joint_points)
    assert step.min_clearance_m == float(capsule_pairs(controller.robot, controller.scene)(expected).clearance.min())


@needs_numba
def test_a_method_step_of_ones_own_is_called() -> None:
    """The fused step from the buffer stands aside for a ``step`` set on the method itself
    or defined by a subclass (as it does for one swapped on the class,
    tests/core/test_controller.py): that step is what the tick runs."""
    class Mine(WeightedLeastNorm):
        def step(self, tick, tasks, limits):
            calls.append("subclass")
            return super().step(tick, tasks, limits)

    config = fps_qp.load_config(EXPERIMENTS / "case_study_2.yaml")
    calls = []
    controller = fps_qp.Controller.from_config(config)
    real = controller.method.step
    controller.method.step = lambda tick, tasks, limits: calls.append("instance") or real(tick, tasks, limits)
    q = controller.q0
    for _ in range(3):
        q = controller.step(q, 0.01).q_next
    controller.method = Mine(controller.method.profile)
    for _ in range(2):
        q = controller.step(q, 0.01).q_next
    assert calls == ["instance"] * 3 + ["subclass"] * 2


def test_a_target_set_again_from_the_same_array_is_seen() -> None:
    """The controller keeps each evaluation's error per target set: setting the task's
    target again from the same array, changed in place, gives the new error (the task's own
    cache is reset by ``set_target``, and so must the controller's be)."""
    controller = fps_qp.Controller.from_config(fps_qp.load_config(EXPERIMENTS / "case_study_2.yaml"))
    q = controller.q0
    target = np.array([0.10, 0.15])
    controller.target_task.set_target(target)
    first = controller.distance(q)
    target[0] += 0.02
    controller.target_task.set_target(target)
    tip = controller.robot.state(q).tip[:2]
    assert controller.distance(q) == math.sqrt(float((target - tip).dot(target - tip))) != first


def _first_ticks(change, ticks: int = 4, experiment: str = "case_study_2") -> list:
    """``change(controller)`` after one tick, then ``ticks`` more: what they returned."""
    config = fps_qp.load_config(EXPERIMENTS / f"{experiment}.yaml")
    controller = fps_qp.Controller.from_config(config)
    q = controller.step(controller.q0, 0.01).q_next
    change(controller)
    out = []
    for _ in range(ticks):
        step = controller.step(q, 0.01)
        out.append((bits(step.qdot), bits(step.q_next), step.distance, step.min_clearance_m, step.fault))
        q = step.q_next
    return out


def _own_error(controller) -> None:
    task = controller.target_task
    task.error = lambda state: EndEffectorTask.error(task, state) + np.array([0.05, 0.0])


class _ShiftedSpace(TaskSpace):
    def error(self, state, target):
        return super().error(state, target) + np.array([0.0, 0.03])


def _own_space(controller) -> None:
    controller.target_task.space = _ShiftedSpace()


def _replaced_task(controller) -> None:
    import copy

    k = next(k for k, task in enumerate(controller.tasks) if type(task) is EndEffectorTask)
    other = copy.copy(controller.tasks[k])
    other.set_target(np.array([0.0, 0.3]))
    controller.tasks[k] = other


def _radii_in_place(controller) -> None:
    pairs = controller.obstacle_pairs
    pairs.radii = [0.01] * controller.robot.n   # a list: what the kernel reads is converted from it
    controller.step(controller.q0, 0.01)
    pairs.radii[:] = [0.03] * controller.robot.n


@pytest.mark.parametrize("change", [_own_error, _own_space, _replaced_task, _radii_in_place],
                         ids=["error on the task", "a space with its own error", "a task replaced in the list",
                              "radii list changed in place"])
def test_what_one_changes_between_ticks_is_what_the_next_tick_reads(change, monkeypatch) -> None:
    """Found by the review: an error of one's own, a replaced end-effector task and link
    radii changed in place are what the next ticks read, as on the general path."""
    fast = _first_ticks(change)
    with monkeypatch.context() as patch:
        _general(patch)
        general = _first_ticks(change)
    assert fast == general


def test_a_space_with_its_own_measure_is_what_the_loop_records() -> None:
    """Found by the review: the recorded tips are the space's own ``measure`` (the buffer's
    tip stands in for the built-in one only)."""
    class Offset(TaskSpace):
        def measure(self, state):
            return super().measure(state) + 1e-3

    config = fps_qp.load_config(EXPERIMENTS / "case_study_2.yaml")
    controller = fps_qp.Controller.from_config(config)
    controller.target_task.space = Offset()
    result = fps_qp.run(config, controller=controller)
    qs, tips = np.asarray(result.trajectory_q), np.asarray(result.trajectory_tip)
    assert result.iterations > 100
    for k in (0, 1, len(qs) // 2, len(qs) - 1):
        assert np.array_equal(tips[k], controller.robot.state(qs[k]).tip[:2] + 1e-3), k
