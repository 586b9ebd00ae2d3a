"""The task protocol: what one control tick reads, and the objective a task returns.

The shape is the one Pink and mink use: a task owns its error and Jacobian and returns its
term of the QP objective, ``1/2 qdot^T H qdot - c^T qdot``; the method sums the terms of a
list of tasks. A task written outside fps-qp needs only :meth:`Task.compute_qp_objective`.
The built-in tasks also add their terms in place through a compiled kernel
(:meth:`Task.add_qp_objective`): the same equation, evaluated without temporaries.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ..geometry import ObstaclePairs
from ..robot import KinematicState

__all__ = ["Objective", "Task", "Tick", "assemble_objective"]


class Objective(NamedTuple):
    """A quadratic objective ``1/2 qdot^T H qdot - c^T qdot`` (its minimiser solves H qdot = c)."""

    H: np.ndarray
    c: np.ndarray


@dataclass(frozen=True)
class Tick:
    """What every task and limit reads in one control tick, computed once by the controller.

    Attributes:
        state: Kinematics of the configuration (Pinocchio's pass, the link points, Jacobians).
        pairs: Every (link, obstacle) pair with its closest point and clearance.
        dt: Length of this tick [s].
    """

    state: KinematicState
    pairs: ObstaclePairs
    dt: float

    @property
    def n(self) -> int:
        """Number of joints."""
        return self.state.q.size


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

    def compute_qp_objective(self, tick: Tick) -> Objective:
        """This task's ``H`` (n x n) and ``c`` (n,) at the tick's configuration."""
        raise NotImplementedError(f"{type(self).__name__} must define compute_qp_objective")

    def add_qp_objective(self, tick: Tick, H: np.ndarray, c: np.ndarray) -> None:
        """Add this task's ``H`` and ``c`` into the given arrays, in place.

        The generic path adds :meth:`compute_qp_objective`; the built-in tasks override it
        with their compiled kernel, and their :meth:`compute_qp_objective` calls it on zeros.
        """
        H_task, c_task = self.compute_qp_objective(tick)
        H += H_task
        c += c_task

    def _objective_from_kernel(self, tick: Tick) -> Objective:
        """:meth:`compute_qp_objective` of a task whose kernel is :meth:`add_qp_objective`."""
        n = tick.n
        H = np.zeros((n, n))
        c = np.zeros(n)
        self.add_qp_objective(tick, H, c)
        return Objective(H, c)

    def __repr__(self) -> str:
        return f"{type(self).__name__}(weight={self.weight:g})"


def assemble_objective(tasks: list[Task], tick: Tick) -> Objective:
    """Sum of the tasks' terms, Eq. (19): ``H = J^T W J + Jc^T Wc Jc + Jl^T Wl Jl + Ws``,
    ``c = J^T W xdot`` for the built-in tasks, in list order."""
    n = tick.n
    H = np.zeros((n, n))
    c = np.zeros(n)
    for task in tasks:
        task.add_qp_objective(tick, H, c)
    return Objective(H, c)
