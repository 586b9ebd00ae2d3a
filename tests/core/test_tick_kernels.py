"""The per-tick kernels and caches of issue 12 against the numpy expressions they replace.

``position_bounds`` is ``(lower - q) / dt`` bit for bit (signed zeros, the infinite bounds of
continuous joints, overflow and underflow, NaN); ``first_chain_self_collision`` is
``first_self_collision`` of the gathered segments (and the brute-force reference) on random
chains with zero-length links and on the Panda's solid links; ``commanded_kernel`` is the
rule ``xdot = K e`` clipped to the tip speed as numpy computed it, overflow included; the
controller's distance cache follows a tolerance change and a new target; the end-effector
task's Jacobian cache follows a new target (a pose Jacobian depends on the error).
Each test runs compiled and, under ``FPS_QP_NUMBA=0``, interpreted.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import fps_qp
from fps_qp.compiled import COMPILED
from fps_qp.geometry import SELF_CONTACT_DISTANCE, first_chain_self_collision, first_self_collision
from fps_qp.limits import JointPositionLimit
from fps_qp.limits.joints import position_bounds
from fps_qp.task_space import TaskSpace
from fps_qp.tasks import EndEffectorTask, Tick
from fps_qp.tasks.primary import commanded, commanded_kernel

from ..conftest import EXPERIMENTS
from ..reference import first_self_collision_reference


def bits(a) -> tuple:
    a = np.ascontiguousarray(a, dtype=np.float64)
    return a.shape, a.view(np.int64).tobytes()


def assert_bits(got, expected, context=None) -> None:
    assert bits(got) == bits(expected), (got, expected, context)


# -- position_bounds -------------------------------------------------------------------------

SPECIAL = np.array([0.0, -0.0, np.inf, -np.inf, 5e-324, -5e-324, 2.2250738585072014e-308, 1.7976931348623157e308,
                    -1.7976931348623157e308, 1e-300, -1e300, 1.0, -1.0, np.pi, np.nan])


def _bounds_reference(lower, upper, q, dt):
    with np.errstate(all="ignore"):
        return (lower - q) / dt, (upper - q) / dt


def _bounds_kernel(lower, upper, q, dt):
    lb, ub = np.empty(q.size), np.empty(q.size)
    with np.errstate(all="ignore"):     # interpreted, the kernel's scalar arithmetic warns as numpy's does
        position_bounds(lower, upper, q, float(dt), lb, ub)
    return lb, ub


def _random_values(rng: np.random.Generator, n: int) -> np.ndarray:
    values = rng.normal(size=n) * 10.0 ** rng.integers(-320, 308, size=n).astype(float)
    special = rng.random(n) < 0.3
    values[special] = rng.choice(SPECIAL, size=int(special.sum()))
    return values


def test_position_bounds_are_numpys_expression_bit_for_bit() -> None:
    rng = np.random.default_rng(0)
    for _ in range(400):
        n = int(rng.integers(1, 25))
        lower, upper, q = (_random_values(rng, n) for _ in range(3))
        dt = float(rng.choice([0.01, 1e-3, 0.2, 5e-324, 1e-310, 1e300, 1.0, 3.0]))
        for got, expected in zip(_bounds_kernel(lower, upper, q, dt), _bounds_reference(lower, upper, q, dt)):
            assert_bits(got, expected, (lower, upper, q, dt))


def test_position_bounds_signed_zeros_and_continuous_joints() -> None:
    # At a limit the bound is +0 (x - x), a -0 limit at q = +0 gives -0 / dt = -0; a
    # continuous joint's infinite limits stay infinite; an overflow is inf, an underflow 0.
    lower = np.array([0.0, -0.0, -np.inf, -1.0, -1e308, -1e-310])
    upper = np.array([0.0, 0.0, np.inf, 1.0, 1e308, 1e-310])
    q = np.array([0.0, 0.0, 0.3, -1.0, 0.0, 0.0])
    lb, ub = _bounds_kernel(lower, upper, q, 0.01)
    assert np.signbit(lb).tolist() == [False, True, True, False, True, True]
    assert lb[2] == -np.inf and ub[2] == np.inf and lb[4] == -np.inf and ub[4] == np.inf
    assert lb[3] == 0.0 and not np.signbit(lb[3])
    for got, expected in zip((lb, ub), _bounds_reference(lower, upper, q, 0.01)):
        assert_bits(got, expected)


floats = st.floats(allow_nan=True, allow_infinity=True, allow_subnormal=True, width=64)


@settings(max_examples=300, deadline=None)
@given(data=st.lists(st.tuples(floats, floats, floats), min_size=1, max_size=12),
       dt=st.floats(min_value=5e-324, max_value=1e308, allow_subnormal=True))
def test_position_bounds_hypothesis(data, dt: float) -> None:
    lower, upper, q = (np.array(column, dtype=float) for column in zip(*data))
    for got, expected in zip(_bounds_kernel(lower, upper, q, dt), _bounds_reference(lower, upper, q, dt)):
        assert_bits(got, expected)


def test_the_limit_gives_the_kernels_bounds_and_broadcasts_as_numpy() -> None:
    rng = np.random.default_rng(1)
    q = _random_values(rng, 7)
    state = type("State", (), {"q": q})()
    for lower, upper in [(_random_values(rng, 7), _random_values(rng, 7)), (-1.5, 2.0), (np.array([-0.0]), np.inf)]:
        tick = Tick(state, None, 0.01)
        with np.errstate(all="ignore"):
            box = JointPositionLimit(np.broadcast_to(lower, (7,)) if np.ndim(lower) == 0 else lower,
                                     upper).compute_qp_bounds(tick)
        expected = _bounds_reference(np.asarray(lower, dtype=float), np.asarray(upper, dtype=float), q, 0.01)
        assert_bits(box.lb, expected[0])
        assert_bits(box.ub, expected[1])


# -- first_chain_self_collision --------------------------------------------------------------

def random_chain(rng: np.random.Generator, links: int, d: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Joint points of a crumpled chain (steps in a small box, so that links cross) with some
    zero-length links, and the rows of its solid links as :class:`Robot` keeps them (or
    arbitrary start and end rows)."""
    steps = rng.normal(size=(links, d)) * rng.choice([0.02, 0.1, 1.0])
    steps[rng.random(links) < 0.25] = 0.0                  # zero-length links (a Panda's joints 1-2, 5-6)
    points = np.vstack([np.zeros((1, d)), np.cumsum(steps, axis=0)])
    if d == 2 and rng.random() < 0.5:
        points = np.column_stack([points, np.zeros(len(points))])     # a planar chain in 3-D rows
    lengths = np.linalg.norm(np.diff(points, axis=0), axis=1)
    solid = np.flatnonzero(lengths > 1e-9)
    if rng.random() < 0.5:
        return points, solid, solid + 1
    # any rows: a link may span several joint points, or run backwards
    return points, rng.permutation(links + 1)[:links // 2 + 1], rng.integers(0, links + 1, size=links // 2 + 1)


def test_the_chain_check_is_first_self_collision_of_the_solid_links() -> None:
    rng = np.random.default_rng(2)
    hits = misses = 0
    for _ in range(400):
        points, starts, ends = random_chain(rng, int(rng.integers(1, 30)), int(rng.choice([2, 3])))
        contact = float(rng.choice([SELF_CONTACT_DISTANCE, 0.0, 0.01, 0.05]))
        got = first_chain_self_collision(points, starts, ends, contact)
        expected = first_self_collision(points.take(starts, axis=0), points.take(ends, axis=0), contact)
        assert got == expected, (points, starts, contact)
        brute = first_self_collision_reference(points[starts], points[ends], contact) if starts.size >= 3 else None
        assert got == brute
        hits += got is not None
        misses += got is None and starts.size >= 3
    assert hits >= 50 and misses >= 50, (hits, misses)


def test_the_chain_check_reads_any_layout_of_the_points() -> None:
    rng = np.random.default_rng(3)
    for _ in range(50):
        points, starts, ends = random_chain(rng, 12, 3)
        expected = first_self_collision(points[starts], points[ends], 0.01)
        wide = np.zeros((points.shape[0], 7))
        wide[:, 2:5] = points
        for layout in (np.asfortranarray(points), wide[:, 2:5], points[::-1][::-1]):
            assert first_chain_self_collision(layout, starts, ends, 0.01) == expected
    assert first_chain_self_collision(np.zeros((3, 3)), np.array([0, 1]), np.array([1, 2])) is None


def test_the_panda_fault_check_is_the_segment_check() -> None:
    controller = fps_qp.Controller.from_config(fps_qp.load_config(EXPERIMENTS / "panda_spheres.yaml"))
    robot = controller.robot
    starts, ends = robot.solid_link_ends
    assert starts.size < robot.n                               # the Panda has zero-length links
    rng = np.random.default_rng(4)
    hits = 0
    for _ in range(200):
        q = rng.uniform(robot.lower, robot.upper)
        points = robot.state(q).joint_points
        for contact in (SELF_CONTACT_DISTANCE, 0.05, 0.12):
            got = first_chain_self_collision(points, starts, ends, contact)
            assert got == first_self_collision(points.take(starts, axis=0), points.take(ends, axis=0), contact)
            hits += got is not None
    assert hits >= 20


# -- commanded_kernel ------------------------------------------------------------------------

def commanded_reference(error: np.ndarray, gain: float, max_speed: float) -> np.ndarray:
    """The rule as TaskSpace.commanded computed it before the kernel."""
    with np.errstate(over="ignore", invalid="ignore"):
        xdot = gain * error
        speed = math.sqrt(xdot.dot(xdot))
        return xdot if speed <= max_speed else xdot * (max_speed / speed)


def quiet(function, *args):
    with np.errstate(over="ignore", invalid="ignore"):
        return function(*args)


def test_commanded_velocity_is_the_numpy_rule_bit_for_bit() -> None:
    rng = np.random.default_rng(5)
    clipped = 0
    for i in range(3000):
        error = rng.normal(size=2 + i % 2) * 10.0 ** rng.uniform(-9, 1)
        if i % 17 == 0:
            error[0] = -0.0
        gain = float(10.0 ** rng.uniform(-2, 3))
        max_speed = float(rng.choice([0.05, 0.5, np.inf, 10.0 ** rng.uniform(-4, 1)]))
        expected = commanded_reference(error, gain, max_speed)
        assert_bits(quiet(commanded_kernel, error, gain, max_speed), expected, (error, gain, max_speed))
        clipped += not np.array_equal(expected, gain * error)
    assert 500 < clipped < 2500, clipped


@pytest.mark.parametrize("error, gain, max_speed", [
    ([1.0, 2.0], 1e300, 0.5),            # the square overflows: the clip scales by 0
    ([1e10, 1e10, 0.0], 1e300, 0.5),     # K e itself overflows: inf * 0 is NaN, as before
    ([1e-200, 0.0], 1e300, np.inf),
    ([1e200, 1e200], 1.0, np.inf),        # speed inf <= inf: not clipped
    ([0.0, -0.0], 5.0, 0.5),
    ([3.0, 4.0], 1.0, 5.0),               # exactly at the clip
    ([np.nan, 0.0], 1.0, 1.0),
    ([1e-320, 1e-320, 1e-320], 1.0, 0.0),
])
def test_commanded_velocity_edges(error, gain: float, max_speed: float) -> None:
    error = np.array(error)
    expected = commanded_reference(error, gain, max_speed)
    assert_bits(quiet(commanded_kernel, error, gain, max_speed), expected)
    for space in (TaskSpace("planar"), TaskSpace("position")):
        if len(space.rows) == error.size:
            assert_bits(quiet(space.commanded, error, gain, max_speed), expected)


def test_an_overflowing_square_does_not_warn() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert_bits(commanded(np.array([1.0, 2.0]), 1e300, 0.5), [0.0, 0.0])
        assert_bits(TaskSpace("planar").commanded(np.array([1.0, 2.0]), 1e300, 0.5), [0.0, 0.0])


def test_the_task_commands_the_rule_at_its_error(arm5) -> None:
    rng = np.random.default_rng(6)
    task = EndEffectorTask(1e5, gain=30.0, max_tip_speed=0.2)
    for _ in range(50):
        state = arm5.state(rng.uniform(arm5.lower, arm5.upper))
        task.set_target(rng.uniform(-0.3, 0.3, 2))
        assert_bits(task.commanded_velocity(state, 0.01), commanded_reference(task.error(state), 30.0, 0.2))


# -- the controller's distance cache and the task's Jacobian cache ----------------------------

def pose_controller() -> fps_qp.Controller:
    config = fps_qp.load_config(EXPERIMENTS / "panda_spheres.yaml",
                                {"controller.task": "pose", "controller.method": "wln"})
    return fps_qp.Controller.from_config(config)


def fresh_distance(controller: fps_qp.Controller, q: np.ndarray) -> float:
    state = controller.robot.state(q)
    error = controller.space.error(state, controller.target_task.target)
    return controller.space.distance(error, controller.tolerance)


def test_the_distance_follows_the_tolerance_and_the_target() -> None:
    controller = pose_controller()
    assert controller.space.kind == "pose"
    q = controller.q0
    here = controller.evaluate(q).state
    tip = controller.space.measure(here)
    turned = tip.copy()
    turned[3:] = [0.0, 0.0, math.sin(0.2), math.cos(0.2)]     # mostly a rotation error: the tolerance scales it
    controller.set_target(tip[:3] + [0.001, 0.0, 0.0], turned[3:])
    first = controller.distance(q)
    assert first == fresh_distance(controller, q) and controller.distance(q) == first
    controller.tolerance = 0.02
    assert controller.distance(q) == fresh_distance(controller, q) != first
    controller.tolerance = 0.005
    assert controller.distance(q) == first
    controller.set_target(tip[:3] + [0.05, 0.0, 0.0], tip[3:])
    moved = controller.distance(q)
    assert moved == fresh_distance(controller, q) != first
    assert not controller.target_reached(q)
    controller.set_target(tip[:3], tip[3:])                      # the arm's own pose: reached at once
    assert controller.distance(q) == fresh_distance(controller, q) <= 1e-12
    assert controller.target_reached(q)
    step = controller.step(q, 0.01)
    assert step.distance == fresh_distance(controller, q)


def test_the_planar_distance_follows_the_target(arm5) -> None:
    from fps_qp.scene import Scene

    controller = fps_qp.Controller(arm5, Scene(goal=np.array([0.1, 0.2])), [EndEffectorTask(1e5)])
    q = np.radians([10.0, 20.0, 30.0, 0.0, 0.0])
    for target in ([0.1, 0.2], [0.2, 0.1], [0.2, 0.1], [0.0, 0.3]):
        controller.set_target(target)
        assert controller.distance(q) == fresh_distance(controller, q)
        step = controller.step(q, 0.01)
        assert step.distance == fresh_distance(controller, q)
        assert controller.distance(step.q_next) == fresh_distance(controller, step.q_next)


@pytest.mark.parametrize("kind", ["pose", "position"])
def test_the_task_jacobian_follows_a_new_target(kind: str) -> None:
    robot = pose_controller().robot
    space = TaskSpace(kind)
    task = EndEffectorTask(1e5, space)
    rng = np.random.default_rng(7)
    state = robot.state(rng.uniform(0.5 * robot.lower, 0.5 * robot.upper))
    here = space.measure(state)
    changed = 0
    for angle in (0.0, 0.3, 1.0, 2.5):
        target = here.copy()
        target[:3] += rng.normal(0, 0.05, 3)
        if kind == "pose":
            axis = rng.normal(size=3)
            axis /= np.linalg.norm(axis)
            target[3:] = np.r_[axis * math.sin(angle / 2), math.cos(angle / 2)]
        before = task.jacobian(state).copy() if task.target is not None else None
        task.set_target(target)
        J = task.jacobian(state)                                   # the same state object: the cache
        assert_bits(J, space.jacobian(state, space.error(state, target)))
        assert J is task.jacobian(state)                           # computed once per state
        changed += before is not None and bits(before) != bits(J)
    assert changed == (3 if kind == "pose" else 0)                 # the pose Jacobian depends on the error
