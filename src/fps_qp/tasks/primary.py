"""The primary task: the end-effector follows the commanded velocity."""

from __future__ import annotations

import numpy as np

from .base import Objective, StepInput, Task


class EndEffectorTask(Task):
    """``(J qdot - xdot)^T W (J qdot - xdot)`` with ``W = w diag(a)`` (first term of Eq. 19).

    Args:
        weight: ``w`` [1/m^2]. The paper's 0.1 per mm^2 is 1e5 per m^2.
        axes: ``a``, one factor per task row (x, y[, z][, rx, ry, rz]); None is ``I``, the
            paper's ``W = w I``. The rotation rows' factors turn ``w`` into 1/rad^2.
    """

    name = "primary"

    def __init__(self, weight: float, axes: np.ndarray | None = None) -> None:
        super().__init__(weight)
        self.axes = None if axes is None else np.asarray(axes, dtype=float)

    def _weighted(self, J: np.ndarray) -> np.ndarray:
        """``diag(a) J`` (``J`` itself when ``a`` is None)."""
        if self.axes is None:
            return J
        if self.axes.size != J.shape[0]:
            raise ValueError(f"weights.task_axes has {self.axes.size} values; the task has {J.shape[0]} rows")
        return self.axes[:, None] * J

    def compute_qp_objective(self, step: StepInput) -> Objective:
        J = step.task_jacobian
        AJ = self._weighted(J)
        return Objective(self.weight * (AJ.T @ J), self.weight * (AJ.T @ step.xdot))

    def add_qp_objective(self, step: StepInput, H: np.ndarray, c: np.ndarray) -> None:
        J = step.task_jacobian
        AJ = self._weighted(J)
        H += self.weight * (AJ.T @ J)
        c += self.weight * (AJ.T @ step.xdot)
