"""Weighted least norm: Eq. (22) in closed form, or Eq. (19) as a QP with hard limits."""

from __future__ import annotations

import numpy as np

from ..errors import NoSolutionFound
from ..limits import Bounds, JointPositionLimit, JointVelocityLimit, ObstacleDamper, combine_bounds
from ..tasks.base import Objective, StepInput, Task
from ..tasks.fused import fused_objective
from .solvers import CLOSED_FORM, SolverProfile, solve_qp
from .warm import make_warm_backend

__all__ = ["WeightedLeastNorm", "solve_closed_form", "total_objective", "total_objective_reference"]


def total_objective(tasks: list[Task], step: StepInput) -> Objective:
    """Sum of the tasks' objectives: ``H = J^T W J + Jc^T Wc Jc + Jl^T Wl Jl + Ws``, ``c = J^T W xdot``."""
    fused = fused_objective(tasks, step)   # the built-in tasks in one compiled call
    if fused is not None:
        return fused
    n = step.state.q.size
    H = np.zeros((n, n))
    c = np.zeros(n)
    for task in tasks:
        task.add_qp_objective(step, H, c)
    return Objective(H, c)


def total_objective_reference(tasks: list[Task], step: StepInput) -> Objective:
    """:func:`total_objective` from each task's own ``compute_qp_objective`` (the reference)."""
    n = step.state.q.size
    H = np.zeros((n, n))
    c = np.zeros(n)
    for task in tasks:
        obj = task.compute_qp_objective(step)
        H += obj.H
        c += obj.c
    return Objective(H, c)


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
        self._warm = None   # the warm backend (profile.warm), built at the first QP step

    @property
    def solver_name(self) -> str:
        return CLOSED_FORM if self.profile is None else self.profile.name

    def warm_up(self, step: StepInput) -> None:
        """Assemble one objective (no solve, no state change): compiles the fused kernel."""
        total_objective(self.tasks, step)

    def step(self, step: StepInput) -> np.ndarray:
        H, c = total_objective(self.tasks, step)
        if self.profile is None:
            return solve_closed_form(H, c)
        bounds = combine_bounds(
            self.position_limit.compute_qp_bounds(step) if self.position_limit else None,
            self.velocity_limit.compute_qp_bounds(step) if self.velocity_limit else None)
        G = h = None
        if self.damper is not None:
            G, h = self.damper.compute_qp_inequalities(step)
        lb, ub = (bounds.lb, bounds.ub) if isinstance(bounds, Bounds) else (None, None)
        if self.profile.warm:
            if G is not None and G.shape[0] == 0:
                G = h = None
            if self._warm is None or self._warm.name != self.profile.name:
                self._warm = make_warm_backend(self.profile.name, self.profile.settings)
            qdot = self._warm.solve(H, c, G, h, lb, ub)
        else:
            qdot = solve_qp(self.profile, H, c, G, h, lb, ub)
        # A backend's own feasibility tolerance (1e-6 for first-order ones) must not let a
        # hard bound slip: the box is exact, so project a valid solution onto it (a
        # non-finite or misshapen one is left for the loop to report).
        if lb is None or qdot.shape != lb.shape or not np.all(np.isfinite(qdot)):
            return qdot
        return np.minimum(np.maximum(qdot, lb), ub)
