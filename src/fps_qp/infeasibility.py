"""Which hard constraints conflict when the QP of Eq. (19) has no solution.

The constraints of one tick fall into groups, each named as ``Step.active`` names it: every
bound of the folded joint box (``joint4 upper``, ``joint2 velocity``: the limit that set it,
:func:`~fps_qp.limits.base.gather_constraints`) and every inequality row (``damper link6
obstacle2``, ``self_collision links 1 and 5``). The elastic program gives each group one
slack ``s_g >= 0``::

    min  sum_g s_g   s.t.  lb - s_lb <= qdot <= ub + s_ub,   G qdot <= h + s_G

whose optimum is 0 exactly when the constraints can hold together. When they cannot, a
deletion filter (Chinneck and Dravnieks 1991) drops each group in turn and keeps it dropped
while the rest still conflict; what is left is an irreducible infeasible set: those
constraints cannot all hold, and any one of them removed, the others can. Each test is one
small linear program (scipy's HiGHS); this runs only after a failed solve, within
:data:`FILTER_BUDGET_S`: past it (hundreds of rows) the set found so far is named, said to be
not reduced, so that a live loop is never held up for long.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, NamedTuple, Sequence

import numpy as np
from scipy.optimize import linprog

from .limits.base import Limit, _owners, gather_constraints

if TYPE_CHECKING:
    from .tasks.base import Tick

__all__ = ["ConstraintGroups", "conflicting_constraints", "constraint_groups", "explain_infeasibility"]

#: The elastic optimum above which the constraints count as conflicting, relative to the
#: largest right-hand side (and 1): well above HiGHS's 1e-7 feasibility tolerance.
CONFLICT_TOLERANCE = 1e-6

#: Wall time [s] the deletion filter may take (about 50 linear programs of a 20-joint arm).
FILTER_BUDGET_S = 0.05


class ConstraintGroups(NamedTuple):
    """The rows ``A qdot <= b`` of a tick's hard constraints, one group per row.

    Attributes:
        A: Shape (g, n).
        b: Shape (g,).
        names: Name of each group, as ``Step.active`` gives it.
    """

    A: np.ndarray
    b: np.ndarray
    names: list[str]


def constraint_groups(limits: Sequence[Limit], tick: Tick) -> ConstraintGroups:
    """Every finite bound of the folded box and every inequality row of ``limits`` at
    ``tick``, as rows ``A qdot <= b`` with their names."""
    constraints = gather_constraints(limits, tick)
    n = tick.n
    rows, rhs, names = [], [], []
    if constraints.lb is not None:
        lb_owner, ub_owner = _owners(constraints.boxes)
        for i in range(n):
            for sign, bound, owner, side in ((-1.0, constraints.lb[i], lb_owner[i], "lower"),
                                             (1.0, constraints.ub[i], ub_owner[i], "upper")):
                if np.isfinite(bound):
                    row = np.zeros(n)
                    row[i] = sign
                    rows.append(row)
                    rhs.append(sign * bound)
                    names.append(limits[int(owner)].bound_name(i, side))
    if constraints.G is not None:
        for owner in dict.fromkeys(constraints.row_owner):     # each limit's rows, in fold order
            names.extend(limits[owner].row_names(tick)[:constraints.row_owner.count(owner)])
        rows.extend(constraints.G)
        rhs.extend(constraints.h)
    A = np.array(rows, dtype=float).reshape(-1, n)
    return ConstraintGroups(A, np.array(rhs, dtype=float), names)


def _elastic_optimum(A: np.ndarray, b: np.ndarray) -> tuple[float, np.ndarray]:
    """``(min sum s, s)`` of ``A qdot - s <= b``, ``s >= 0`` (qdot free)."""
    g, n = A.shape
    cost = np.concatenate([np.zeros(n), np.ones(g)])
    A_ub = np.hstack([A, -np.eye(g)])
    bounds = [(None, None)] * n + [(0.0, None)] * g
    result = linprog(cost, A_ub=A_ub, b_ub=b, bounds=bounds, method="highs")
    if result.status != 0:       # the elastic program is always feasible and bounded below
        return 0.0, np.zeros(g)
    return float(result.fun), np.asarray(result.x[n:])


def _conflict(A: np.ndarray, b: np.ndarray, tolerance: float) -> tuple[bool, np.ndarray]:
    value, slack = _elastic_optimum(A, b)
    return value > tolerance, slack


def conflicting_constraints(groups: ConstraintGroups) -> list[int] | None:
    """An irreducible set of groups that cannot all hold (indices into ``groups``), or None
    when all of them can hold together."""
    found, _ = _deletion_filter(groups, None)
    return found


def _deletion_filter(groups: ConstraintGroups, budget_s: float | None) -> tuple[list[int] | None, bool]:
    """``(set, irreducible)``: :func:`conflicting_constraints`, stopped after ``budget_s``
    [s] if given; the groups not yet visited then stay in the set, which is not irreducible.

    The filter visits first the groups the elastic optimum leaves slack-free (the likeliest
    to be bystanders), so that those it needed slack on stay in the set.
    """
    A, b = groups.A, groups.b
    if not b.size:
        return None, True
    tolerance = CONFLICT_TOLERANCE * max(1.0, float(np.max(np.abs(b))))
    conflict, slack = _conflict(A, b, tolerance)
    if not conflict:
        return None, True
    deadline = None if budget_s is None else time.perf_counter() + budget_s
    keep = np.ones(b.size, dtype=bool)
    order = np.argsort(slack > tolerance * 1e-3, kind="stable")
    for g in order:
        if deadline is not None and time.perf_counter() > deadline:   # the likeliest culprits first
            return sorted((int(k) for k in np.flatnonzero(keep)), key=lambda k: -slack[k]), False
        keep[g] = False
        if not _conflict(A[keep], b[keep], tolerance)[0]:
            keep[g] = True            # needed for the conflict
    return [int(k) for k in np.flatnonzero(keep)], True


def explain_infeasibility(limits: Sequence[Limit], tick: Tick) -> str | None:
    """A sentence naming an irreducible set of conflicting constraints at ``tick``
    ("damper link6 obstacle2 and joint4 upper cannot both hold"), "the hard constraints can
    all hold: ..." when they are feasible (the backend failed for another reason), or None
    without hard constraints."""
    if not limits:
        return None
    groups = constraint_groups(limits, tick)
    if not groups.b.size:
        return None
    bad = [name for name, row, rhs in zip(groups.names, groups.A, groups.b)
           if not (np.isfinite(rhs) and np.isfinite(row).all())]
    if bad:
        return f"{bad[0]} is not finite" + (f" (and {len(bad) - 1} more rows)" if len(bad) > 1 else "")
    conflict, irreducible = _deletion_filter(groups, FILTER_BUDGET_S)
    if conflict is None:
        return "the hard constraints can all hold at this tick (the backend failed numerically)"
    names = [groups.names[g] for g in conflict]
    if not irreducible:
        shown = ", ".join(names[:8]) + (f" and {len(names) - 8} more" if len(names) > 8 else "")
        return f"{shown} cannot all hold (not reduced further: the search took over {FILTER_BUDGET_S:g} s)"
    if len(names) == 1:
        return f"{names[0]} cannot hold"
    listed = ", ".join(names[:-1]) + f" and {names[-1]}"
    return f"{listed} cannot {'both' if len(names) == 2 else 'all'} hold"
