"""Joint-limit avoidance by a position-dependent weight (Eq. 10-11)."""

from __future__ import annotations

import math

import numpy as np

from ..compiled import jit
from .base import Task, Tick

__all__ = ["JointLimitTask", "joint_limit_weights"]


@jit
def joint_limit_terms(q, lower, upper, margin, peak, H):  # pragma: no cover - compiled
    """``H[i, i] += W_li`` of Eq. (10) for every joint.

    ``W_li`` is 0 inside ``[q_min + rho, q_max - rho]``, a cosine ramp up to ``peak`` at the
    limit, ``peak`` beyond it (the ramp variable is 1 in the free zone, 0 at or past a limit).
    A continuous joint (infinite limits) stays in the free zone.
    """
    for i in range(q.shape[0]):
        from_lower = min(max((q[i] - lower[i]) / margin, 0.0), 1.0)
        from_upper = min(max((upper[i] - q[i]) / margin, 0.0), 1.0)
        ramp = min(from_lower, from_upper)
        H[i, i] += 0.5 * peak * (1.0 + math.cos(math.pi * ramp))


def joint_limit_weights(q: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                        margin: float, peak: float) -> np.ndarray:
    """Eq. (10): the per-joint weight ``W_li``, shape (n,) (the diagonal of the task's H).

    Args:
        q: Joint positions [rad], shape (n,).
        lower, upper: Limits [rad], shape (n,).
        margin: ``rho`` [rad], > 0: width of the ramp.
        peak: ``W_W``: the weight at and beyond the limit.
    """
    q = np.ascontiguousarray(q, dtype=float).reshape(-1)
    H = np.zeros((q.size, q.size))
    joint_limit_terms(q, np.broadcast_to(np.asarray(lower, dtype=float), q.shape).copy(),
                      np.broadcast_to(np.asarray(upper, dtype=float), q.shape).copy(), float(margin), float(peak), H)
    return np.diag(H).copy()


class JointLimitTask(Task):
    """``(Jl qdot)^T Wl (Jl qdot)`` with ``Jl = I`` and ``Wl = diag(W_li)`` of Eq. (10)-(11).

    Args:
        weight: ``W_W`` [per rad^2]; the paper's 50.
        lower, upper: Joint limits [rad].
        margin: ``rho`` [rad]: the ramp starts this far inside each limit.
    """

    name = "joint_limit"
    reads_feedforward = False

    def __init__(self, weight: float, lower: np.ndarray, upper: np.ndarray, margin: float) -> None:
        super().__init__(weight)
        self.lower = np.ascontiguousarray(lower, dtype=float)
        self.upper = np.ascontiguousarray(upper, dtype=float)
        self.margin = float(margin)

    def _add_terms(self, tick: Tick, H: np.ndarray, c: np.ndarray) -> None:
        joint_limit_terms(tick.state.q, self.lower, self.upper, self.margin, self.weight, H)
