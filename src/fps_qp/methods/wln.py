"""Weighted least norm: Eq. (22) in closed form, or Eq. (19) as a QP with hard limits."""

from __future__ import annotations

from typing import Sequence

import numpy as np

from ..errors import NoSolutionFound
from ..limits.base import Limit, QpConstraints, gather_constraints, project_onto_box
from ..tasks.base import Task, Tick, assemble_objective
from .base import Method
from .closed_form import solve_closed_form
from .registry import register_method
from .solvers import CLOSED_FORM, SolverProfile, load_profile, solve_qp

__all__ = ["WeightedLeastNorm", "solve_closed_form"]


@register_method
class WeightedLeastNorm(Method):
    """``qdot = H^{-1} J^T W xdot`` (Eq. 22), or the QP of Eq. (19) with the hard limits.

    Args:
        profile: A QP backend profile, or None for the closed form (which takes no limits).
    """

    name = "wln"
    reads_feedforward = False

    def __init__(self, profile: SolverProfile | None = None) -> None:
        self.profile = profile
        self._warm = None   # the warm backend (profile.warm), built at the first QP step
        self._plan: tuple | None = None   # (tasks, limits, FusedQp or None, profile) of the last step
        self.last_constraints = None     # QpConstraints or FusedConstraints (Method.last_constraints)

    @classmethod
    def from_config(cls, config, robot, tasks: list[Task]) -> "WeightedLeastNorm":
        solver = config.controller.solver
        return cls(None if solver == CLOSED_FORM else load_profile(solver))

    @property
    def solver_name(self) -> str:
        return CLOSED_FORM if self.profile is None else self.profile.name

    @property
    def uses_limits(self) -> bool:
        return self.profile is not None

    def reset(self) -> None:
        super().reset()
        self._warm = None
        self._plan = None

    def warm_up(self, tick: Tick, tasks: Sequence[Task], limits: Sequence[Limit]) -> None:
        """Assemble one objective, and run the fused solve once where it applies (no state
        change): compiles or loads the kernels a step runs."""
        assemble_objective(list(tasks), tick)
        try:    # a warm-up never fails a run: the first tick reports what is wrong
            fused = self._fused(tick, tasks, limits)
            if fused is not None:
                fused.solve(tick)
            if self.profile is not None:
                gather_constraints(limits, tick)
                if fused is None and self.profile.warm and getattr(self._warm_backend(), "direct", None):
                    n = tick.n   # one solve of the same types loads DAQP's kernel
                    self._warm.direct.solve(np.eye(n), np.zeros(n), None, None, -np.ones(n), np.ones(n))
        except (ArithmeticError, ValueError, NoSolutionFound):
            pass

    def _warm_backend(self):
        if self._warm is None or self._warm.name != self.profile.name:
            from .warm import make_warm_backend

            self._warm = make_warm_backend(self.profile.name, self.profile.settings)
        return self._warm

    def _fused(self, tick: Tick, tasks: Sequence[Task], limits: Sequence[Limit]):
        """The :class:`~fps_qp.methods.fused.FusedQp` of these tasks and limits, or None
        (another backend, or a task or limit it does not know); decided once per list."""
        plan = self._plan
        if plan is not None and plan[3] is self.profile:
            if plan[2] is not None and plan[2].fits(tasks, limits, tick.n):
                return plan[2]
            if plan[2] is None and _same(plan[0], tasks) and _same(plan[1], limits):
                return None
        fused = None
        if self.profile is None or (self.profile.warm and self.profile.name == "daqp"):
            from .fused import FusedQp

            direct = None if self.profile is None else getattr(self._warm_backend(), "direct", None)
            fused = FusedQp.of(list(tasks), list(limits), direct, tick.n, closed_form=self.profile is None)
        self._plan = (tuple(tasks), tuple(limits), fused, self.profile)
        return fused

    def step(self, tick: Tick, tasks: Sequence[Task], limits: Sequence[Limit]) -> np.ndarray:
        fused = self._fused(tick, tasks, limits)
        if fused is not None:
            qdot, flag, constraints = fused.solve(tick)     # the closed form raises itself
            if self.profile is None:
                return qdot
            if flag != fused.NON_FINITE:   # else the general path names the limit
                self.last_constraints = constraints or _NO_CONSTRAINTS
                if flag <= 0:
                    from .warm import daqp_failure

                    raise daqp_failure(flag)
                return qdot
        H, c = assemble_objective(list(tasks), tick)
        if self.profile is None:
            if limits:
                raise ValueError("hard limits need a QP solver; the closed form cannot enforce them")
            return solve_closed_form(H, c)
        cons = self.last_constraints = gather_constraints(limits, tick)
        if self.profile.warm:
            qdot = self._warm_backend().solve(H, c, cons.G, cons.h, cons.lb, cons.ub)
            if self._warm.projects:
                return qdot
        else:
            qdot = solve_qp(self.profile, H, c, cons.G, cons.h, cons.lb, cons.ub)
        # A backend's own feasibility tolerance (1e-6 for first-order ones) must not let a
        # hard bound slip: the box is exact, so project a valid solution onto it.
        return project_onto_box(qdot, cons.lb, cons.ub)


_NO_CONSTRAINTS = QpConstraints(None, None, None, None, [], [])   # what gather_constraints([]) gives


def _same(kept: tuple, given: Sequence) -> bool:
    """Whether ``given`` holds the very objects of ``kept``, in order."""
    return len(kept) == len(given) and all(a is b for a, b in zip(kept, given))
