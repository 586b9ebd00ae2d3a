"""Weighted least norm: Eq. (22) in closed form, or Eq. (19) as a QP with hard limits."""

from __future__ import annotations

import numpy as np

from ..errors import NoSolutionFound
from ..limits import Bounds, JointPositionLimit, JointVelocityLimit, ObstacleDamper, combine_bounds
from ..tasks.base import Objective, StepInput, Task
from .solvers import CLOSED_FORM, SolverProfile, solve_qp

__all__ = ["WeightedLeastNorm", "total_objective"]


def total_objective(tasks: list[Task], step: StepInput) -> Objective:
    """Sum of the tasks' objectives: ``H = J^T W J + Jc^T Wc Jc + Jl^T Wl Jl + Ws``, ``c = J^T W xdot``."""
    n = step.state.q.size
    H = np.zeros((n, n))
    c = np.zeros(n)
    for task in tasks:
        obj = task.compute_qp_objective(step)
        H += obj.H
        c += obj.c
    return Objective(H, c)


class WeightedLeastNorm:
    """``qdot = H^{-1} J^T W xdot`` (Eq. 22), or the QP of Eq. (19) with hard limits.

    Args:
        tasks: The weighted tasks (primary first).
        profile: A QP backend profile, or None for the closed form.
        position_limit: Hard joint position bounds (QP only).
        velocity_limit: Hard joint velocity bounds (QP only).
        damper: Obstacle velocity-damper inequalities (QP only).
    """

    name = "wln"

    def __init__(self, tasks: list[Task], profile: SolverProfile | None = None,
                 position_limit: JointPositionLimit | None = None,
                 velocity_limit: JointVelocityLimit | None = None,
                 damper: ObstacleDamper | None = None) -> None:
        if profile is None and (position_limit or velocity_limit or damper):
            raise ValueError("hard limits need a QP solver; the closed form cannot enforce them")
        self.tasks = tasks
        self.profile = profile
        self.position_limit = position_limit
        self.velocity_limit = velocity_limit
        self.damper = damper

    @property
    def solver_name(self) -> str:
        return CLOSED_FORM if self.profile is None else self.profile.name

    def step(self, step: StepInput) -> np.ndarray:
        H, c = total_objective(self.tasks, step)
        if self.profile is None:
            try:
                return np.linalg.solve(H, c)
            except np.linalg.LinAlgError as err:
                raise NoSolutionFound(CLOSED_FORM, f"H is singular ({err}); raise weights.damping") from err
        bounds = combine_bounds(
            self.position_limit.compute_qp_bounds(step) if self.position_limit else None,
            self.velocity_limit.compute_qp_bounds(step) if self.velocity_limit else None)
        G = h = None
        if self.damper is not None:
            G, h = self.damper.compute_qp_inequalities(step)
        lb, ub = (bounds.lb, bounds.ub) if isinstance(bounds, Bounds) else (None, None)
        return solve_qp(self.profile, H, c, G, h, lb, ub)
