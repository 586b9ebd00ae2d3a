"""Joint-limit avoidance by a position-dependent weight (Eq. 10-11)."""

from __future__ import annotations

import numpy as np

from .base import Objective, StepInput, Task


def joint_limit_weights(q: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                        margin: float | np.ndarray, peak: float) -> np.ndarray:
    """Eq. (10): per-joint weight, 0 inside ``[q_min + rho, q_max - rho]``, a cosine ramp
    up to ``peak`` at the limit, ``peak`` beyond it.

    Args:
        q: Joint positions [rad], shape (n,).
        lower, upper: Limits [rad], shape (n,).
        margin: ``rho`` [rad], > 0: width of the ramp.
        peak: ``W_W``: the weight at and beyond the limit.

    Returns:
        ``W_li``, shape (n,).
    """
    # Distance into the ramp from its inner edge, 0 in the free zone, >= margin past a limit.
    from_lower = np.clip((q - lower) / margin, 0.0, 1.0)
    from_upper = np.clip((upper - q) / margin, 0.0, 1.0)
    ramp = np.minimum(from_lower, from_upper)  # 1 in the free zone, 0 at or past a limit
    return 0.5 * peak * (1.0 + np.cos(np.pi * ramp))


class JointLimitTask(Task):
    """``(Jl qdot)^T Wl (Jl qdot)`` with ``Jl = I`` and ``Wl = diag(W_li)`` of Eq. (10)-(11).

    Args:
        weight: ``W_W`` [per rad^2]; the paper's 50.
        lower, upper: Joint limits [rad].
        margin: ``rho`` [rad]: the ramp starts this far inside each limit.
    """

    name = "joint_limit"

    def __init__(self, weight: float, lower: np.ndarray, upper: np.ndarray, margin: float) -> None:
        super().__init__(weight)
        self.lower = np.asarray(lower, dtype=float)
        self.upper = np.asarray(upper, dtype=float)
        self.margin = float(margin)

    def compute_qp_objective(self, step: StepInput) -> Objective:
        w = joint_limit_weights(step.state.q, self.lower, self.upper, self.margin, self.weight)
        return Objective(np.diag(w), np.zeros(w.size))

    def add_qp_objective(self, step: StepInput, H: np.ndarray, c: np.ndarray) -> None:
        q = step.state.q
        # Every joint at least the margin inside both limits: every weight is exactly 0
        # (the ramp is 1 and cos(pi) = -1), so there is nothing to add.
        if min(float((q - self.lower).min()), float((self.upper - q).min())) >= self.margin:
            return
        w = joint_limit_weights(q, self.lower, self.upper, self.margin, self.weight)
        H.flat[::H.shape[0] + 1] += w
