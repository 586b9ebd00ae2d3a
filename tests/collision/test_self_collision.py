"""Self-collision avoidance: capsule distances, their rows, the choice of pairs, the damper,
and a scene that folds the arm into itself."""

from __future__ import annotations

import csv

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import fps_qp
from fps_qp.build import build_limits, build_robot
from fps_qp.config import config_from_dict
from fps_qp.errors import ConfigError
from fps_qp.limits import SelfCollisionDamper
from fps_qp.robot import Robot
from fps_qp.self_collision import SelfCollisionModel, capsule_distances, find_srdf, self_collision_pairs
from fps_qp.tasks import Tick
from fps_qp.geometry import ObstaclePairs

#: The capsule distance's error per step of the dampers' first-order guarantee [m].
FIRST_ORDER = 1e-5


def _point_segment(p: np.ndarray, b0: np.ndarray, b1: np.ndarray) -> np.ndarray:
    """Distance of points from segments, row by row, shape (m,)."""
    d = b1 - b0
    dd = np.einsum("mi,mi->m", d, d)
    t = np.clip(np.einsum("mi,mi->m", p - b0, d) / np.maximum(dd, 1e-300), 0.0, 1.0)
    return np.linalg.norm(p - (b0 + t[:, None] * d), axis=1)


def _segment_reference(a0, a1, b0, b1) -> np.ndarray:
    """Segment distances, row by row, by golden-section search over the first segment's
    parameter (the distance to a segment is convex along a line), independent of Ericson's
    closed form."""
    a0, a1, b0, b1 = (np.atleast_2d(np.asarray(v, dtype=float)) for v in (a0, a1, b0, b1))
    f = lambda s: _point_segment(a0 + s[:, None] * (a1 - a0), b0, b1)   # noqa: E731
    lo, hi = np.zeros(a0.shape[0]), np.ones(a0.shape[0])
    ratio = (np.sqrt(5) - 1) / 2
    for _ in range(80):
        m1, m2 = hi - ratio * (hi - lo), lo + ratio * (hi - lo)
        left = f(m1) < f(m2)
        hi, lo = np.where(left, m2, hi), np.where(left, lo, m1)
    return np.minimum.reduce([f(lo * 0), f(lo * 0 + 1), f(0.5 * (lo + hi))])


def _reference_distance(points: np.ndarray, i, j, radii: np.ndarray) -> np.ndarray:
    """Capsule distances of the link pairs (i, j) at joint points ``points`` ((n+1, 3), or
    (m, n+1, 3) for m configurations), from :func:`_segment_reference`."""
    points = np.asarray(points).reshape(-1, *np.shape(points)[-2:])
    i, j = np.broadcast_to(i, points.shape[:1] + np.shape(i)), np.broadcast_to(j, points.shape[:1] + np.shape(j))
    m = np.arange(points.shape[0])[:, None] if i.ndim > 1 else np.arange(points.shape[0])
    dist = _segment_reference(points[m, i].reshape(-1, 3), points[m, i + 1].reshape(-1, 3),
                              points[m, j].reshape(-1, 3), points[m, j + 1].reshape(-1, 3))
    return dist.reshape(i.shape) - radii[i] - radii[j]


@pytest.fixture(scope="module")
def panda() -> Robot:
    robot = Robot.from_example_robot_data("panda")
    robot.link_radii = np.full(robot.n, 0.06)
    return robot


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-1, 1), min_size=12, max_size=12), st.sampled_from([0.0, 1e-3, 0.05]))
def test_capsule_distance_matches_reference(coords, radius):
    """Random segments (some degenerate, some parallel): the kernel's distance and witness
    points against the reference segment distance."""
    points = np.array(coords).reshape(4, 3)
    points[3] = points[2] if coords[0] > 0.8 else points[3]          # a zero-length segment now and then
    if coords[1] > 0.8:
        points[3] = points[2] + (points[1] - points[0])               # parallel
    # links 0 (points 0-1) and 2 (points 2-3); link 1 is the segment between them
    radii = np.full(3, radius)
    pairs = capsule_distances(points, np.array([0]), np.array([2]), radii)
    assert pairs.clearance[0] == pytest.approx(float(_reference_distance(points, 0, 2, radii)[0]), abs=1e-8)
    gap = pairs.point_a[0] - pairs.point_b[0]
    assert np.linalg.norm(gap) - 2 * radius == pytest.approx(pairs.clearance[0], abs=1e-12)


def test_rows_match_finite_differences(panda):
    """``-rows @ dq`` is the change of each pair's distance along ``dq`` (central differences)."""
    model = SelfCollisionModel(panda, 0.01)
    rng = np.random.default_rng(3)
    checked = 0
    for _ in range(20):
        q = rng.uniform(panda.lower, panda.upper)
        state = panda.state(q)
        pairs = model.pairs(state)
        rows = pairs.rows(state)
        h = 1e-6
        for k in range(panda.n):
            dq = np.zeros(panda.n)
            dq[k] = h
            plus = capsule_distances(panda.state(q + dq).joint_points, model.first, model.second, model.radii)
            minus = capsule_distances(panda.state(q - dq).joint_points, model.first, model.second, model.radii)
            fd = (plus.clearance - minus.clearance) / (2 * h)
            smooth = np.abs(plus.clearance - 2 * pairs.clearance + minus.clearance) < 1e-9   # off the kinks
            np.testing.assert_allclose(-rows[smooth, k], fd[smooth], atol=1e-6)
            checked += int(smooth.sum())
    assert checked > 500


def test_pairs_from_the_srdf(panda):
    """The Panda's SRDF leaves its upper arm free to meet the wrist and the hand; link 5
    (zero length) touches link 7 through the 8.8 cm link 6 whatever the pose, and is left out."""
    first, second, source = self_collision_pairs(panda, 0.01)
    assert source.startswith("srdf") and source.endswith("panda.srdf")
    assert list(zip(first.tolist(), second.tolist())) == [(0, 4), (0, 5), (0, 6), (1, 4), (1, 5), (1, 6)]


def test_pairs_without_srdf_skip_adjacent_links():
    """A planar chain has no SRDF: every pair with a link between them is checked."""
    robot = Robot.planar_chain(5, 0.067, 100.0)
    assert find_srdf(robot) is None
    first, second, source = self_collision_pairs(robot, 0.01)
    assert source == "all non-adjacent pairs"
    assert list(zip(first.tolist(), second.tolist())) == [(0, 2), (0, 3), (0, 4), (1, 3), (1, 4), (2, 4)]


@pytest.mark.parametrize("form", ["step", "neo"])
def test_damper_rows_and_names(panda, form):
    """A row per pair inside the influence distance, bounding the approach by the margin
    with the obstacle damper's rate; named by its two links."""
    model = SelfCollisionModel(panda, 0.01)
    damper = SelfCollisionDamper(model, 0.5, 0.01, 0.3, 0.01, form, 1.0)
    state = panda.state(np.radians([0, -45, 0, -135, 0, 90, 45]))
    tick = Tick(state, ObstaclePairs.empty(), 0.01)
    pairs = model.pairs(state)
    near = pairs.clearance < 0.3
    assert 0 < near.sum() < len(pairs)
    G, h = damper.compute_qp_inequalities(tick)
    np.testing.assert_allclose(G, pairs.rows(state)[near])
    rate = 0.5 / 0.01 if form == "step" else 1.0 / (0.3 - 0.01)
    np.testing.assert_allclose(h, rate * (pairs.clearance[near] - 0.01))
    names = damper.row_names(tick)
    assert len(names) == near.sum() and names[0].startswith("self_collision links ")


def _fold_config(avoid: bool, form: str = "step", gain: float | None = 10.0):
    """The 5-link arm, folded, sent to a goal 5 cm above its base: its last links sweep
    across its first ones unless the dampers hold them apart."""
    return config_from_dict({
        "robot": {"planar_chain": {"links": 5, "link_length": 0.067, "joint_limit_deg": 150},
                  "initial_q_deg": [0, -60, 0, 60, -30], "link_radii": [0.005]},
        "scene": {"goal": [0.0, 0.05]},
        "planner": {"min_reach": 0.025},
        "controller": {"method": "wln", "solver": "daqp", "hard_joint_limits": True, "max_iterations": 3000,
                       "self_collision_avoidance": avoid, "damper_form": form, "gain": gain}})


def test_fold_collides_without_avoidance():
    result = fps_qp.run(_fold_config(False))
    assert result.reason_code == "self_collision"


@pytest.mark.parametrize("gain", [10.0, None], ids=["K=10", "default rule"])
@pytest.mark.parametrize("form", ["step", "neo"])
def test_fold_reaches_with_avoidance(tmp_path, form, gain):
    """Reached, and at every iteration every link pair (every non-adjacent pair, by the
    reference distance) is at least the safety distance apart, to first order: the dampers
    are linear, so a step falls short by its second-order term, which grows with the step
    (the default rule's are about 5x K = 10's: 0.018 and 0.027 mm seen, against 0.9 and
    1.5 um at K = 10)."""
    config = _fold_config(True, form, gain)
    result = fps_qp.run(config, out_dir=tmp_path)
    assert result.status == "reached", result.reason
    robot = build_robot(config)
    radii = robot.link_radii
    with open(tmp_path / "trajectory.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) > 100
    points = np.array([robot.state(np.array([float(row[f"joint{k + 1}"]) for k in range(robot.n)])).joint_points
                       for row in rows])
    i, j = np.triu_indices(robot.n, k=2)
    worst = _reference_distance(points, i, j, radii).min()
    tolerance = FIRST_ORDER if gain == 10.0 else 5 * FIRST_ORDER
    assert worst >= config.controller.self_collision_distance - tolerance


def test_config_keys_checked():
    base = _fold_config(True)
    with pytest.raises(ConfigError, match="self_collision_influence.*must be >"):
        base.replace({"controller.self_collision_influence": 0.005})
    with pytest.raises(ConfigError, match="hard constraints need the QP form"):
        base.replace({"controller.solver": "closed-form"})
    assert not any(isinstance(limit, SelfCollisionDamper)
                   for limit in build_limits(_fold_config(False), build_robot(base)))


def test_soft_task_unfolds_the_closed_form(tmp_path):
    """The soft task alone (closed form, no hard constraint) keeps the folding arm's links
    apart: the run that crosses without it reaches, every pair at a positive distance."""
    config = _fold_config(False).replace({"controller.solver": "closed-form", "controller.hard_joint_limits": False,
                                          "weights.self_collision": 1e6})
    result = fps_qp.run(config, out_dir=tmp_path)
    assert result.status == "reached", result.reason
    robot = build_robot(config)
    with open(tmp_path / "trajectory.csv") as f:
        points = np.array([robot.state(np.array([float(row[f"joint{k + 1}"]) for k in range(robot.n)])).joint_points
                           for row in csv.DictReader(f)])
    i, j = np.triu_indices(robot.n, k=2)
    assert _reference_distance(points, i, j, robot.link_radii).min() > 0
    without = fps_qp.run(config.replace({"weights.self_collision": 0.0}))
    assert without.reason_code == "self_collision"


def test_soft_task_term_is_the_weighted_rows(panda):
    """``H`` gains ``sum w_i r_i^T r_i`` over the near pairs, ``w_i`` the obstacle task's activation."""
    from fps_qp.tasks import obstacle_activation
    from fps_qp.tasks.self_collision import SelfCollisionTask

    model = SelfCollisionModel(panda, 0.01)
    task = SelfCollisionTask(model, 1e4, 0.3)
    state = panda.state(np.radians([0, -45, 0, -135, 0, 90, 45]))
    H, c = task.compute_qp_objective(Tick(state, ObstaclePairs.empty(), 0.01))
    pairs = model.pairs(state)
    near = pairs.clearance < 0.3
    rows = pairs.rows(state)[near]
    w = 1e4 * obstacle_activation(pairs.clearance[near], 0.3)
    np.testing.assert_allclose(H, sum(wk * np.outer(r, r) for wk, r in zip(w, rows)), rtol=1e-12)
    assert not c.any()
