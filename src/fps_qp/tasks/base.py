"""What every task reads in one iteration, and what it returns."""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ..geometry import ObstaclePairs
from ..robot import KinematicState

__all__ = ["Objective", "StepInput", "Task"]


class Objective(NamedTuple):
    """A quadratic objective ``1/2 qdot^T H qdot - c^T qdot`` (its minimiser solves H qdot = c)."""

    H: np.ndarray
    c: np.ndarray


@dataclass(frozen=True)
class StepInput:
    """Everything one iteration's solve reads, computed once per iteration by the loop.

    Attributes:
        state: Kinematics of the current configuration.
        pairs: Every (link, obstacle) pair with its closest point and clearance.
        task_jacobian: End-effector Jacobian restricted to the task rows, shape (m, n).
        error: ``x_d - x`` in the task rows [m], shape (m,).
        xdot: Commanded end-effector velocity [m/s], shape (m,) (the common rule).
        xdot_feedforward: The path's own velocity at the waypoint [m/s], shape (m,) (CLIK).
        dt: Integration step [s].
        influence_distance: ``d0`` of the obstacle task [m], from the obstacle surface.
    """

    state: KinematicState
    pairs: ObstaclePairs
    task_jacobian: np.ndarray
    error: np.ndarray
    xdot: np.ndarray
    xdot_feedforward: np.ndarray
    dt: float
    influence_distance: float
    task_rows: tuple[int, ...] = (0, 1)


class Task:
    """A weighted term of Eq. (19).

    Attributes:
        name: Short name (``primary``, ``obstacle``...), the key the FPS scheduler uses.
        weight: The scalar weight the FPS scheduler retunes; ``base_weight`` keeps the
            configured value.
    """

    name = "task"

    def __init__(self, weight: float) -> None:
        self.base_weight = float(weight)
        self.weight = float(weight)

    def compute_qp_objective(self, step: StepInput) -> Objective:
        """This task's contribution to ``H`` and ``c``."""
        raise NotImplementedError

    def add_qp_objective(self, step: StepInput, H: np.ndarray, c: np.ndarray) -> None:
        """Add this task's ``H`` and ``c`` into the given arrays, in place.

        The same sums as adding :meth:`compute_qp_objective`, without allocating the
        task's own n x n matrix: the built-in tasks override it with a lean version that
        the tests hold to :meth:`compute_qp_objective`.
        """
        obj = self.compute_qp_objective(step)
        H += obj.H
        c += obj.c

    def __repr__(self) -> str:
        return f"{type(self).__name__}(weight={self.weight:g})"
