"""The paper's planner: greedy descent of the potential field (Alg. 2).

From the start cell, step to the 8-neighbour of lowest potential until the goal cell. The
paper claims this gives the shortest path; it does not, and it stops in local minima of
``U`` (in front of a U-shaped group of obstacles, say). Here it stops with
:class:`~fps_qp.errors.PlannerStalled` instead of looping; :mod:`fps_qp.planning.astar` is
the complete planner on the same grid.
"""

from __future__ import annotations

import numpy as np

from fps_qp.errors import PlannerStalled
from fps_qp.planning.field import Grid

__all__ = ["NEIGHBOURS", "greedy_descent"]

NEIGHBOURS: tuple[tuple[int, int], ...] = (
    (-1, 0),
    (1, 0),
    (0, -1),
    (0, 1),
    (-1, -1),
    (-1, 1),
    (1, -1),
    (1, 1),
)
"""The 8-neighbour offsets ``(di, dj)`` in the order of Alg. 2, Steps 7-14 (ties go to the
first)."""


def greedy_descent(
    grid: Grid,
    potential: np.ndarray,
    start_cell: tuple[int, int],
    goal_cell: tuple[int, int],
) -> list[tuple[int, int]]:
    """Alg. 2: walk downhill on ``potential`` from ``start_cell`` to ``goal_cell``.

    Every step must go strictly downhill, so the walk ends: at the goal, or where no
    neighbour is lower (a local minimum or a plateau of ``U``). A revisited cell cannot
    happen on a strictly decreasing walk; it is checked anyway and reported the same way.

    Args:
        grid: The grid (for the coordinates in error messages).
        potential: ``U = U_att + U_rep`` (Alg. 1), shape ``grid.shape``, with ``+inf`` on
            the cells the tip may not enter.
        start_cell: Index ``(i, j)`` of the start cell.
        goal_cell: Index ``(i, j)`` of the goal cell.

    Returns:
        The visited cells, from ``start_cell`` to ``goal_cell`` inclusive.

    Raises:
        PlannerStalled: No neighbour is lower than the current cell, or a cell came up twice.
    """
    nx, ny = potential.shape
    # A wall of +inf around the grid: no bounds checks, and the border is never "lower".
    padded = np.full((nx + 2, ny + 2), np.inf)
    padded[1:-1, 1:-1] = potential
    cell = (int(start_cell[0]), int(start_cell[1]))
    goal = (int(goal_cell[0]), int(goal_cell[1]))
    path = [cell]
    visited = {cell}
    while cell != goal:
        i, j = cell
        here = padded[i + 1, j + 1]
        values = [padded[i + 1 + di, j + 1 + dj] for di, dj in NEIGHBOURS]
        k = int(np.argmin(values))
        if not values[k] < here:
            why = (
                "no 8-neighbour has a lower potential (a local minimum of U, e.g. in front "
                "of a U-shaped group of obstacles)"
            )
            raise PlannerStalled(_stall_message(grid, cell, goal, len(path) - 1, why))
        cell = (i + NEIGHBOURS[k][0], j + NEIGHBOURS[k][1])
        if cell in visited:
            why = "it came back to a cell it had visited"
            raise PlannerStalled(_stall_message(grid, cell, goal, len(path), why))
        visited.add(cell)
        path.append(cell)
    return path


def _stall_message(
    grid: Grid, cell: tuple[int, int], goal: tuple[int, int], steps: int, why: str
) -> str:
    x, y = grid.point_of(*cell)
    gx, gy = grid.point_of(*goal)
    return (
        f"greedy descent (Alg. 2) stalled at ({x:.4f}, {y:.4f}) m after {steps} steps, "
        f"{np.hypot(gx - x, gy - y):.4f} m from the goal ({gx:.4f}, {gy:.4f}) m: {why}; "
        "set planner.algorithm: astar for the complete planner"
    )
