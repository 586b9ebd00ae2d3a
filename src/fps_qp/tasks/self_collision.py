"""Self-collision avoidance as a soft task: the obstacle task's term on each near link pair."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .base import Task, Tick
from .obstacles import obstacle_activation

if TYPE_CHECKING:
    from ..self_collision import SelfCollisionModel

__all__ = ["SelfCollisionTask"]


class SelfCollisionTask(Task):
    """``(Js qdot)^T Ws (Js qdot)`` over the link pairs closer than ``d0``, ``xdot_s = 0``.

    The obstacle task of Eq. (16)-(22) on the distance between two link capsules
    (:class:`~fps_qp.self_collision.SelfPairs`): each near pair's row
    ``-u^T (J_a - J_b)`` weighted by ``ws`` times the activation of Eq. (10)'s shape (1 at
    contact, 0 at ``d0``). Like the obstacle task it brakes an approach and never pushes away;
    :class:`~fps_qp.limits.SelfCollisionDamper` is the hard form.

    Args:
        model: The checked pairs.
        weight: ``ws`` [1/m^2].
        influence: ``d0`` [m] between the capsule surfaces.
    """

    name = "self_collision"
    reads_feedforward = False

    def __init__(self, model: "SelfCollisionModel", weight: float, influence: float) -> None:
        super().__init__(weight)
        self.model = model
        self.influence = float(influence)

    def _add_terms(self, tick: Tick, H: np.ndarray, c: np.ndarray) -> None:
        if not len(self.model) or self.weight == 0.0:
            return
        pairs = self.model.pairs(tick.state)
        near = pairs.select(pairs.clearance < self.influence)
        if not len(near):
            return
        rows = near.rows(tick.state)
        w = self.weight * obstacle_activation(near.clearance, self.influence)
        H += rows.T @ (w[:, None] * rows)
