"""The limit protocol: hard constraints of the QP form of Eq. (19) on ``qdot``.

A limit returns box bounds (:meth:`Limit.compute_qp_bounds`) or inequality rows
``G qdot <= h`` (:meth:`Limit.compute_qp_inequalities`), or None when it has nothing to add
at this tick; inactive rows are left out. A method takes them as a list, as Pink and mink do.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, NamedTuple, Sequence

import numpy as np

from ..compiled import jit

if TYPE_CHECKING:
    from ..tasks.base import Tick

__all__ = ["ACTIVE_RTOL", "Bounds", "Constraint", "Limit", "NonFiniteConstraints", "QpConstraints",
           "active_constraints", "gather_constraints", "project_onto_box"]


class Bounds(NamedTuple):
    """``lb <= qdot <= ub`` [rad/s]."""

    lb: np.ndarray
    ub: np.ndarray


class Constraint(NamedTuple):
    """``G qdot <= h``."""

    G: np.ndarray
    h: np.ndarray


class Limit:
    """A hard constraint on the joint velocity.

    Attributes:
        name: Short name, used in messages.
    """

    name = "limit"

    def compute_qp_bounds(self, tick: Tick) -> Bounds | None:
        """Box bounds on ``qdot`` at this tick, or None."""
        return None

    def compute_qp_inequalities(self, tick: Tick) -> Constraint | None:
        """Rows ``G qdot <= h`` at this tick (inactive rows left out), or None."""
        return None

    def bound_name(self, joint: int, side: str) -> str:
        """How ``active`` names this limit's bound on ``joint`` (``side``: lower or upper)."""
        return f"joint{joint + 1} {side} ({self.name})"

    def row_names(self, tick: Tick) -> list[str]:
        """How ``active`` names the rows of :meth:`compute_qp_inequalities`, in order."""
        constraint = self.compute_qp_inequalities(tick)
        rows = 0 if constraint is None else constraint.G.shape[0]
        return [f"{self.name} row{k + 1}" for k in range(rows)]


class QpConstraints(NamedTuple):
    """Every limit's constraints at one tick, combined for a solver.

    Attributes:
        lb, ub: The combined box (None: no box).
        G, h: The stacked inequality rows (None: none).
        boxes: ``(limit index, Bounds)`` of each limit that gave a box, in fold order.
        row_owner: Index of the limit each row of ``G`` comes from.
    """

    lb: np.ndarray | None
    ub: np.ndarray | None
    G: np.ndarray | None
    h: np.ndarray | None
    boxes: list[tuple[int, Bounds]]
    row_owner: list[int]


def gather_constraints(limits: Sequence[Limit], tick: Tick) -> QpConstraints:
    """Combine the limits' boxes and rows.

    The boxes are folded in list order, each running box clipped into the next: where they
    overlap that is their intersection; where they do not (a joint past its position limit
    by more than one step at full speed, possible only from a start outside the limits),
    the later box wins, so the velocity limit drives the joint back at full speed instead
    of making the QP infeasible.
    """
    lb = ub = None
    boxes: list[tuple[int, Bounds]] = []
    blocks: list[Constraint] = []
    owners: list[int] = []
    for k, limit in enumerate(limits):
        box = limit.compute_qp_bounds(tick)
        if box is not None:
            boxes.append((k, box))
            lb, ub = (box.lb, box.ub) if lb is None else _fold(lb, ub, box)
        rows = limit.compute_qp_inequalities(tick)
        if rows is not None and rows.G.shape[0]:
            blocks.append(rows)
            owners.extend([k] * rows.G.shape[0])
    if not blocks:
        G = h = None
    elif len(blocks) == 1:
        G, h = blocks[0]
    else:
        G = np.vstack([b.G for b in blocks])
        h = np.concatenate([b.h for b in blocks])
    # np.maximum.reduce propagates a NaN (and only a NaN: an infinite bound is fine), one C
    # loop per array; a sum is non-finite when any row entry is
    if (lb is not None and (math.isnan(_max_reduce(lb)) or math.isnan(_max_reduce(ub)))) or \
            (G is not None and (not math.isfinite(_add_reduce(G, None)) or math.isnan(_add_reduce(h)))):
        _raise_non_finite(limits, boxes, blocks, owners)
    return QpConstraints(lb, ub, G, h, boxes, owners)


_max_reduce = np.maximum.reduce
_add_reduce = np.add.reduce


class NonFiniteConstraints(ArithmeticError):
    """A limit returned a NaN bound or a non-finite row (the Controller's ``non_finite``)."""


def _raise_non_finite(limits, boxes, blocks, owners) -> None:
    """:class:`NonFiniteConstraints` naming the first limit whose box is NaN or whose rows are not
    finite: a QP backend would drop such a constraint silently (daqp does)."""
    bad = [k for k, box in boxes if np.isnan(box.lb).any() or np.isnan(box.ub).any()]
    start = 0
    for rows in blocks:
        if np.isnan(rows.h.sum()) or not np.isfinite(rows.G).all():
            bad.append(owners[start])
        start += rows.G.shape[0]
    culprit = limits[min(bad)] if bad else None
    raise NonFiniteConstraints(f"the hard constraints of {getattr(culprit, 'name', 'a limit')} are not finite")


@jit
def np_max(a, b):  # pragma: no cover - compiled
    """``np.maximum`` of two floats: NaN if either is, the second on a tie (signed zeros)."""
    return a if a > b or a != a else b


@jit
def np_min(a, b):  # pragma: no cover - compiled
    """``np.minimum`` of two floats, as :func:`np_max`."""
    return a if a < b or a != a else b


@jit
def fold_box(lb, ub, box_lb, box_ub):  # pragma: no cover - compiled
    """The running box ``[lb, ub]`` clipped into ``[box_lb, box_ub]``, in place."""
    for i in range(lb.size):
        low, high = lb[i], ub[i]
        lb[i] = np_min(np_max(low, box_lb[i]), box_ub[i])
        ub[i] = np_min(np_max(high, box_lb[i]), box_ub[i])


def _fold(lb: np.ndarray, ub: np.ndarray, box: Bounds) -> tuple[np.ndarray, np.ndarray]:
    """The running box clipped into ``box``: new arrays (:func:`fold_box`, which the fused
    solve runs too)."""
    parts = [np.asarray(a, dtype=float) for a in (lb, ub, box.lb, box.ub)]
    shape = np.broadcast_shapes(*(a.shape for a in parts))      # numpy's rules, as np.minimum had
    lb, ub, box_lb, box_ub = (np.array(np.broadcast_to(a, shape)).reshape(-1) for a in parts)
    fold_box(lb, ub, box_lb, box_ub)
    return lb.reshape(shape), ub.reshape(shape)


def project_onto_box(qdot: np.ndarray, lb: np.ndarray | None, ub: np.ndarray | None) -> np.ndarray:
    """``qdot`` clipped into ``[lb, ub]`` (np.minimum(np.maximum(...))); a non-finite or
    misshapen ``qdot``, or no box, is returned as it is (the controller reports it)."""
    if lb is None or ub is None or qdot.shape != np.shape(lb) or not np.isfinite(qdot).all():
        return qdot
    return np.minimum(np.maximum(qdot, lb), ub)


def _owners(boxes: list[tuple[int, Bounds]]) -> tuple[np.ndarray, np.ndarray]:
    """Index of the limit each bound of the folded box comes from (the last that moved it)."""
    k0, first = boxes[0]
    lb, ub = first
    lb_owner, ub_owner = np.full(lb.size, k0), np.full(ub.size, k0)
    for k, box in boxes[1:]:
        new_lb, new_ub = _fold(lb, ub, box)
        lb_owner = np.where(new_lb != lb, k, lb_owner)
        ub_owner = np.where(new_ub != ub, k, ub_owner)
        lb, ub = new_lb, new_ub
    return lb_owner, ub_owner


#: A bound or row counts as active within this tolerance, relative to max(1, |bound|):
#: looser than the solver profiles' feasibility tolerances, far tighter than any step.
ACTIVE_RTOL = 1e-6


def active_constraints(limits: Sequence[Limit], tick: Tick, constraints: QpConstraints,
                       qdot: np.ndarray) -> tuple[str, ...]:
    """Names of the bounds and rows that hold with equality at ``qdot``."""
    names: list[str] = []
    lb, ub = constraints.lb, constraints.ub
    if lb is not None:
        lb_owner, ub_owner = _owners(constraints.boxes)
        for i in range(qdot.size):   # an infinite bound (a continuous joint) is never active
            if math.isfinite(lb[i]) and qdot[i] <= lb[i] + ACTIVE_RTOL * max(1.0, abs(lb[i])):
                names.append(limits[int(lb_owner[i])].bound_name(i, "lower"))
            elif math.isfinite(ub[i]) and qdot[i] >= ub[i] - ACTIVE_RTOL * max(1.0, abs(ub[i])):
                names.append(limits[int(ub_owner[i])].bound_name(i, "upper"))
    if constraints.G is not None:
        slack = constraints.h - constraints.G @ qdot
        row_names: dict[int, list[str]] = {}
        for r in range(slack.size):
            owner = constraints.row_owner[r]
            if owner not in row_names:
                row_names[owner] = limits[owner].row_names(tick)
            if slack[r] <= ACTIVE_RTOL * max(1.0, abs(constraints.h[r])):
                names.append(row_names[owner][r - constraints.row_owner.index(owner)])
    return tuple(names)
