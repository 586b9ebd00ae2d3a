"""Obstacle avoidance (Eq. 12-17): damp each near link's motion along its obstacle normal."""

from __future__ import annotations

import numpy as np

from .base import Objective, StepInput, Task


def obstacle_activation(clearance: np.ndarray, influence: float) -> np.ndarray:
    """Smooth activation of a pair, the shape of Eq. (10): 1 at contact, 0 at ``d0``.

    Args:
        clearance: Distance from the obstacle surface [m].
        influence: ``d0`` [m], > 0.
    """
    ratio = np.clip(clearance / influence, 0.0, 1.0)
    return 0.5 * (1.0 + np.cos(np.pi * ratio))


class ObstacleTask(Task):
    """``(Jc qdot)^T Wc (Jc qdot)`` over the pairs inside ``d0``, ``xdot_c = 0`` (Eq. 22).

    Each active pair contributes the row ``J_ci = -u_i^T J_{s_ci}`` (Eq. 16) weighted by
    ``wc * activation(clearance)``. With ``xdot_c = 0`` this slows a link's motion along the
    obstacle normal in both directions: it brakes an approach but never pushes away.

    Args:
        weight: ``wc`` [1/m^2]. The paper's 20 per mm^2 is 2e7 per m^2.
    """

    name = "obstacle"

    def compute_qp_objective(self, step: StepInput) -> Objective:
        n = step.state.q.size
        d0 = step.influence_distance
        if d0 <= 0 or not len(step.pairs):
            return Objective(np.zeros((n, n)), np.zeros(n))
        active = step.pairs.select(step.pairs.clearance < d0)
        if not len(active):
            return Objective(np.zeros((n, n)), np.zeros(n))
        rows = active.rows(step.state, step.task_rows)
        w = self.weight * obstacle_activation(active.clearance, d0)
        return Objective(rows.T @ (w[:, None] * rows), np.zeros(n))

    def add_qp_objective(self, step: StepInput, H: np.ndarray, c: np.ndarray) -> None:
        d0 = step.influence_distance
        pairs = step.pairs
        if d0 <= 0 or not len(pairs):
            return
        idx = np.flatnonzero(pairs.clearance < d0)
        if not idx.size:
            return
        rows = pairs.rows_of(idx, step.state, step.task_rows)
        w = self.weight * obstacle_activation(pairs.clearance[idx], d0)
        H += rows.T @ (w[:, None] * rows)
