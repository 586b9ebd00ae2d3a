"""The task protocol: what one control tick reads, and the objective a task returns.

The shape is the one Pink and mink use: a task owns its error and Jacobian and returns its
term of the QP objective, ``1/2 qdot^T H qdot - c^T qdot``; the method sums the terms of a
list of tasks. A task written outside fps-qp needs only :meth:`Task.compute_qp_objective`.
Each built-in task writes its term once, as a compiled kernel that adds it in place.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

if TYPE_CHECKING:   # types only: the limits and the scheduler import this module, light
    from ..geometry import ObstaclePairs
    from ..robot import KinematicState

__all__ = ["Objective", "Task", "Tick", "assemble_objective"]


class Objective(NamedTuple):
    """A quadratic objective ``1/2 qdot^T H qdot - c^T qdot`` (its minimiser solves H qdot = c)."""

    H: np.ndarray
    c: np.ndarray


@dataclass(slots=True)   # not frozen: built every tick, and frozen doubles the cost
class Tick:
    """What every task and limit reads in one control tick, computed once by the controller
    (read it, never write it).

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

    A task of your own defines :meth:`compute_qp_objective`. A built-in task defines
    ``_add_terms(tick, H, c)``, its compiled kernel, instead: both methods below then go
    through it, and a subclass that redefines :meth:`compute_qp_objective` is evaluated from
    its own definition.

    Attributes:
        name: Short name (``primary``, ``obstacle``...), the key the FPS scheduler uses.
        weight: The scalar weight the FPS scheduler retunes; ``base_weight`` keeps the
            configured value.
        reads_feedforward: Whether the task's terms read the target's feed-forward velocity
            (``EndEffectorTask.feedforward``): the offline loop works it out for each
            waypoint only when a task or the method reads it. True for a task of your own
            (and a subclass that defines its own terms) unless it says otherwise.
    """

    name = "task"
    _add_terms = None        # a built-in task's kernel: (tick, H, c) -> None, adding in place
    _uses_kernel = False
    reads_feedforward = True

    def __init_subclass__(cls, **kwargs) -> None:
        super().__init_subclass__(**kwargs)
        if "_add_terms" in cls.__dict__:
            cls._uses_kernel = True
        elif "compute_qp_objective" in cls.__dict__:
            cls._uses_kernel = False
        if "reads_feedforward" not in cls.__dict__ and ("_add_terms" in cls.__dict__
                                                        or "compute_qp_objective" in cls.__dict__):
            cls.reads_feedforward = True      # terms of its own may read it

    def __init__(self, weight: float) -> None:
        self.base_weight = float(weight)
        self.weight = float(weight)

    def compute_qp_objective(self, tick: Tick) -> Objective:
        """This task's ``H`` (n x n) and ``c`` (n,) at the tick's configuration."""
        if self._add_terms is None:
            raise NotImplementedError(f"{type(self).__name__} must define compute_qp_objective")
        n = tick.n
        H = np.zeros((n, n))
        c = np.zeros(n)
        self._add_terms(tick, H, c)
        return Objective(H, c)

    def add_qp_objective(self, tick: Tick, H: np.ndarray, c: np.ndarray) -> None:
        """Add this task's ``H`` and ``c`` into the given arrays, in place: through the kernel
        of a built-in task, else from :meth:`compute_qp_objective`."""
        if self._uses_kernel:
            self._add_terms(tick, H, c)
            return
        objective = self.compute_qp_objective(tick)
        n = c.size
        try:
            H_task, c_task = (np.asarray(a, dtype=float) for a in objective)
        except (TypeError, ValueError) as err:
            raise TypeError(f"{type(self).__name__}.compute_qp_objective must return Objective(H, c) of "
                            f"arrays, got {type(objective).__name__}") from err
        if H_task.shape != (n, n) or c_task.shape != (n,):
            raise ValueError(f"{type(self).__name__}.compute_qp_objective returned H of shape {H_task.shape} and "
                             f"c of shape {c_task.shape}; this robot needs ({n}, {n}) and ({n},)")
        H += H_task
        c += c_task

    def __repr__(self) -> str:
        return f"{type(self).__name__}(weight={self.weight:g})"


def assemble_objective(tasks: list[Task], tick: Tick) -> Objective:
    """Sum of the tasks' terms, Eq. (19): ``H = J^T W J + Jc^T Wc Jc + Jl^T Wl Jl + Ws``,
    ``c = J^T W xdot`` for the built-in tasks, in list order."""
    n = tick.n
    H = np.zeros((n, n))
    c = np.zeros(n)
    for task in tasks:
        if task._uses_kernel:   # straight to the kernel: what add_qp_objective does, one call less
            task._add_terms(tick, H, c)
        else:
            task.add_qp_objective(tick, H, c)
    return Objective(H, c)
