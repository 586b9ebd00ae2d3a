"""Velocity dampers: inequalities that keep each link's clearance above a safety distance."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..compiled import jit
from .base import Constraint, Limit

if TYPE_CHECKING:
    from ..tasks.base import Tick

__all__ = ["DAMPER_FORMS", "ObstacleDamper"]

DAMPER_FORMS = ("step", "neo")
"""Valid values of ``controller.damper_form``."""


@jit
def damper_bounds(clearance, safety, influence, gain, dt_ref, speed, neo, dt, h):  # pragma: no cover - compiled
    """``h = rate (c - d_s)`` for each clearance ``c``: the rule of :class:`ObstacleDamper`
    (``neo``: rate ``xi / (d_i - d_s)``; ``step``: ``xi / dt_ref``; either held to ``1 / dt``)."""
    band = influence - safety
    for r in range(clearance.size):
        margin = clearance[r] - safety
        if neo and dt * speed <= band:
            h[r] = speed * margin / band
        elif not neo and dt * gain <= dt_ref:
            h[r] = gain * margin / dt_ref
        else:
            h[r] = margin / dt


class ObstacleDamper(Limit):
    """``J_ci qdot <= rate (c - d_s)`` for the pairs with clearance ``c`` below ``d_i``.

    The clearance ``c`` of a (link, obstacle) pair changes at the rate ``-J_ci qdot``
    (Eq. 16's row), so a row bounds the speed of approach by the margin left above the
    safety distance ``d_s``. Two forms set the rate [1/s]:

    - ``step`` (the default; a one-step discrete barrier): ``rate = xi / dt_ref``, with the
      dimensionless ``xi`` per step of ``dt_ref`` (``controller.dt``): to first order one
      step closes at most the fraction ``xi`` of the margin; ``xi < 1`` leaves room for the
      curvature the linearisation misses. The rate is fixed at construction, so a
      controller called with a varying ``dt`` keeps the same damper, but it scales with the
      configured step (50 1/s at ``xi = 0.5``, ``dt_ref = 0.01 s``).
    - ``neo`` (Faverjon & Tournassoud 1987; Kanoun et al. 2011; Haviland & Corke's NEO, 2021):
      ``rate = xi / (d_i - d_s)`` with ``xi`` a speed [m/s], so ``J_ci qdot <= xi (c - d_s)
      / (d_i - d_s)``: the approach may run at ``xi`` where the pair enters the influence
      distance ``d_i`` and slows linearly to 0 at ``d_s``. It does not depend on the step.

    Either way a tick longer than ``1 / rate`` is held to the whole margin, ``rate = 1 / dt``,
    never past it (for ``neo`` that is ``xi dt > d_i - d_s``). In continuous time the
    clearance then decays at most exponentially toward ``d_s`` and never crosses it; in
    discrete time the guarantee is to first order in the step.

    The rows hold at the QP's solution to the backend's feasibility tolerance (1e-6 for the
    first-order ones, :mod:`~fps_qp.methods.solvers`). The closed-form methods cannot take
    them. After the solve, :class:`~fps_qp.methods.wln.WeightedLeastNorm` projects ``qdot``
    onto the joint box (so that no joint bound slips by that tolerance); that projection
    moves ``qdot`` by at most the box's violation, so it can break a damper row by the same
    order (``|J_ci|`` times the tolerance), never by more. It does not re-solve.

    Args:
        gain: ``xi`` of the ``step`` form, 0 < xi <= 1, per step of ``dt_ref``.
        safety_distance: ``d_s`` [m] from the obstacle surface.
        influence: ``d_i`` [m]: a pair gets a row once its clearance is below it.
        dt_ref: The step the ``step`` form's ``xi`` is stated for [s] (``controller.dt``).
        form: ``step`` or ``neo``.
        speed: ``xi`` of the ``neo`` form [m/s].

    Raises:
        ValueError: An unknown form, or ``neo`` with ``influence <= safety_distance``.
    """

    name = "damper"

    def __init__(self, gain: float, safety_distance: float, influence: float, dt_ref: float = 0.01,
                 form: str = "step", speed: float = 1.0) -> None:
        if form not in DAMPER_FORMS:
            raise ValueError(f"damper form must be one of {', '.join(DAMPER_FORMS)}, got {form!r}")
        if form == "neo" and not influence > safety_distance:
            raise ValueError(f"the neo damper needs influence > safety_distance, got {influence} <= {safety_distance}")
        self.gain = float(gain)
        self.safety_distance = float(safety_distance)
        self.influence = float(influence)
        self.dt_ref = float(dt_ref)
        self.form = form
        self.speed = float(speed)

    def _active(self, tick: Tick):
        pairs = tick.pairs
        return pairs.select(pairs.clearance < self.influence)

    def compute_qp_inequalities(self, tick: Tick) -> Constraint | None:
        if not len(tick.pairs):
            return None
        active = self._active(tick)
        h = np.empty(len(active))
        damper_bounds(np.ascontiguousarray(active.clearance, dtype=float), self.safety_distance, self.influence,
                      self.gain, self.dt_ref, self.speed, self.form == "neo", float(tick.dt), h)
        return Constraint(active.rows(tick.state), h)

    def row_names(self, tick: Tick) -> list[str]:
        if not len(tick.pairs):
            return []
        active = self._active(tick)
        return [f"damper link{int(i) + 1} obstacle{int(k) + 1}" for i, k in zip(active.link, active.obstacle)]
