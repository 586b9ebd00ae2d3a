"""Hard constraints of the QP form of Eq. (19): box bounds and inequalities on ``qdot``.

Each limit reads the same :class:`~fps_qp.tasks.StepInput` as the tasks. Box bounds come
from :meth:`compute_qp_bounds`, rows ``G qdot <= h`` from :meth:`compute_qp_inequalities`,
inactive rows left out.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..tasks.base import StepInput

__all__ = ["Bounds", "Constraint", "JointPositionLimit", "JointVelocityLimit", "ObstacleDamper", "combine_bounds"]


class Bounds(NamedTuple):
    """``lb <= qdot <= ub`` [rad/s]."""

    lb: np.ndarray
    ub: np.ndarray


class Constraint(NamedTuple):
    """``G qdot <= h``."""

    G: np.ndarray
    h: np.ndarray


class JointPositionLimit:
    """``(q_min - q)/dt <= qdot <= (q_max - q)/dt``: one explicit Euler step never leaves the limits."""

    def __init__(self, lower: np.ndarray, upper: np.ndarray) -> None:
        self.lower = np.asarray(lower, dtype=float)
        self.upper = np.asarray(upper, dtype=float)

    def compute_qp_bounds(self, step: StepInput) -> Bounds:
        q = step.state.q
        return Bounds((self.lower - q) / step.dt, (self.upper - q) / step.dt)


class JointVelocityLimit:
    """``|qdot_i| <= v_max`` [rad/s] (an AX-12 turns at most about 6 rad/s unloaded)."""

    def __init__(self, max_speed: float | np.ndarray, n: int) -> None:
        self.max_speed = np.broadcast_to(np.asarray(max_speed, dtype=float), (n,)).copy()

    def compute_qp_bounds(self, step: StepInput) -> Bounds:
        return Bounds(-self.max_speed, self.max_speed.copy())


class ObstacleDamper:
    """Velocity damper: ``J_ci qdot <= xi (c - d_s) / dt`` for the pairs within ``influence``.

    The clearance ``c`` changes at the rate ``-J_ci qdot``, so to first order the clearance
    after one step stays at or above ``d_s``; ``xi < 1`` leaves a margin for the curvature
    the linearisation misses.

    Args:
        gain: ``xi``, 0 < xi <= 1.
        safety_distance: ``d_s`` [m] from the obstacle surface.
        influence: A pair gets a row once its clearance is below this [m].
    """

    def __init__(self, gain: float, safety_distance: float, influence: float) -> None:
        self.gain = float(gain)
        self.safety_distance = float(safety_distance)
        self.influence = float(influence)

    def compute_qp_inequalities(self, step: StepInput) -> Constraint:
        pairs = step.pairs
        n = step.state.q.size
        if not len(pairs):
            return Constraint(np.zeros((0, n)), np.zeros(0))
        active = pairs.select(pairs.clearance < self.influence)
        G = active.rows(step.state, step.task_rows)
        h = self.gain * (active.clearance - self.safety_distance) / step.dt
        return Constraint(G, h)


def combine_bounds(position: Bounds | None, velocity: Bounds | None) -> Bounds | None:
    """Intersection of the position and velocity boxes; None when there are neither.

    The position box is clipped into the velocity box rather than intersected with it, so
    a joint already past its limit by more than one step at full speed (possible only from
    a start outside the limits) is driven back at full speed instead of making the QP
    infeasible.
    """
    if position is None:
        return velocity
    if velocity is None:
        return position
    # np.minimum(np.maximum(...)) is np.clip without its dispatch overhead (same values, NaN too).
    return Bounds(np.minimum(np.maximum(position.lb, velocity.lb), velocity.ub),
                  np.minimum(np.maximum(position.ub, velocity.lb), velocity.ub))
