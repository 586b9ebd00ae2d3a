"""Weighted least norm: Eq. (22) in closed form, or Eq. (19) as a QP with hard limits."""

from __future__ import annotations

from typing import Sequence

import numpy as np

from ..errors import NoSolutionFound
from ..limits.base import Limit, QpConstraints, gather_constraints
from ..tasks.base import Task, Tick, assemble_objective
from .base import Method
from .registry import register_method
from .solvers import CLOSED_FORM, SolverProfile, load_profile, solve_qp

__all__ = ["WeightedLeastNorm", "solve_closed_form"]


try:  # LAPACK's dgesv without np.linalg.solve's wrapping (the same routine: the same bits)
    from scipy.linalg.lapack import dgesv as _dgesv, dpotrf as _dpotrf
except ImportError:  # pragma: no cover - scipy is a dependency
    _dgesv = _dpotrf = None

#: H counts as singular when its Cholesky factor's smallest pivot, squared, falls below
#: this fraction of its largest: past it the step is dominated by rounding.
SINGULAR_RCOND = 1e-13


def _positive_definite(H: np.ndarray) -> bool:
    """Whether ``H`` is numerically positive definite (Cholesky succeeds, pivots not tiny).

    LU solves a rank-deficient H (the primary task alone, ``weights.damping = 0``) without
    complaint and returns a step of rounding noise; Cholesky's pivots expose it.
    """
    if _dpotrf is None:  # pragma: no cover
        return bool(np.all(np.linalg.eigvalsh(H) > 0))
    factor, info = _dpotrf(H, lower=1, clean=0, overwrite_a=0)
    if info != 0:
        return False
    pivots = np.abs(np.diag(factor))
    return bool(pivots.min() ** 2 > SINGULAR_RCOND * pivots.max() ** 2)


def solve_closed_form(H: np.ndarray, c: np.ndarray) -> np.ndarray:
    """``H^{-1} c`` (Eq. 22) by LU with partial pivoting, once H is known positive definite.

    Raises:
        NoSolutionFound: ``H`` is singular or not positive definite.
    """
    if not _positive_definite(H):
        raise NoSolutionFound(CLOSED_FORM, "H is singular (not positive definite); raise weights.damping")
    if _dgesv is not None and H.dtype == np.float64 and c.dtype == np.float64:
        _, _, x, info = _dgesv(H, c)
        if info == 0:
            return x
        if info > 0:
            raise NoSolutionFound(CLOSED_FORM, f"H is singular (zero pivot {info}); raise weights.damping")
    try:
        return np.linalg.solve(H, c)
    except np.linalg.LinAlgError as err:
        raise NoSolutionFound(CLOSED_FORM, f"H is singular ({err}); raise weights.damping") from err


@register_method
class WeightedLeastNorm(Method):
    """``qdot = H^{-1} J^T W xdot`` (Eq. 22), or the QP of Eq. (19) with the hard limits.

    Args:
        profile: A QP backend profile, or None for the closed form (which takes no limits).
    """

    name = "wln"

    def __init__(self, profile: SolverProfile | None = None) -> None:
        self.profile = profile
        self._warm = None   # the warm backend (profile.warm), built at the first QP step
        self.last_constraints: QpConstraints | None = None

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

    def warm_up(self, tick: Tick, tasks: Sequence[Task], limits: Sequence[Limit]) -> None:
        """Assemble one objective (no solve, no state change): compiles the task kernels."""
        assemble_objective(list(tasks), tick)

    def step(self, tick: Tick, tasks: Sequence[Task], limits: Sequence[Limit]) -> np.ndarray:
        H, c = assemble_objective(list(tasks), tick)
        if self.profile is None:
            if limits:
                raise ValueError("hard limits need a QP solver; the closed form cannot enforce them")
            return solve_closed_form(H, c)
        cons = self.last_constraints = gather_constraints(limits, tick)
        if self.profile.warm:
            if self._warm is None or self._warm.name != self.profile.name:
                from .warm import make_warm_backend

                self._warm = make_warm_backend(self.profile.name, self.profile.settings)
            qdot = self._warm.solve(H, c, cons.G, cons.h, cons.lb, cons.ub)
            if self._warm.projects:
                return qdot
        else:
            qdot = solve_qp(self.profile, H, c, cons.G, cons.h, cons.lb, cons.ub)
        # A backend's own feasibility tolerance (1e-6 for first-order ones) must not let a
        # hard bound slip: the box is exact, so project a valid solution onto it (a
        # non-finite or misshapen one is left for the controller to report).
        lb, ub = cons.lb, cons.ub
        if lb is None or qdot.shape != lb.shape or not np.isfinite(qdot).all():
            return qdot
        return np.minimum(np.maximum(qdot, lb), ub)
