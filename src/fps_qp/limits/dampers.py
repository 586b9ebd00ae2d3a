"""Velocity dampers: inequalities that keep each link's clearance above a safety distance."""

from __future__ import annotations


from ..tasks.base import Tick
from .base import Constraint, Limit

__all__ = ["ObstacleDamper"]


class ObstacleDamper(Limit):
    """``J_ci qdot <= min(xi / dt_ref, 1 / dt) (c - d_s)`` for the pairs within ``influence``.

    The clearance ``c`` changes at the rate ``-J_ci qdot``, so to first order one step of
    ``dt_ref`` closes at most the fraction ``xi`` of the margin ``c - d_s``; ``xi < 1`` leaves
    room for the curvature the linearisation misses. The rate ``xi / dt_ref`` [1/s] is fixed
    at construction, so a controller called with a varying ``dt`` keeps the same damper;
    a tick longer than ``dt_ref / xi`` is held to the whole margin, never past it.

    Args:
        gain: ``xi``, 0 < xi <= 1, per step of ``dt_ref``.
        safety_distance: ``d_s`` [m] from the obstacle surface.
        influence: A pair gets a row once its clearance is below this [m].
        dt_ref: The step ``xi`` is stated for [s] (``controller.dt``).
    """

    name = "damper"

    def __init__(self, gain: float, safety_distance: float, influence: float, dt_ref: float = 0.01) -> None:
        self.gain = float(gain)
        self.safety_distance = float(safety_distance)
        self.influence = float(influence)
        self.dt_ref = float(dt_ref)

    def _active(self, tick: Tick):
        pairs = tick.pairs
        return pairs.select(pairs.clearance < self.influence)

    def compute_qp_inequalities(self, tick: Tick) -> Constraint | None:
        if not len(tick.pairs):
            return None
        active = self._active(tick)
        G = active.rows(tick.state)
        margin = active.clearance - self.safety_distance
        if tick.dt * self.gain <= self.dt_ref:
            return Constraint(G, self.gain * margin / self.dt_ref)
        return Constraint(G, margin / tick.dt)

    def row_names(self, tick: Tick) -> list[str]:
        if not len(tick.pairs):
            return []
        active = self._active(tick)
        return [f"damper link{int(i) + 1} obstacle{int(k) + 1}" for i, k in zip(active.link, active.obstacle)]
