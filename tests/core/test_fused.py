"""The fused solve (``methods/fused.py``) is the general path's bit for bit.

The general path is written out here from its parts, independently of
:class:`~fps_qp.methods.wln.WeightedLeastNorm`'s plan: ``assemble_objective`` (the tasks'
terms in list order), ``gather_constraints`` (the boxes folded, the rows stacked, the NaN
check naming the limit) and the warm DAQP backend. Every tick of real runs is solved both
ways (case study 2 under FPS, so the weights change; the 5-link arm with a joint speed box
folded into the position box and dampers; the Panda with step and neo dampers that hold
rows), then random ticks on planar 5/20-link arms, the Panda and the Kinova (continuous
joints: infinite position bounds) with obstacles near the links; qdot and the constraints
(lb, ub, G, h, boxes, row_owner, the active names) compared as int64 bit patterns (the sign
of a zero counts). Whole runs give the same trajectory with ``FusedQp.of`` switched off.
The fused closed form (no limits) is scipy's LAPACK wrappers' answer, as WLN computed it.
Lists the kernel does not know take the general path; list changes between steps are
honoured, and so are arrays changed in place, a change of ``method.profile`` and damper
rows of both infinities (three differences these tests found, mended); NaN limits and
infeasible problems fail as the general path fails.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

daqp = pytest.importorskip("daqp")
from scipy.linalg import lapack as scipy_lapack  # noqa: E402

import fps_qp  # noqa: E402
from fps_qp.errors import NoSolutionFound  # noqa: E402
from fps_qp.geometry import ObstaclePairs, link_obstacle_pairs  # noqa: E402
from fps_qp.limits import JointPositionLimit, JointVelocityLimit, ObstacleDamper  # noqa: E402
from fps_qp.limits.base import NonFiniteConstraints, active_constraints, gather_constraints  # noqa: E402
from fps_qp.methods import daqp_direct, fused as fused_module  # noqa: E402
from fps_qp.methods.daqp_direct import load_direct_daqp  # noqa: E402
from fps_qp.methods.fused import FusedQp  # noqa: E402
from fps_qp.methods.solvers import available_solvers, load_profile  # noqa: E402
from fps_qp.methods.warm import DaqpWarm  # noqa: E402
from fps_qp.methods.wln import WeightedLeastNorm  # noqa: E402
from fps_qp.robot import Robot  # noqa: E402
from fps_qp.scene import Obstacle, Scene  # noqa: E402
from fps_qp.tasks import (DampingTask, EndEffectorTask, JointLimitTask, Objective, ObstacleTask, Task,  # noqa: E402
                          Tick)
from fps_qp.tasks.base import assemble_objective  # noqa: E402
from fps_qp.task_space import TaskSpace  # noqa: E402

from ..conftest import EXPERIMENTS  # noqa: E402

PROFILE = load_profile("daqp")
SINGULAR_RCOND = 1e-13    # WLN's threshold on Cholesky's pivots (written out: the reference is independent)

if load_direct_daqp(dict(PROFILE.settings)) is None:   # FPS_QP_NUMBA=0, or a DAQP of unknown layout
    pytest.skip("no direct DAQP (interpreted build or unknown DAQP layout): the fused path is off by design",
                allow_module_level=True)

WARM = DaqpWarm(dict(PROFILE.settings))
assert WARM.projects     # the direct solver projects onto the box itself, as WLN's warm path relies on


# -- the general path, and comparing bits ----------------------------------------------------

def general_step(tick: Tick, tasks, limits, closed_form: bool = False):
    """WLN's general path for the warm daqp profile (or the closed form):
    ``(qdot, QpConstraints)``; raises what it raises."""
    H, c = assemble_objective(list(tasks), tick)
    if closed_form:
        assert not limits
        return reference_closed_form(H, c), NO_CONSTRAINTS
    cons = gather_constraints(list(limits), tick)
    return WARM.solve(H, c, cons.G, cons.h, cons.lb, cons.ub), cons


NO_CONSTRAINTS = gather_constraints([], None)


def reference_closed_form(H: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Eq. (22) as WLN solved it before its kernel (scipy's LAPACK wrappers): Cholesky's
    pivots for positive definiteness, then LU (``dgesv``)."""
    factor, info = scipy_lapack.dpotrf(H, lower=1, clean=0, overwrite_a=0)
    pivots = np.abs(np.diag(factor))
    if info != 0 or not pivots.min() ** 2 > SINGULAR_RCOND * pivots.max() ** 2:
        raise NoSolutionFound("closed-form", "H is singular (not positive definite); raise weights.damping")
    _, _, x, info = scipy_lapack.dgesv(H, c)
    if info > 0:
        raise NoSolutionFound("closed-form", f"H is singular (zero pivot {info}); raise weights.damping")
    assert info == 0
    return x


def fused_off(monkeypatch) -> None:
    """Every list takes the general path (the reference runs)."""
    monkeypatch.setattr(fused_module.FusedQp, "of", classmethod(lambda cls, *args, **kwargs: None))


def outcome(call):
    """``("ok", value)`` or ``("raised", type, message)``."""
    try:
        return ("ok", call())
    except (NoSolutionFound, ArithmeticError, ValueError) as err:
        return ("raised", type(err), str(err))


def bits(a):
    """A float array's shape and int64 bit pattern (None stays None): equal only bit for bit."""
    if a is None:
        return None
    a = np.ascontiguousarray(a, dtype=np.float64)
    return a.shape, a.view(np.int64).tobytes()


def assert_same_constraints(got, expected) -> None:
    for name in ("lb", "ub", "G", "h"):
        assert bits(getattr(got, name)) == bits(getattr(expected, name)), name
    assert [k for k, _ in got.boxes] == [k for k, _ in expected.boxes]
    for (_, a), (_, b) in zip(got.boxes, expected.boxes):
        assert bits(a.lb) == bits(b.lb) and bits(a.ub) == bits(b.ub)
    assert list(got.row_owner) == list(expected.row_owner)


def assert_same_step(method, tick: Tick, tasks, limits, closed_form: bool = False) -> tuple[dict, tuple]:
    """``method.step`` against :func:`general_step` on one tick: the same answer, or the same
    exception; the same constraints and active names. Returns what the tick exercised, and
    the method's outcome."""
    got = outcome(lambda: method.step(tick, tasks, limits))
    expected = outcome(lambda: general_step(tick, tasks, limits, closed_form))
    if expected[0] == "raised":
        assert got == expected
        return {"raised": 1}, got
    assert got[0] == "ok", (got, expected)
    qdot, (ref, cons) = got[1], expected[1]
    assert bits(qdot) == bits(ref), (qdot, ref, qdot - ref)
    if closed_form:
        return {"zeros": int(np.count_nonzero(qdot == 0.0))}, got
    assert_same_constraints(method.last_constraints, cons)
    names = active_constraints(list(limits), tick, method.last_constraints, qdot) if limits else ()
    assert names == (active_constraints(list(limits), tick, cons, ref) if limits else ())
    return {"rows": 0 if cons.G is None else int(cons.G.shape[0] > 0), "active": bool(names),
            "zeros": int(np.count_nonzero(qdot == 0.0)), "folded": _fold_matters(cons)}, got


def _fold_matters(cons) -> bool:
    """Whether two boxes were folded and each of them set some bound of the result."""
    if len(cons.boxes) < 2:
        return False
    (_, first), (_, second) = cons.boxes[:2]
    sets = [np.any(((cons.lb == box.lb) & (cons.lb != other.lb)) | ((cons.ub == box.ub) & (cons.ub != other.ub)))
            for box, other in ((first, second), (second, first))]
    return bool(all(sets))


def fused_is_used(method: WeightedLeastNorm) -> bool:
    return method._plan is not None and isinstance(method._plan[2], FusedQp)


# -- a. every tick of real runs --------------------------------------------------------------

DAMPERS = {"controller.obstacle_dampers": True, "controller.damper_influence": 0.12,
           "controller.safety_distance": 0.01}
UNPLANNED = {"controller.obstacle_dampers": True, "controller.damper_influence": 0.06, "planner.algorithm": "none",
             "controller.max_iterations": 800}
# experiment, overrides, and the least each run exercises (ticks with damper rows, with an
# active constraint, with both boxes setting bounds, zeros in qdot): else it would test nothing.
RUNS = {
    "case_study_2 fps": ("case_study_2", {}, {"active": 30, "zeros": 10}),
    "5 links speed box and dampers": ("case_study_2", {"controller.max_joint_speed": 2.0,
                                                       "controller.obstacle_dampers": True},
                                      {"rows": 300, "active": 30, "folded": 50, "zeros": 10}),
    "20 links wln speed box": ("case_study_1", {"controller.method": "wln", "controller.max_joint_speed": 0.5},
                               {"active": 10}),
    "panda step dampers": ("panda_spheres", DAMPERS, {"rows": 500}),
    "panda neo dampers": ("panda_spheres", {**DAMPERS, "controller.damper_form": "neo",
                                            "controller.damper_speed": 0.3}, {"rows": 500}),
    "panda unplanned step dampers": ("panda_spheres", UNPLANNED, {"rows": 500, "active": 50}),
    "case_study_2 closed form": ("case_study_2", {"controller.solver": "closed-form",
                                                  "controller.hard_joint_limits": False}, {}),
    "case_study_1 closed form wln": ("case_study_1", {"controller.solver": "closed-form", "controller.method": "wln",
                                                      "controller.hard_joint_limits": False}, {}),
    "case_study_2 default step rule": ("case_study_2", {"controller.gain": None}, {"active": 5}),
    "panda default step rule, step dampers": ("panda_spheres", {**DAMPERS, "controller.gain": None}, {"rows": 100}),
    "panda unplanned neo dampers wln": ("panda_spheres", {**UNPLANNED, "controller.damper_form": "neo",
                                                          "controller.damper_speed": 0.005,
                                                          "controller.method": "wln"}, {"rows": 500, "active": 300}),
}


def twin(controller: fps_qp.Controller) -> dict:
    """Check every step the controller's method takes against the general path: its
    ``step`` on a tick, and its ``fused_step`` on the fast tick's buffer (on the state and
    pairs built from that buffer)."""
    method, step, fused_step = controller.method, controller.method.step, controller.method.fused_step
    seen = {"ticks": 0, "fused": 0, "rows": 0, "active": 0, "zeros": 0, "folded": 0, "raised": 0, "buffer": 0}

    def checked(tick, tasks, limits, forward=None):
        exercised, got = assert_same_step(forward or _Forward(step), tick, tasks, limits, method.profile is None)
        for key, value in exercised.items():
            seen[key] += value
        seen["ticks"] += 1
        seen["fused"] += fused_is_used(method)
        return (forward or _Forward(step)).step(tick, tasks, limits) if got[0] == "raised" else got[1]   # raises again

    def checked_buffer(n, tasks, limits, task, error, q, buffer, link, support, dt):
        here = controller.evaluate(q)
        assert here.buffer is buffer
        fast = here._fast   # the state and pairs of the buffer, without touching the evaluation
        tick = Tick(fast.state_of(q, buffer, here._obstacles), fast.pairs_of(buffer, here._obstacles), dt)
        assert bits(error) == bits(controller.target_task.space.error(tick.state, controller.target_task.target))
        seen["buffer"] += 1
        return checked(tick, tasks, limits, _Forward(lambda tick, tasks, limits: own_fused_step(
            n, tasks, limits, task, error, q, buffer, link, support, dt), method))

    def own_fused_step(*args):
        del method.step     # the checked step set on the instance would make fused_step stand aside
        try:
            return fused_step(*args)
        finally:
            method.step = checked

    method.step = checked
    method.fused_step = checked_buffer
    return seen


class _Forward:
    """The method's own step, seen as a method (its last_constraints read from the method)."""

    def __init__(self, step, method=None) -> None:
        self._step = step
        self._method = method or step.__self__

    def step(self, tick, tasks, limits):
        return self._step(tick, tasks, limits)

    @property
    def last_constraints(self):
        return self._method.last_constraints


@pytest.mark.parametrize("name", list(RUNS))
def test_every_tick_of_a_run_is_the_general_paths(name: str) -> None:
    experiment, overrides, least = RUNS[name]
    config = fps_qp.load_config(EXPERIMENTS / f"{experiment}.yaml", overrides)
    controller = fps_qp.Controller.from_config(config)
    seen = twin(controller)
    result = fps_qp.run(config, controller=controller)
    assert result.iterations > 100 and seen["ticks"] >= result.iterations
    assert seen["fused"] == seen["ticks"], seen              # the fused path ran on every tick
    assert seen["buffer"] >= result.iterations - 10, seen   # from the fast tick's buffer (not after an escape)
    assert seen["raised"] == 0
    assert all(seen[key] >= count for key, count in least.items()), (least, seen)
    if config.controller.method == "fps":
        assert result.fps_weight_changes, "FPS changed no weight"


def test_a_controller_steps_active_names_are_the_general_paths(arm5) -> None:
    # Step.active through the controller: speed bounds with a damper row, with a joint at its limit.
    scene = Scene(goal=np.array([0.17, 0.025]), obstacles=(Obstacle([0.17, 0.025], 0.01),), obstacle_influence=0.02)
    limits = [JointPositionLimit(arm5.lower, arm5.upper), JointVelocityLimit(6.0, 5),
              ObstacleDamper(1.0, 0.008, 0.03, 0.01)]
    tasks = [EndEffectorTask(1e5, gain=50.0), DampingTask(1e-3)]
    controller = fps_qp.Controller(arm5, scene, tasks, limits, WeightedLeastNorm(PROFILE), tolerance=1e-4)
    seen = set()
    for q_deg in ([-1, 59, -47, -71, 93], [-95, 97, -40, -8, 9]):
        q = np.radians(q_deg)
        step = controller.step(q, 0.01)
        assert fused_is_used(controller.method) and step.fault is None
        ev = controller.evaluate(q)
        tick = Tick(ev.state, ev.pairs, 0.01)
        qdot, cons = general_step(tick, tasks, limits)
        assert bits(step.qdot) == bits(qdot)
        assert step.active == active_constraints(limits, tick, cons, qdot)
        seen.update(name.split()[-1] for name in step.active)
    assert {"upper", "velocity", "obstacle1"} <= seen, seen


# -- b. random ticks -------------------------------------------------------------------------

def _panda() -> Robot:
    return fps_qp.Controller.from_config(fps_qp.load_config(EXPERIMENTS / "panda_spheres.yaml")).robot


ARMS = {"planar5": lambda: Robot.planar_chain(5, 0.067, 100.0),
        "planar20": lambda: Robot.planar_chain(20, 0.01675, 100.0),
        "panda": _panda, "kinova": lambda: Robot.from_example_robot_data("kinova")}
_ARMS: dict[str, Robot] = {}


def arm(name: str) -> Robot:
    if name not in _ARMS:
        _ARMS[name] = ARMS[name]()
    return _ARMS[name]


def random_case(name: str, seed: int):
    """A tick on arm ``name`` with obstacles beside its links (some inside the damper's and the
    obstacle task's influence, some penetrating), the paper's tasks at random weights in a
    random order, and a random subset of the limits in a random order."""
    robot = arm(name)
    rng = np.random.default_rng(seed)
    state = robot.state(_configuration(rng, robot))
    pairs = _pairs_near(rng, robot, state)
    dt = float(rng.choice([0.001, 0.01, 0.02, 0.03, 0.2]))
    tasks = _tasks(rng, robot, state)
    limits = _limits(rng, robot)
    damper = next((limit for limit in limits if isinstance(limit, ObstacleDamper)), None)
    if damper is not None and rng.random() < 0.4:
        dt = _switch_dt(damper) or dt
    return Tick(state, pairs, dt), tasks, limits


def _configuration(rng: np.random.Generator, robot: Robot) -> np.ndarray:
    """Within the limits (a continuous joint within +-pi), some joints at a limit (a bound
    of +-0), sometimes one just past its upper limit (the fold's later box wins)."""
    lower = np.where(np.isfinite(robot.lower), robot.lower, -np.pi)
    upper = np.where(np.isfinite(robot.upper), robot.upper, np.pi)
    pick = rng.random(robot.n)
    q = np.where(pick < 0.1, lower, np.where(pick < 0.2, upper, rng.uniform(lower, upper)))
    if rng.random() < 0.2:
        j = int(rng.integers(robot.n))
        q[j] = upper[j] + rng.uniform(0, 0.05)
    return q


def _pairs_near(rng: np.random.Generator, robot: Robot, state) -> ObstaclePairs:
    """1-3 spheres (cylinders for a planar arm) from 5 mm inside a link's capsule to 6 cm off it."""
    planar = robot.is_planar
    obstacles = []
    for _ in range(int(rng.integers(1, 4))):
        link = int(rng.integers(robot.n))
        a, b = state.joint_points[link], state.joint_points[link + 1]
        direction = rng.normal(size=3) * ([1.0, 1.0, 0.0] if planar else 1.0)
        radius = float(rng.uniform(0.005, 0.05))
        gap = float(rng.uniform(-0.005, 0.06)) + float(robot.link_radii[link])
        center = a + rng.uniform(0.0, 1.0) * (b - a) + (radius + gap) * direction / np.linalg.norm(direction)
        obstacles.append(Obstacle(center[:2], radius) if planar else Obstacle(center, radius, "sphere"))
    scene = Scene(goal=np.zeros(3), obstacles=tuple(obstacles), obstacle_influence=0.05)
    pairs = link_obstacle_pairs(state, scene, robot.link_radii if robot.link_radii.any() else None)
    if rng.random() < 0.2:      # pairs of one's own (Controller's obstacle_pairs): int32 links, Fortran-ordered rows
        pairs = ObstaclePairs(pairs.link.astype(np.int32), pairs.obstacle, np.asfortranarray(pairs.point),
                              np.asfortranarray(pairs.normal), pairs.clearance)
    return pairs


def _tasks(rng: np.random.Generator, robot: Robot, state) -> list[Task]:
    space = TaskSpace("planar" if robot.is_planar else "position")
    rows = len(space.rows)
    axes = None if rng.random() < 0.5 else rng.choice([0.0, 0.3, 1.0, 2.0], size=rows)
    primary = EndEffectorTask(10.0 ** rng.uniform(3, 6), space, axes, gain=None if rng.random() < 0.2 else float(rng.uniform(1, 80)),
                              max_tip_speed=float(rng.choice([0.05, 0.5, np.inf])))
    primary.set_target(state.tip[:rows] + rng.normal(0, 0.1, rows))
    tasks = [primary]
    if rng.random() < 0.8:
        tasks.append(ObstacleTask(10.0 ** rng.uniform(5, 8), float(rng.uniform(0.01, 0.08))))
    if rng.random() < 0.8:
        tasks.append(JointLimitTask(float(rng.uniform(1, 100)), robot.lower, robot.upper,
                                    np.radians(rng.uniform(2, 20))))
    if rng.random() < 0.9:
        tasks.append(DampingTask(10.0 ** rng.uniform(-3, 2)))
    rng.shuffle(tasks)
    return tasks


def fusable(limits, n: int) -> bool:
    """Whether the fused solve takes these limits: a box given as one pair for every joint
    broadcasts by numpy's rules, which the general path keeps."""
    return all(np.shape(limit.lower) == (n,) and np.shape(limit.upper) == (n,)
               for limit in limits if isinstance(limit, JointPositionLimit))


def _limits(rng: np.random.Generator, robot: Robot) -> list:
    limits = []
    if rng.random() < 0.8:      # the arm's limits, or one pair for every joint (broadcast)
        limits.append(JointPositionLimit(robot.lower, robot.upper) if rng.random() < 0.8
                      else JointPositionLimit(-2.0, 2.5, robot.joint_names))
    if rng.random() < 0.6:
        speed = rng.uniform(0.05, 3.0, robot.n)
        speed[rng.random(robot.n) < 0.1] = 0.0      # a joint held: a box of [-0, 0]
        limits.append(JointVelocityLimit(speed, robot.n))
    if rng.random() < 0.7:
        safety = float(rng.choice([0.0, rng.uniform(0.0, 0.01)]))
        gain, speed = rng.choice([0.5, 1.0, rng.uniform(0.05, 1.0)]), rng.choice([1.0, 2.0, rng.uniform(0.01, 2.0)])
        influence = safety + float(rng.choice([0.02, rng.uniform(0.005, 0.08)]))
        limits.append(ObstacleDamper(float(gain), safety, influence, 0.01, str(rng.choice(["step", "neo"])),
                                     float(speed)))
    rng.shuffle(limits)
    return limits


def _switch_dt(damper: ObstacleDamper) -> float | None:
    """A tick length at which the damper's rate switches form (``dt xi == dt_ref`` for step,
    ``dt xi == d_i - d_s`` for neo, exactly in floating point), if there is one near."""
    if damper.form == "step":
        rate, at = damper.gain, damper.dt_ref
    else:
        rate, at = damper.speed, damper.influence - damper.safety_distance
    dt = at / rate
    for candidate in (dt, np.nextafter(dt, 0.0), np.nextafter(dt, np.inf)):
        if candidate * rate == at:
            return float(candidate)
    return None


@pytest.mark.parametrize("name", list(ARMS))
def test_random_ticks_are_the_general_paths(name: str) -> None:
    seen = {"rows": 0, "active": 0, "zeros": 0, "folded": 0, "raised": 0}
    method = WeightedLeastNorm(PROFILE)     # one method across ticks, as in a run: its plan is rebuilt per list
    count = 60
    for seed in range(count):
        tick, tasks, limits = random_case(name, seed)
        for key, value in assert_same_step(method, tick, tasks, limits)[0].items():
            seen[key] += value
        assert fused_is_used(method) == fusable(limits, tick.n)
        seen["fused"] = seen.get("fused", 0) + fused_is_used(method)
    # ticks with damper rows, with an active bound or row, with both boxes setting bounds,
    # with a zero in qdot, and infeasible ones (both paths raise the same)
    assert seen["rows"] >= 15 and seen["active"] >= 20 and seen["folded"] >= 5 and seen["zeros"] >= 5, seen
    assert 3 <= seen["raised"] <= 30 and seen["fused"] >= 40, seen


@settings(max_examples=60, deadline=None)
@given(name=st.sampled_from(list(ARMS)), seed=st.integers(1000, 2**32 - 1))
def test_hypothesis_ticks_are_the_general_paths(name: str, seed: int) -> None:
    tick, tasks, limits = random_case(name, seed)
    assert_same_step(WeightedLeastNorm(PROFILE), tick, tasks, limits)


# -- c. whole runs ---------------------------------------------------------------------------

WHOLE = ["case_study_2 fps", "5 links speed box and dampers", "panda step dampers", "panda neo dampers",
         "panda unplanned step dampers", "case_study_2 closed form"]


@pytest.mark.parametrize("name", WHOLE)
def test_a_whole_run_is_the_general_paths(name: str, monkeypatch) -> None:
    experiment, overrides, _ = RUNS[name]
    config = fps_qp.load_config(EXPERIMENTS / f"{experiment}.yaml", overrides)
    fused_controller = fps_qp.Controller.from_config(config)
    fused = fps_qp.run(config, controller=fused_controller)
    assert fused_is_used(fused_controller.method)
    fused_off(monkeypatch)
    general_controller = fps_qp.Controller.from_config(config)
    general = fps_qp.run(config, controller=general_controller)
    assert general_controller.method._plan[2] is None
    assert (fused.status, fused.reason, fused.iterations) == (general.status, general.reason, general.iterations)
    assert bits(np.asarray(fused.trajectory_q)) == bits(np.asarray(general.trajectory_q))
    assert list(fused.fps_weight_changes) == list(general.fps_weight_changes)


# -- d. what the kernel does not take, and list changes ----------------------------------------

class NearObstacles(ObstacleTask):
    """A subclass: its kernel is not known to be ObstacleTask's."""


class TipEffort(Task):
    """A task of one's own: ``qdot^T diag(1..n) qdot`` through compute_qp_objective."""

    name = "effort"

    def compute_qp_objective(self, tick: Tick) -> Objective:
        return Objective(self.weight * np.diag(np.arange(1.0, tick.n + 1)), np.zeros(tick.n))


class MyEndEffector(EndEffectorTask):
    pass


class MyPositionLimit(JointPositionLimit):
    pass


def planar_controller(method: str = "wln", solver: str = "daqp", **extra) -> fps_qp.Controller:
    overrides = {"controller.method": method, "controller.solver": solver, "controller.max_joint_speed": 1.0,
                 "controller.obstacle_dampers": True, **extra}
    if solver == "closed-form":
        overrides.update({"controller.hard_joint_limits": False, "controller.max_joint_speed": None,
                          "controller.obstacle_dampers": False})
    return fps_qp.Controller.from_config(fps_qp.load_config(EXPERIMENTS / "case_study_2.yaml", overrides))


def near_obstacle_tick(controller: fps_qp.Controller) -> Tick:
    """A bent 5-link configuration whose links are inside the obstacles' influence."""
    ev = controller.evaluate(np.radians([53.0, 21.0, -11.0, 58.0, -15.0]))   # clearances 5.6 and 8.7 mm
    controller.set_target([0.17, 0.085])
    return Tick(ev.state, ev.pairs, 0.01)


def no_fused_solve(monkeypatch) -> None:
    def refuse(self, tick):
        raise AssertionError("the fused path ran")

    monkeypatch.setattr(fused_module.FusedQp, "solve", refuse)


FALLBACKS = {
    "subclass of ObstacleTask": lambda c: c.tasks.__setitem__(1, NearObstacles(c.tasks[1].weight,
                                                                                c.tasks[1].influence)),
    "a task of one's own": lambda c: c.tasks.append(TipEffort(3.0)),
    "two damping tasks": lambda c: c.tasks.append(DampingTask(7.0)),
    "subclass of EndEffectorTask": lambda c: _replace_primary(c),
    "subclass of JointPositionLimit": lambda c: c.limits.__setitem__(0, MyPositionLimit(c.limits[0].lower,
                                                                                        c.limits[0].upper)),
    "two speed boxes": lambda c: c.limits.append(JointVelocityLimit(0.4, c.robot.n)),
}


def _replace_primary(controller: fps_qp.Controller) -> None:
    old = controller.tasks[0]
    new = MyEndEffector(old.weight, old.space, old.axes, old.gain, old.max_tip_speed)
    new.set_target(old.target)
    controller.tasks[0] = new
    controller.target_task = new


@pytest.mark.parametrize("case", list(FALLBACKS))
def test_lists_the_kernel_does_not_know_take_the_general_path(case: str, monkeypatch) -> None:
    controller = planar_controller()
    tick = near_obstacle_tick(controller)
    FALLBACKS[case](controller)
    tasks, limits = controller.tasks, controller.limits
    assert FusedQp.of(tasks, limits, WARM.direct, tick.n) is None
    no_fused_solve(monkeypatch)
    method = controller.method
    qdot = method.step(tick, tasks, limits)
    assert method._plan[2] is None and method._plan[:2] == (tuple(tasks), tuple(limits))
    ref, cons = general_step(tick, tasks, limits)
    assert bits(qdot) == bits(ref)
    assert_same_constraints(method.last_constraints, cons)


@pytest.mark.parametrize("overrides", [{"controller.self_collision_avoidance": True},
                                       {"weights.self_collision": 10.0}])
def test_the_self_collision_dampers_and_task_take_the_general_path(overrides: dict, monkeypatch) -> None:
    controller = planar_controller(**overrides)
    tick = near_obstacle_tick(controller)
    assert FusedQp.of(controller.tasks, controller.limits, WARM.direct, tick.n) is None
    no_fused_solve(monkeypatch)
    qdot = controller.method.step(tick, controller.tasks, controller.limits)
    assert bits(qdot) == bits(general_step(tick, controller.tasks, controller.limits)[0])


def test_a_pose_task_takes_the_general_path(monkeypatch) -> None:
    config = fps_qp.load_config(EXPERIMENTS / "panda_spheres.yaml",
                                {"controller.task": "pose", "controller.method": "wln", **DAMPERS})
    controller = fps_qp.Controller.from_config(config)
    assert controller.space.kind == "pose"
    no_fused_solve(monkeypatch)
    q = controller.q0
    for _ in range(5):
        ev = controller.evaluate(q)
        tick = Tick(ev.state, ev.pairs, 0.01)
        qdot = controller.method.step(tick, controller.tasks, controller.limits)
        assert controller.method._plan[2] is None
        assert bits(qdot) == bits(general_step(tick, controller.tasks, controller.limits)[0])
        q = controller.robot.integrate(q, qdot, 0.01)


@pytest.mark.parametrize("solver", ["osqp", "daqp cold"])
def test_other_solvers_take_the_general_path(solver: str, monkeypatch) -> None:
    if solver == "osqp" and "osqp" not in available_solvers():
        pytest.skip("osqp is not installed")
    controller = planar_controller(solver="daqp" if solver == "daqp cold" else solver)
    method = controller.method
    if solver == "daqp cold":
        method.profile = dataclasses.replace(method.profile, warm=False)
    tick = near_obstacle_tick(controller)
    no_fused_solve(monkeypatch)
    qdot = method.step(tick, controller.tasks, controller.limits)
    assert method._plan[2] is None
    cons = gather_constraints(controller.limits, tick)
    assert_same_constraints(method.last_constraints, cons)
    assert np.all(qdot >= cons.lb) and np.all(qdot <= cons.ub)


def test_the_closed_form_is_the_general_paths(monkeypatch) -> None:
    # Fused (no limits), it is the LAPACK wrappers' answer; with limits it refuses them; a
    # singular H fails with the same message.
    controller = planar_controller(solver="closed-form")
    method, tasks = controller.method, controller.tasks
    assert method.profile is None and not controller.limits
    tick = near_obstacle_tick(controller)
    seen, _ = assert_same_step(method, tick, tasks, [], closed_form=True)
    assert fused_is_used(method) and "raised" not in seen
    with pytest.raises(ValueError, match="hard limits need a QP solver"):
        method.step(tick, tasks, [JointPositionLimit(controller.robot.lower, controller.robot.upper)])
    assert method._plan[2] is None
    stretched = controller.evaluate(np.zeros(5))            # the primary task alone at the stretched arm: singular
    singular = Tick(stretched.state, stretched.pairs, 0.01)
    for rank_deficient in ([tasks[0]], [tasks[0], DampingTask(0.0)]):
        method = WeightedLeastNorm(None)
        seen, got = assert_same_step(method, singular, rank_deficient, [], closed_form=True)
        assert fused_is_used(method) and got[:2] == ("raised", NoSolutionFound), got


def test_without_the_direct_solver_the_general_path_runs(monkeypatch) -> None:
    monkeypatch.setattr(daqp_direct, "LAYOUTS", ("0.0.0-none",))
    monkeypatch.setattr(daqp_direct, "_library", [])
    controller = planar_controller()
    tick = near_obstacle_tick(controller)
    no_fused_solve(monkeypatch)
    qdot = controller.method.step(tick, controller.tasks, controller.limits)
    assert controller.method._plan[2] is None and controller.method._warm.direct is None
    monkeypatch.undo()
    assert bits(qdot) == bits(general_step(tick, controller.tasks, controller.limits)[0])


def test_list_changes_between_steps_are_honoured(monkeypatch) -> None:
    controller = planar_controller()
    method, tasks, limits = controller.method, controller.tasks, controller.limits
    tick = near_obstacle_tick(controller)

    def check(fused: bool):
        qdot = method.step(tick, tasks, limits)
        assert fused_is_used(method) is fused, (fused, method._plan)
        ref, cons = general_step(tick, tasks, limits)
        assert bits(qdot) == bits(ref)
        assert_same_constraints(method.last_constraints, cons)
        return qdot

    first = check(True)
    kept = method._plan[2]
    assert bits(check(True)) == bits(first) and method._plan[2] is kept        # the same lists: the same plan
    tasks.append(TipEffort(2e3))                                                # a task the kernel does not know
    with_effort = check(False)
    assert bits(with_effort) != bits(first)
    tasks.pop()
    assert bits(check(True)) == bits(first)                                     # back to the fused solve
    limits[0] = JointPositionLimit(controller.robot.lower * 0.4, controller.robot.upper * 0.4)   # a new box
    tighter = check(True)
    assert bits(tighter) != bits(first)
    limits.insert(0, limits.pop())                                              # the same limits, another fold order
    check(True)
    del limits[1:]                                                              # the damper alone: rows, no box
    check(True)
    limits.clear()
    check(True)
    tasks[0].gain *= 3.0                                                        # scalars are read every tick
    tasks[1].weight *= 10.0
    tasks[1].influence *= 2.0
    tasks[2].margin *= 2.0
    check(True)
    tasks.reverse()                                                             # another summation order
    check(True)


def test_replaced_arrays_are_honoured() -> None:
    controller = planar_controller()
    method, tasks, limits = controller.method, controller.tasks, controller.limits
    tick = near_obstacle_tick(controller)
    first = method.step(tick, tasks, limits)
    kept = method._plan[2]
    position, speed, joint_limit = limits[0], limits[1], tasks[2]
    position.upper = position.upper * 0.3
    speed.max_speed = speed.max_speed * 0.2
    joint_limit.lower = joint_limit.lower * 0.5
    qdot = method.step(tick, tasks, limits)
    assert method._plan[2] is not kept and fused_is_used(method)
    assert bits(qdot) == bits(general_step(tick, tasks, limits)[0]) and bits(qdot) != bits(first)


@pytest.mark.parametrize("change", ["position upper", "speed", "joint-limit task lower", "position NaN"])
def test_arrays_changed_in_place_are_honoured(change: str) -> None:
    controller = planar_controller()
    method, tasks, limits = controller.method, controller.tasks, controller.limits
    tick = near_obstacle_tick(controller)
    first = method.step(tick, tasks, limits)
    if change == "position upper":
        limits[0].upper[:] = limits[0].upper * 0.3 - 0.5
    elif change == "speed":
        limits[1].max_speed[:] = 0.05
    elif change == "joint-limit task lower":
        tasks[2].lower[:] = tick.state.q + 0.01
    else:
        limits[0].upper[1] = np.nan
    got = outcome(lambda: method.step(tick, tasks, limits))
    expected = outcome(lambda: general_step(tick, tasks, limits)[0])
    assert expected[0] == "raised" or bits(expected[1]) != bits(first)   # the change matters
    assert got[0] == expected[0]
    assert (got[1:] == expected[1:]) if got[0] == "raised" else bits(got[1]) == bits(expected[1])


@pytest.mark.parametrize("before, after", [("daqp", "osqp"), ("daqp", "closed-form"), ("closed-form", "daqp")])
def test_a_profile_change_is_honoured(before: str, after: str) -> None:
    if "osqp" in (before, after) and "osqp" not in available_solvers():
        pytest.skip("osqp is not installed")
    controller = planar_controller(solver=before)
    tick = near_obstacle_tick(controller)
    controller.method.step(tick, controller.tasks, controller.limits)
    assert fused_is_used(controller.method)
    profile = None if after == "closed-form" else load_profile(after)
    controller.method.profile = profile
    expected = outcome(lambda: WeightedLeastNorm(profile).step(tick, controller.tasks, controller.limits))
    got = outcome(lambda: controller.method.step(tick, controller.tasks, controller.limits))
    assert got[0] == expected[0], (got, expected)
    assert got[1:] == expected[1:] if got[0] == "raised" else bits(got[1]) == bits(expected[1])


# -- e. NaN limits and infeasible problems -----------------------------------------------------

def _nan_position(c):
    c.limits[0].lower = np.where(np.arange(c.robot.n) == 2, np.nan, c.limits[0].lower)


def _nan_speed(c):
    c.limits[1].max_speed = np.where(np.arange(c.robot.n) == 4, np.nan, c.limits[1].max_speed)


def _nan_damper(c):
    c.limits[2].safety_distance = float("nan")


NON_FINITE = {"position": _nan_position, "velocity": _nan_speed, "damper": _nan_damper}


@pytest.mark.parametrize("limit", list(NON_FINITE))
def test_a_nan_limit_is_named_as_the_general_path_names_it(limit: str, monkeypatch) -> None:
    controller = planar_controller()
    tick = near_obstacle_tick(controller)
    controller.method.step(tick, controller.tasks, controller.limits)     # a plan built before the change
    NON_FINITE[limit](controller)
    got = outcome(lambda: controller.method.step(tick, controller.tasks, controller.limits))
    expected = outcome(lambda: general_step(tick, controller.tasks, controller.limits))
    assert got == expected == ("raised", NonFiniteConstraints, f"the hard constraints of {limit} are not finite")
    # through the controller: the same non_finite fault as with the fused path off
    q = tick.state.q
    step = controller.step(q, 0.01)
    fused_off(monkeypatch)
    reference = planar_controller()
    reference.set_target(controller.target_task.target)
    NON_FINITE[limit](reference)
    assert step.fault == reference.step(q, 0.01).fault
    assert step.fault[0] == "non_finite" and limit in step.fault[1]


def test_an_infeasible_problem_fails_as_the_general_path_fails(monkeypatch) -> None:
    # A link inside an obstacle's safety distance must back off, but every joint is held (speed 0).
    controller = planar_controller(**{"controller.safety_distance": 0.03, "controller.damper_influence": 0.05})
    tick = near_obstacle_tick(controller)
    assert np.any(tick.pairs.clearance < 0.03)
    controller.limits[1].max_speed = np.zeros(controller.robot.n)
    got = outcome(lambda: controller.method.step(tick, controller.tasks, controller.limits))
    assert fused_is_used(controller.method)
    expected = outcome(lambda: general_step(tick, controller.tasks, controller.limits))
    assert got == expected and got[1] is NoSolutionFound, (got, expected)
    step = controller.step(tick.state.q, 0.01)
    fused_off(monkeypatch)
    reference = planar_controller(**{"controller.safety_distance": 0.03, "controller.damper_influence": 0.05})
    reference.set_target(controller.target_task.target)
    reference.limits[1].max_speed = np.zeros(reference.robot.n)
    assert step.fault == reference.step(tick.state.q, 0.01).fault
    assert step.fault[0] == "solver_failed"


def test_damper_rows_of_both_infinities_fail_as_the_general_path_fails() -> None:
    # Hostile: a damper stated for dt_ref = 1e-320 s on a tick of 1e-313 s: h = margin / dt
    # overflows to -inf for the pair inside d_s and +inf for the one outside.
    controller = planar_controller()
    tick = near_obstacle_tick(controller)
    tick = Tick(tick.state, tick.pairs, 1e-313)
    limits = [ObstacleDamper(0.5, 0.007, 0.03, 1e-320)]
    with np.errstate(over="ignore", invalid="ignore"):
        h = limits[0].compute_qp_inequalities(tick).h
        assert np.isneginf(h).any() and np.isposinf(h).any()
        got = outcome(lambda: WeightedLeastNorm(PROFILE).step(tick, controller.tasks, limits))
        expected = outcome(lambda: general_step(tick, controller.tasks, limits))
    assert expected[:2] == ("raised", NonFiniteConstraints)
    assert got == expected


# -- the plan's joint count and task axes (the review of issue 12) --------------------------------

@pytest.mark.parametrize("closed_form", [False, True])
def test_one_method_on_arms_of_another_joint_count_is_the_general_paths(arm5, arm20, closed_form: bool) -> None:
    """Tasks and limits without per-joint arrays fit any arm: the plan is rebuilt for each
    joint count (a 5-joint plan on a 20-joint tick wrote past its buffers)."""
    tasks = [EndEffectorTask(1e5, tolerance=0.005), ObstacleTask(2e6, 0.02), DampingTask(50.0)]
    limits = [] if closed_form else [ObstacleDamper(0.5, 0.002, 0.03, 0.01)]
    method = WeightedLeastNorm(None if closed_form else PROFILE)
    scene = Scene(obstacles=(Obstacle(center=(0.1, 0.05), radius=0.01),), goal=(0.1, 0.1))
    rng = np.random.default_rng(3)
    for robot in (arm5, arm20, arm5, arm20):
        state = robot.state(rng.uniform(-0.5, 0.5, robot.n))
        tasks[0].set_target(np.array([0.1, 0.1]))
        tick = Tick(state, link_obstacle_pairs(state, scene), 0.01)
        qdot = method.step(tick, tasks, limits)
        assert qdot.shape == (robot.n,) and fused_is_used(method)
        assert bits(qdot) == bits(general_step(tick, tasks, limits, closed_form)[0])


def test_new_task_axes_make_a_new_plan(arm5) -> None:
    controller = planar_controller()
    method, tasks, limits = controller.method, controller.tasks, controller.limits
    tick = near_obstacle_tick(controller)
    first = method.step(tick, tasks, limits)
    tasks[0].axes = np.array([1.0, 0.25])              # new axes of the task's size: fused again
    qdot = method.step(tick, tasks, limits)
    assert fused_is_used(method) and bits(qdot) == bits(general_step(tick, tasks, limits)[0]) != bits(first)
    tasks[0].axes = np.array([1.0, 0.25, 4.0])         # one more than the planar task's rows
    qdot = method.step(tick, tasks, limits)
    assert not fused_is_used(method) and bits(qdot) == bits(general_step(tick, tasks, limits)[0])
