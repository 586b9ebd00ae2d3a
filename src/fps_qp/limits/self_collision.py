"""Self-collision avoidance: the obstacle velocity damper on each checked pair of links."""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

from .base import Constraint
from .dampers import ObstacleDamper

if TYPE_CHECKING:
    from ..self_collision import SelfCollisionModel
    from ..tasks.base import Tick

__all__ = ["SelfCollisionDamper"]


class SelfCollisionDamper(ObstacleDamper):
    """``-u^T (J_a - J_b) qdot <= rate (c - d_s)`` for each link pair with distance
    ``c`` below ``d_i``.

    The rule of :class:`~fps_qp.limits.ObstacleDamper` (its ``step`` and ``neo`` forms and
    their rates) on the distance between two link capsules, which both move
    (:class:`~fps_qp.self_collision.SelfPairs`): in continuous time no checked pair comes
    closer than ``d_s``, to first order in the step in discrete time.

    Args:
        model: The checked pairs (:class:`~fps_qp.self_collision.SelfCollisionModel`).
        gain, dt_ref, form, speed: As for :class:`~fps_qp.limits.ObstacleDamper`.
        safety_distance: ``d_s`` [m] between the two capsule surfaces.
        influence: ``d_i`` [m]: a pair gets a row once its distance is below it.
    """

    name = "self_collision"

    def __init__(self, model: "SelfCollisionModel", gain: float, safety_distance: float, influence: float,
                 dt_ref: float = 0.01, form: str = "step", speed: float = 1.0) -> None:
        super().__init__(gain, safety_distance, influence, dt_ref, form, speed)
        self.model = model

    def _self_tick(self, tick: "Tick") -> "Tick":
        """The tick with the link pairs in the place of the obstacle pairs."""
        return dataclasses.replace(tick, pairs=self.model.pairs(tick.state))

    def compute_qp_inequalities(self, tick: "Tick") -> Constraint | None:
        return super().compute_qp_inequalities(self._self_tick(tick))

    def row_names(self, tick: "Tick") -> list[str]:
        if not len(self.model):
            return []
        return [f"self_collision {name}" for name in self._active(self._self_tick(tick)).names()]
