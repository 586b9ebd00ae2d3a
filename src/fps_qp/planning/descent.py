"""The paper's planner: greedy descent of the potential field (Alg. 2), in any dimension.

From the start cell, step to the neighbour of lowest potential (8 in the plane, 26 in 3-D,
in the order of :func:`~fps_qp.planning.grid.neighbour_offsets`) until the goal cell. The
paper claims this gives the shortest path; it does not, and it stops in local minima of
``U`` (in front of a U-shaped group of obstacles, say). Here it stops with
:class:`~fps_qp.errors.PlannerStalled` instead of looping; :mod:`fps_qp.planning.astar` is
the complete planner on the same grid.
"""

from __future__ import annotations

import numpy as np

from fps_qp.errors import PlannerStalled
from fps_qp.planning.budget import Deadline, check_deadline
from fps_qp.planning.grid import Grid, format_point, neighbour_offsets

__all__ = ["greedy_descent"]


def greedy_descent(
    grid: Grid,
    potential: np.ndarray,
    start_cell: tuple[int, ...],
    goal_cell: tuple[int, ...],
    deadline: Deadline | None = None,
) -> list[tuple[int, ...]]:
    """Alg. 2: walk downhill on ``potential`` from ``start_cell`` to ``goal_cell``.

    Every step must go strictly downhill, so the walk ends: at the goal, or where no
    neighbour is lower (a local minimum or a plateau of ``U``); ties go to the first
    neighbour in Alg. 2's order. A revisited cell cannot happen on a strictly decreasing
    walk; it is checked anyway and reported the same way.

    Args:
        grid: The grid (for the coordinates in error messages).
        potential: ``U = U_att + U_rep`` (Alg. 1), shape ``grid.shape``, with ``+inf`` on
            the cells the tip may not enter.
        start_cell: Index of the start cell, d integers.
        goal_cell: Index of the goal cell.
        deadline: Checked before each step (:mod:`~fps_qp.planning.budget`).

    Returns:
        The visited cells, from ``start_cell`` to ``goal_cell`` inclusive.

    Raises:
        PlannerStalled: No neighbour is lower than the current cell, or a cell came up twice.
        PlanningTimeout: ``deadline`` passed.
    """
    # A wall of +inf around the grid: no bounds checks, and the border is never "lower".
    padded = np.full(tuple(n + 2 for n in potential.shape), np.inf)
    padded[(slice(1, -1),) * potential.ndim] = potential
    offsets = np.array(neighbour_offsets(potential.ndim), dtype=np.intp)
    cell = tuple(int(v) for v in start_cell)
    goal = tuple(int(v) for v in goal_cell)
    path = [cell]
    visited = {cell}
    while cell != goal:
        check_deadline(deadline, "the descent (Alg. 2)")
        here = np.array(cell) + 1
        values = padded[tuple((here + offsets).T)]
        k = int(np.argmin(values))
        if not values[k] < padded[tuple(here)]:
            why = (
                f"no {len(offsets)}-neighbour has a lower potential (a local minimum of U, e.g. "
                "in front of a U-shaped group of obstacles)"
            )
            raise PlannerStalled(_stall_message(grid, cell, goal, len(path) - 1, why))
        cell = tuple(int(v) for v in here - 1 + offsets[k])
        if cell in visited:
            why = "it came back to a cell it had visited"
            raise PlannerStalled(_stall_message(grid, cell, goal, len(path), why))
        visited.add(cell)
        path.append(cell)
    return path


def _stall_message(
    grid: Grid, cell: tuple[int, ...], goal: tuple[int, ...], steps: int, why: str
) -> str:
    here, there = grid.point_of(*cell), grid.point_of(*goal)
    return (
        f"greedy descent (Alg. 2) stalled at {format_point(here)} after {steps} steps, "
        f"{np.linalg.norm(there - here):.4f} m from the goal {format_point(there)}: {why}; "
        "set planner.algorithm: astar for the complete planner"
    )
