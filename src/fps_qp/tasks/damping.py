"""Singularity avoidance by damping (Eq. 8-9)."""

from __future__ import annotations

import numpy as np

from .base import Objective, StepInput, Task


class DampingTask(Task):
    """``Ws qdot^T qdot`` with ``Ws = ws I``: damped least squares, Eq. (8)-(9).

    Args:
        weight: ``ws`` [dimensionless, per rad^2]; the paper's 50.
    """

    name = "damping"

    def compute_qp_objective(self, step: StepInput) -> Objective:
        n = step.state.q.size
        return Objective(self.weight * np.eye(n), np.zeros(n))

    def add_qp_objective(self, step: StepInput, H: np.ndarray, c: np.ndarray) -> None:
        H.flat[::H.shape[0] + 1] += self.weight
