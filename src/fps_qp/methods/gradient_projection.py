"""GGPM (Eq. 23) and CLIK (Eq. 28): damped pseudo-inverse plus null-space descent of z."""

from __future__ import annotations

import numpy as np

from ..tasks.base import StepInput
from .potential import SecondaryPotential

__all__ = ["GradientProjection", "damped_pseudo_inverse"]


def damped_pseudo_inverse(J: np.ndarray, damping: float) -> np.ndarray:
    """``J^+ = J^T (J J^T + rho^2 I)^{-1}`` (Eq. 9) [rad/m for a position task]."""
    m = J.shape[0]
    return np.linalg.solve(J @ J.T + damping**2 * np.eye(m), J).T


class GradientProjection:
    """``qdot = J^+ v - alpha (I - J^+ J) grad z``.

    GGPM (Eq. 23) takes the common commanded velocity ``v = xdot``; CLIK (Eq. 28) takes
    ``v = xdot_d + K_P e``, the path's feed-forward velocity plus proportional feedback,
    clipped to the same tip-speed limit. (The paper writes ``(J^+ J - I)`` with ``+alpha``:
    the same projector with the opposite sign; both descend ``z``.)

    Args:
        name: ``ggpm`` or ``clik``.
        potential: The secondary objective z.
        alpha: Step along ``-grad z`` [rad^2/s per unit of z].
        damping: ``rho`` of the pseudo-inverse [m].
        kp: ``K_P`` [1/s] (CLIK only).
        max_tip_speed: Clip of CLIK's commanded velocity [m/s].
    """

    tasks: list = []

    def __init__(self, name: str, potential: SecondaryPotential, alpha: float, damping: float,
                 kp: float = 10.0, max_tip_speed: float = np.inf) -> None:
        self.name = name
        self.potential = potential
        self.alpha = float(alpha)
        self.damping = float(damping)
        self.kp = float(kp)
        self.max_tip_speed = float(max_tip_speed)
        self.tasks = []

    def primary_velocity(self, step: StepInput) -> np.ndarray:
        if self.name != "clik":
            return step.xdot
        v = step.xdot_feedforward + self.kp * step.error
        speed = float(np.linalg.norm(v))
        return v if speed <= self.max_tip_speed else v * (self.max_tip_speed / speed)

    def step(self, step: StepInput) -> np.ndarray:
        J = step.task_jacobian
        J_pinv = damped_pseudo_inverse(J, self.damping)
        primary = J_pinv @ self.primary_velocity(step)
        grad = self.potential.gradient(step)
        null_motion = grad - J_pinv @ (J @ grad)     # (I - J^+ J) grad z
        return primary - self.alpha * null_motion
