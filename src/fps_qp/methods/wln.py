"""Weighted least norm: Eq. (22) in closed form, or Eq. (19) as a QP with hard limits."""

from __future__ import annotations

from typing import Sequence

import numpy as np

from ..errors import NoSolutionFound
from ..limits.base import Limit, QpConstraints, gather_constraints, project_onto_box
from ..tasks.base import Task, Tick, assemble_objective
from .base import HOOKS, Method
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
        self._track = None   # the FusedTrack of the last Controller.track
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
        self._track = None

    def warm_up(self, tick: Tick, tasks: Sequence[Task], limits: Sequence[Limit]) -> None:
        """Assemble one objective, and run the fused solve once where it applies (no state
        change): compiles or loads the kernels a step runs."""
        assemble_objective(list(tasks), tick)
        try:    # a warm-up never fails a run: the first tick reports what is wrong
            fused = self._fused(tick.n, tasks, limits)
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

    def _fused(self, n: int, tasks: Sequence[Task], limits: Sequence[Limit]):
        """The :class:`~fps_qp.methods.fused.FusedQp` of these tasks and limits on ``n``
        joints, or None (another backend, or a task or limit it does not know); decided once
        per list."""
        plan = self._plan
        if plan is not None and plan[3] is self.profile:
            if plan[2] is not None and plan[2].fits(tasks, limits, n):
                return plan[2]
            if plan[2] is None and _same(plan[0], tasks) and _same(plan[1], limits):
                return None
        fused = None
        if self.profile is None or (self.profile.warm and self.profile.name == "daqp"):
            from .fused import FusedQp

            direct = None if self.profile is None else getattr(self._warm_backend(), "direct", None)
            fused = FusedQp.of(list(tasks), list(limits), direct, n, closed_form=self.profile is None)
        self._plan = (tuple(tasks), tuple(limits), fused, self.profile)
        return fused

    def step(self, tick: Tick, tasks: Sequence[Task], limits: Sequence[Limit]) -> np.ndarray:
        fused = self._fused(tick.n, tasks, limits)
        if fused is not None:
            qdot = self._fused_result(fused, *fused.solve(tick))
            if qdot is not None:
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

    def fused_step(self, n: int, tasks: Sequence[Task], limits: Sequence[Limit], task: Task, error: np.ndarray,
                   q: np.ndarray, evaluation: np.ndarray, link: np.ndarray, support: np.ndarray,
                   dt: float) -> np.ndarray | None:
        """:meth:`step` from a fast tick's buffer (:meth:`Method.fused_step`), when this
        method's own ``step`` is WLN's and the tasks and limits fuse; else None."""
        fused = self._own_fused(n, tasks, limits, task)
        if fused is None:
            return None
        return self._fused_result(fused, *fused.solve_buffer(q, error, evaluation, link, support, dt))

    def tracker(self, n: int, tasks: Sequence[Task], limits: Sequence[Limit], task: Task, dt: float,
                link: np.ndarray, support: np.ndarray):
        """A :class:`~fps_qp.methods.fused_track.FusedTrack` of :meth:`fused_step`'s solve
        (:meth:`Method.tracker`), when that applies and the hooks change only weights."""
        cls = type(self)
        if not self.hooks_change_only_weights or not self.__dict__.keys().isdisjoint(_OWN) or \
                cls.fused_step is not _OWN_FUSED_STEP or cls._fused_result is not _OWN_RESULT:
            return None     # a hook, or a fused step of one's own
        fused = self._own_fused(n, tasks, limits, task)
        if fused is None:
            return None
        kept = self._track
        if kept is not None and kept.fits(fused, dt, link, support):
            kept.restart()
            return kept
        from .fused_track import FusedTrack

        reweigh = any(getattr(cls, hook) is not getattr(Method, hook) for hook in HOOKS)   # FPS's do
        self._track = FusedTrack(fused, dt, link, support, None if self.profile is None else self._keep_constraints,
                                 reweigh=reweigh)
        return self._track

    def _keep_constraints(self, constraints) -> None:
        self.last_constraints = constraints or _NO_CONSTRAINTS

    def _own_fused(self, n: int, tasks: Sequence[Task], limits: Sequence[Limit], task: Task):
        """The fused solve of :meth:`fused_step`, or None: a step of one's own (a subclass's,
        or one set on the class or the instance), or a solve that tracks another task."""
        if type(self).step is not _OWN_STEP or "step" in self.__dict__:
            return None
        fused = self._fused(n, tasks, limits)
        return None if fused is None or fused.primary is not task else fused

    def _fused_result(self, fused, qdot: np.ndarray, flag: int, constraints) -> np.ndarray | None:
        """``qdot`` of a fused solve; None when a bound or row is not finite (the general path
        then names the limit); DAQP's failure raised."""
        if self.profile is None:
            return qdot     # the closed form raises itself
        if flag == fused.NON_FINITE:
            return None
        self._keep_constraints(constraints)
        if flag <= 0:
            from .warm import daqp_failure

            raise daqp_failure(flag)
        return qdot


_NO_CONSTRAINTS = QpConstraints(None, None, None, None, [], [])   # what gather_constraints([]) gives
_OWN_STEP = WeightedLeastNorm.step   # as this module defined it (a test may swap it on the class)
_OWN_FUSED_STEP, _OWN_RESULT = WeightedLeastNorm.fused_step, WeightedLeastNorm._fused_result
#: What set on an instance stands in for the fused track's pieces.
_OWN = HOOKS + ("step", "fused_step", "_fused_result")


def _same(kept: tuple, given: Sequence) -> bool:
    """Whether ``given`` holds the very objects of ``kept``, in order."""
    return len(kept) == len(given) and all(a is b for a, b in zip(kept, given))
