"""Joint position and velocity limits as box bounds on ``qdot``."""

from __future__ import annotations

from typing import TYPE_CHECKING, Sequence

import numpy as np

from ..compiled import jit
from .base import Bounds, Limit

if TYPE_CHECKING:
    from ..tasks.base import Tick

__all__ = ["JointPositionLimit", "JointVelocityLimit"]


@jit
def position_bounds(lower, upper, q, dt, lb, ub):  # pragma: no cover - compiled
    """``lb = (q_min - q) / dt``, ``ub = (q_max - q) / dt`` (numpy's elementwise arithmetic)."""
    for i in range(q.size):
        lb[i] = (lower[i] - q[i]) / dt
        ub[i] = (upper[i] - q[i]) / dt


def _names(names: Sequence[str] | None, n: int) -> list[str]:
    return list(names) if names is not None else [f"joint{i + 1}" for i in range(n)]


def _name(names: list[str], joint: int) -> str:
    """Joint ``joint``'s name (``joint<k>`` past the list: limits given as one scalar for all)."""
    return names[joint] if joint < len(names) else f"joint{joint + 1}"


class JointPositionLimit(Limit):
    """``(q_min - q)/dt <= qdot <= (q_max - q)/dt``: one explicit Euler step never leaves
    the limits (a continuous joint's infinite limits give an infinite bound).

    Args:
        lower, upper: Joint limits [rad].
        joint_names: Names used in ``active`` (default ``joint1``...).
    """

    name = "position"

    def __init__(self, lower: np.ndarray, upper: np.ndarray, joint_names: Sequence[str] | None = None) -> None:
        self.lower = np.asarray(lower, dtype=float)
        self.upper = np.asarray(upper, dtype=float)
        self.joint_names = _names(joint_names, self.lower.size)

    def compute_qp_bounds(self, tick: Tick) -> Bounds:
        q = tick.state.q
        lower, upper = self.lower, self.upper
        if lower.shape != q.shape or upper.shape != q.shape:   # one pair for all joints: numpy's broadcast
            lower, upper = (np.ascontiguousarray(np.broadcast_to(a, q.shape)) for a in (lower, upper))
        lb, ub = np.empty(q.size), np.empty(q.size)
        position_bounds(lower, upper, q, float(tick.dt), lb, ub)
        return Bounds(lb, ub)

    def bound_name(self, joint: int, side: str) -> str:
        return f"{_name(self.joint_names, joint)} {side}"


class JointVelocityLimit(Limit):
    """``|qdot_i| <= v_max`` [rad/s] (an AX-12 turns at most about 6 rad/s unloaded).

    Args:
        max_speed: ``v_max`` [rad/s], one for all joints or one per joint.
        n: Number of joints.
        joint_names: Names used in ``active``.
    """

    name = "velocity"

    def __init__(self, max_speed: float | np.ndarray, n: int, joint_names: Sequence[str] | None = None) -> None:
        self.max_speed = np.broadcast_to(np.asarray(max_speed, dtype=float), (n,)).copy()
        self.joint_names = _names(joint_names, n)

    def compute_qp_bounds(self, tick: Tick) -> Bounds:
        return Bounds(-self.max_speed, self.max_speed.copy())

    def bound_name(self, joint: int, side: str) -> str:
        return f"{_name(self.joint_names, joint)} velocity"
