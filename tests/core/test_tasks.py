"""Eq. (10) joint-limit weights, obstacle activation, and the objective assembly."""

from __future__ import annotations

import numpy as np
import pytest

from fps_qp.tasks import DampingTask, EndEffectorTask, JointLimitTask, ObstacleTask
from fps_qp.tasks import joint_limit_weights, obstacle_activation

from ..conftest import make_step

LOWER, UPPER, RHO, PEAK = np.array([-1.0]), np.array([1.5]), 0.2, 50.0


def w(q: float) -> float:
    return float(joint_limit_weights(np.array([q]), LOWER, UPPER, RHO, PEAK)[0])


def test_eq10_values() -> None:
    assert w(0.0) == 0.0 and w(1.2) == 0.0                      # free zone
    assert w(-1.0) == pytest.approx(PEAK) and w(1.5) == pytest.approx(PEAK)   # at the limits
    assert w(-3.0) == PEAK and w(2.0) == PEAK                     # beyond
    # Halfway up the ramp: W/2 (1 + cos(pi/2)) = W/2.
    assert w(-1.0 + RHO / 2) == pytest.approx(PEAK / 2)
    assert w(1.5 - RHO / 2) == pytest.approx(PEAK / 2)
    # The paper's middle branch, evaluated literally at a point of the lower ramp.
    q = -1.0 + 0.3 * RHO
    assert w(q) == pytest.approx(PEAK / 2 * (1 + np.cos(np.pi * (q - LOWER[0]) / RHO)))


def test_eq10_is_continuous_and_monotone_in_the_ramps() -> None:
    qs = np.linspace(-1.2, 1.7, 20001)
    ws = joint_limit_weights(qs, np.full_like(qs, -1.0), np.full_like(qs, 1.5), RHO, PEAK)
    assert np.max(np.abs(np.diff(ws))) < PEAK * 0.002       # no jumps on a fine grid
    lower_ramp = (qs >= -1.0) & (qs <= -1.0 + RHO)
    assert np.all(np.diff(ws[lower_ramp]) <= 1e-12)
    upper_ramp = (qs >= 1.5 - RHO) & (qs <= 1.5)
    assert np.all(np.diff(ws[upper_ramp]) >= -1e-12)


def test_obstacle_activation_is_smooth_from_contact_to_influence() -> None:
    c = np.linspace(-0.01, 0.05, 6001)
    a = obstacle_activation(c, 0.04)
    assert a[0] == 1.0 and a[-1] == 0.0
    assert obstacle_activation(np.array([0.02]), 0.04)[0] == pytest.approx(0.5)
    assert np.all(np.diff(a) <= 1e-12) and np.max(np.abs(np.diff(a))) < 1e-3


def test_objectives_assemble_eq22_terms(arm5, scene) -> None:
    q = np.radians([30, 40, 50, 20, -10])
    step = make_step(arm5, q, scene)
    J = step.task_jacobian
    H, c = step.primary.compute_qp_objective(step.tick)
    np.testing.assert_allclose(H, 1e5 * J.T @ J)
    np.testing.assert_allclose(c, 1e5 * J.T @ step.xdot)
    H, c = DampingTask(50).compute_qp_objective(step.tick)
    np.testing.assert_allclose(H, 50 * np.eye(5))
    H, _ = JointLimitTask(50, arm5.lower, arm5.upper, np.radians(10)).compute_qp_objective(step.tick)
    np.testing.assert_allclose(H, np.diag(joint_limit_weights(q, arm5.lower, arm5.upper, np.radians(10), 50)))


def test_obstacle_task_uses_only_pairs_inside_the_influence(arm5, scene) -> None:
    q = np.zeros(5)  # stretched: only obstacle 5, 38 mm above the last link, is inside d0 = 40 mm
    step = make_step(arm5, q, scene)
    active = step.pairs.clearance < step.influence_distance
    assert active.any() and not active.all()
    H, c = ObstacleTask(2e7, step.influence_distance).compute_qp_objective(step.tick)
    sel = step.pairs.select(active)
    rows = sel.rows(step.state)
    weights = 2e7 * obstacle_activation(sel.clearance, step.influence_distance)
    np.testing.assert_allclose(H, rows.T @ np.diag(weights) @ rows)
    assert np.all(c == 0)  # xdot_c = 0 (Eq. 22)
    # H is positive semi-definite and rank <= active pairs.
    assert np.linalg.eigvalsh(H).min() > -1e-6


@pytest.mark.parametrize("n, count", [(2, 1), (5, 3), (7, 12), (20, 57)])
def test_the_obstacle_terms_are_the_plain_sums_bit_for_bit(n: int, count: int) -> None:
    """``obstacle_terms`` copies the rows out and runs four sums side by side: each element
    of H is still ``sum_k rows[k, a] * (w[k] rows[k, b])`` in k order, so the same bits as
    the plain triple loop (written here in Python), for any n (not only multiples of 4)."""
    from fps_qp.geometry import rows_kernel
    from fps_qp.tasks.obstacles import _activation, obstacle_terms

    rng = np.random.default_rng(n * 100 + count)
    pairs = count + 3
    jw = rng.normal(size=(6, n))
    point, normal = rng.normal(size=(pairs, 3)), rng.normal(size=(pairs, 3))
    link = rng.integers(0, n, pairs).astype(np.int64)
    support = np.tril(np.ones((n, n), dtype=bool))
    influence = 0.04
    clearance = np.concatenate([rng.uniform(0.0, influence, count), [0.05, 0.06, 0.5]])
    rng.shuffle(clearance)
    H = rng.normal(size=(n, n))
    expected = H.copy()
    obstacle_terms(jw, support, point, normal, link, clearance, 3e4, influence, H)
    index = np.flatnonzero(clearance < influence)
    w = [3e4 * _activation(clearance[p], influence) for p in index]
    rows = np.empty((index.size, n))
    rows_kernel(jw, point, normal, link, index.astype(np.int64), support, rows)
    for a in range(n):
        for b in range(n):
            acc = 0.0
            for k in range(index.size):
                acc += float(rows[k, a]) * (w[k] * float(rows[k, b]))
            expected[a, b] += acc
    assert H.view(np.int64).tobytes() == expected.view(np.int64).tobytes()
