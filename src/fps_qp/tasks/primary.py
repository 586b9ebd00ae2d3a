"""The primary task: the end-effector follows the commanded velocity."""

from __future__ import annotations

from .base import Objective, StepInput, Task


class EndEffectorTask(Task):
    """``(J qdot - xdot)^T W (J qdot - xdot)`` with ``W = w I`` (first term of Eq. 19).

    Args:
        weight: ``w`` [1/m^2]. The paper's 0.1 per mm^2 is 1e5 per m^2.
    """

    name = "primary"

    def compute_qp_objective(self, step: StepInput) -> Objective:
        J = step.task_jacobian
        return Objective(self.weight * (J.T @ J), self.weight * (J.T @ step.xdot))

    def add_qp_objective(self, step: StepInput, H: np.ndarray, c: np.ndarray) -> None:
        J = step.task_jacobian
        H += self.weight * (J.T @ J)
        c += self.weight * (J.T @ step.xdot)
