"""The complete planner: A* on the grid of Alg. 1, with the repulsive field as a step cost.

Same grid and 8-connectivity as the paper's descent (Alg. 2), but a best-first search
instead of a greedy walk, so it finds a path whenever the free cells connect the start to
the goal, and the cheapest one under the step cost

    cost(a -> b) = L * (1 + (p_a + p_b) / 2),    p = potential_weight * rho,

with ``L`` the step length [m] (``h`` or ``h sqrt(2)``) and ``rho`` the repulsive field of
Eq. (3) normalised to 1 at half the influence distance. The heuristic, the euclidean
distance to the goal cell, never exceeds the cost to go, so A* returns an optimal path.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Sequence

import numpy as np
from scipy import ndimage

from fps_qp.errors import NoPathFound
from fps_qp.planning.field import Grid, repulsive_field
from fps_qp.planning.settings import PlannerSettings
from fps_qp.scene import Obstacle

__all__ = ["step_penalty", "capped_penalty", "astar_path"]


def step_penalty(
    grid: Grid, obstacles: Sequence[Obstacle], settings: PlannerSettings
) -> np.ndarray:
    """The per-cell penalty ``p = potential_weight * rho`` of the A* step cost.

    ``rho = (d0/d - 1)^2`` for ``d <= d0`` and 0 beyond, summed over the obstacles: Eq. (3)
    with ``eta = d0^2``, so that it is 1 at ``d = d0/2`` and does not depend on the
    descent's ``repulsive_gain``. It is capped at its value at ``d = h/2`` so that a start
    or goal cell on an obstacle's edge (see :func:`fps_qp.planning.plan_path`) costs a
    finite amount to leave.

    Args:
        grid: The grid.
        obstacles: Circular obstacles.
        settings: ``influence`` (``d0`` [m]), ``potential_weight`` and ``resolution``.

    Returns:
        Shape ``grid.shape``, finite and ``>= 0``.
    """
    d0 = settings.influence
    return capped_penalty(repulsive_field(grid, obstacles, eta=d0**2, d0=d0), settings, grid.resolution)


def capped_penalty(rho: np.ndarray, settings: PlannerSettings, resolution: float) -> np.ndarray:
    """``potential_weight * min(rho, rho(h/2))``: the step penalty from the normalised field
    ``rho`` of :func:`step_penalty` (on any grid, the 3-D planner's too)."""
    cap = max(2.0 * settings.influence / resolution - 1.0, 0.0) ** 2
    penalty: np.ndarray = settings.potential_weight * np.minimum(rho, cap)
    return penalty


def astar_path(
    grid: Grid,
    passable: np.ndarray,
    penalty: np.ndarray,
    start_cell: tuple[int, int],
    goal_cell: tuple[int, int],
) -> list[tuple[int, int]]:
    """Cheapest 8-connected path over the passable cells (A*, ``heapq``).

    A flood fill (``scipy.ndimage.label``) first checks that the start and the goal share a
    free region, so an impossible query fails at once with a reason instead of after
    exhausting the grid.

    Args:
        grid: The grid.
        passable: Boolean, shape ``grid.shape``: the cells the tip may enter.
        penalty: Per-cell penalty ``p >= 0`` of the step cost, shape ``grid.shape``
            (:func:`step_penalty`).
        start_cell: Index ``(i, j)`` of the start cell.
        goal_cell: Index ``(i, j)`` of the goal cell.

    Returns:
        The cells of the path, from ``start_cell`` to ``goal_cell`` inclusive.

    Raises:
        NoPathFound: The start or the goal cell is not passable, or no passable path joins
            them.
    """
    for name, cell in (("start", start_cell), ("goal", goal_cell)):
        if not passable[cell]:
            x, y = grid.point_of(*cell)
            raise NoPathFound(f"the {name} cell at ({x:.4f}, {y:.4f}) m is blocked")
    labels, _ = ndimage.label(passable, structure=np.ones((3, 3), dtype=bool))
    if labels[start_cell] != labels[goal_cell]:
        sx, sy = grid.point_of(*start_cell)
        gx, gy = grid.point_of(*goal_cell)
        goal_region = int(np.count_nonzero(labels == labels[goal_cell]))
        raise NoPathFound(
            f"no collision-free path from the start cell ({sx:.4f}, {sy:.4f}) m to the goal "
            f"cell ({gx:.4f}, {gy:.4f}) m: they lie in disconnected free regions of the grid "
            f"(the goal's has {goal_region} cells of {grid.resolution} m); the obstacles grown "
            "by the clearance, the reach annulus or the workspace border wall them apart"
        )

    nx, ny = passable.shape
    # Flat indices on a grid padded with a blocked border: no bounds checks in the loop.
    stride = ny + 2
    open_cells = np.zeros((nx + 2, ny + 2), dtype=bool)
    open_cells[1:-1, 1:-1] = passable
    half_penalty = np.zeros((nx + 2, ny + 2))
    half_penalty[1:-1, 1:-1] = 0.5 * penalty
    is_open = open_cells.ravel().tolist()
    half_p = half_penalty.ravel().tolist()
    h = grid.resolution
    offsets = ((1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1))
    steps = [(di * stride + dj, h * math.hypot(di, dj)) for di, dj in offsets]
    start = (start_cell[0] + 1) * stride + start_cell[1] + 1
    goal = (goal_cell[0] + 1) * stride + goal_cell[1] + 1
    gi, gj = divmod(goal, stride)

    def heuristic(node: int) -> float:
        i, j = divmod(node, stride)
        return h * math.hypot(i - gi, j - gj)

    cost_to = {start: 0.0}
    parent = {start: -1}
    done: set[int] = set()
    frontier = [(heuristic(start), 0.0, start)]
    while frontier:
        _, cost, node = heapq.heappop(frontier)
        if node == goal:
            break
        if node in done:
            continue
        done.add(node)
        p_node = half_p[node]
        for off, length in steps:
            nxt = node + off
            if not is_open[nxt] or nxt in done:
                continue
            new_cost = cost + length * (1.0 + p_node + half_p[nxt])
            if new_cost < cost_to.get(nxt, math.inf):
                cost_to[nxt] = new_cost
                parent[nxt] = node
                heapq.heappush(frontier, (new_cost + heuristic(nxt), new_cost, nxt))
    else:  # unreachable after the flood fill; kept so that the search can never loop
        raise NoPathFound("A* exhausted the free cells without reaching the goal")

    cells = []
    node = goal
    while node != -1:
        i, j = divmod(node, stride)
        cells.append((i - 1, j - 1))
        node = parent[node]
    return cells[::-1]
