"""Obstacle avoidance (Eq. 12-17): damp each near link's motion along its obstacle normal."""

from __future__ import annotations

import math

import numpy as np

from ..compiled import jit
from ..geometry import rows_kernel
from .base import Task, Tick

__all__ = ["ObstacleTask", "obstacle_activation"]


@jit
def _activation(clearance, influence):  # pragma: no cover - compiled
    ratio = min(max(clearance / influence, 0.0), 1.0)
    return 0.5 * (1.0 + math.cos(math.pi * ratio))


@jit
def obstacle_terms(jw, support, point, normal, link, clearance, weight, influence, H):  # pragma: no cover
    """``H += Jc^T Wc Jc`` over the pairs inside ``d0`` (Eq. 16, ``xdot_c = 0``).

    Each active pair's row ``J_ci = -u_i^T J_{s_ci}`` is weighted by ``wc`` times the
    activation of Eq. (10)'s shape: 1 at contact, 0 at ``d0``.
    """
    if influence <= 0.0:
        return
    count = 0
    for p in range(clearance.shape[0]):
        if clearance[p] < influence:
            count += 1
    if count == 0:
        return
    n = H.shape[0]
    index = np.empty(count, dtype=np.int64)
    w = np.empty(count)
    k = 0
    for p in range(clearance.shape[0]):
        if clearance[p] < influence:
            index[k] = p
            w[k] = weight * _activation(clearance[p], influence)
            k += 1
    rows = np.empty((count, n))
    rows_kernel(jw, point, normal, link, index, support, rows)
    # H[a, b] += sum over k of rows[k, a] * (w[k] rows[k, b]), each sum in k order; the
    # columns are copied out contiguous and four sums run side by side (the same operations
    # in the same order for each element, so the same bits, without waiting on one sum).
    cols = np.empty((n, count))
    weighted = np.empty((n, count))
    for k in range(count):
        for a in range(n):
            cols[a, k] = rows[k, a]
            weighted[a, k] = w[k] * rows[k, a]
    for a in range(n):
        ca = cols[a]
        b = 0
        while b + 4 <= n:
            w0, w1, w2, w3 = weighted[b], weighted[b + 1], weighted[b + 2], weighted[b + 3]
            s0 = s1 = s2 = s3 = 0.0
            for k in range(count):
                x = ca[k]
                s0 += x * w0[k]
                s1 += x * w1[k]
                s2 += x * w2[k]
                s3 += x * w3[k]
            H[a, b] += s0
            H[a, b + 1] += s1
            H[a, b + 2] += s2
            H[a, b + 3] += s3
            b += 4
        while b < n:
            wb = weighted[b]
            acc = 0.0
            for k in range(count):
                acc += ca[k] * wb[k]
            H[a, b] += acc
            b += 1


def obstacle_activation(clearance: np.ndarray, influence: float) -> np.ndarray:
    """The activation of each pair: 1 at contact, 0 at ``influence`` (``d0``) and beyond.

    Args:
        clearance: Distance from the obstacle surface [m].
        influence: ``d0`` [m], > 0.
    """
    return np.array([_activation(float(c), float(influence)) for c in np.ravel(clearance)]).reshape(np.shape(clearance))


class ObstacleTask(Task):
    """``(Jc qdot)^T Wc (Jc qdot)`` over the pairs inside ``d0``, ``xdot_c = 0`` (Eq. 22).

    With ``xdot_c = 0`` this slows a link's motion along the obstacle normal in both
    directions: it brakes an approach but never pushes away.

    Args:
        weight: ``wc`` [1/m^2]. The paper's 20 per mm^2 is 2e7 per m^2.
        influence: ``d0`` [m], measured from the obstacle surface: a pair is active below it.
    """

    name = "obstacle"
    reads_feedforward = False

    def __init__(self, weight: float, influence: float) -> None:
        super().__init__(weight)
        self.influence = float(influence)

    def _add_terms(self, tick: Tick, H: np.ndarray, c: np.ndarray) -> None:
        pairs = tick.pairs
        if not len(pairs):
            return
        state = tick.state
        obstacle_terms(state.jacobian_world, state.support, pairs.point, pairs.normal,
                       np.ascontiguousarray(pairs.link, dtype=np.int64),
                       pairs.clearance, self.weight, self.influence, H)
