"""End-effector path planning on a potential-field grid (Sec. 2, Alg. 1-2).

:func:`plan_path` is the entry point: it builds the grid and the field of Alg. 1, then
searches it with the planner that ``settings.algorithm`` names, ``"descent"`` (the paper's
Alg. 2, which stalls in local minima) or ``"astar"`` (complete); ``"none"`` takes the
straight line. :func:`~fps_qp.planning.grid3d.plan_path_3d` does the same on a 3-D grid. :func:`plan_field` gives
the grid and the arrays for a heat map. The path is for the tip only; the IK's
obstacle-avoidance task keeps the links off the obstacles. All lengths in metres.

Start and goal near obstacles:

* an endpoint inside an obstacle, or a goal outside the reach annulus or an endpoint off the
  workspace, raises :class:`~fps_qp.errors.NoPathFound`;
* an endpoint closer than ``clearance`` to an obstacle (but outside it) is forgiven: its
  cell, and the cells within ``clearance + 2 h`` of it that are blocked only by the
  clearance, become passable, so the path can leave the start (or reach the goal); the
  A* cost and the descent's field push it away from the surface. The start may also lie
  outside the reach annulus (the tip is there, after all): its cell is passable.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from fps_qp.errors import NoPathFound
from fps_qp.planning.astar import astar_path, step_penalty
from fps_qp.planning.descent import greedy_descent
from fps_qp.planning.field import (
    Grid,
    attractive_field,
    blocked_mask,
    clearance_field,
    make_grid,
    potential_field,
    repulsive_field,
)
from fps_qp.planning.path import path_length, pull_taut, resample_path, simplify_collinear
from fps_qp.planning.grid3d import Grid3D, grid_cell_count_3d, plan_field_3d, plan_path_3d
from fps_qp.planning.settings import ALGORITHMS, PlannerSettings
from fps_qp.scene import Obstacle

__all__ = [
    "ALGORITHMS",
    "Grid",
    "Grid3D",
    "PlannedField",
    "grid_cell_count_3d",
    "plan_field_3d",
    "plan_path_3d",
    "PlannerSettings",
    "astar_path",
    "attractive_field",
    "blocked_mask",
    "clearance_field",
    "greedy_descent",
    "make_grid",
    "path_length",
    "plan_field",
    "plan_path",
    "potential_field",
    "repulsive_field",
    "resample_path",
    "simplify_collinear",
    "pull_taut",
    "step_penalty",
]


@dataclass(frozen=True, eq=False)
class PlannedField:
    """The grid and the fields of Alg. 1, as the planner sees them (for plots, too).

    Every array has shape ``grid.shape == (nx, ny)``, indexed ``[i, j]`` for the cell at
    ``(grid.x[i], grid.y[j])``: a heat map is ``pcolormesh(grid.x, grid.y, potential.T)``.

    Attributes:
        grid: The grid.
        attractive: ``U_att``, Eq. (1) with ``k = 1``.
        repulsive: ``U_rep``, Eq. (3); ``+inf`` inside obstacles.
        potential: ``U = U_att + U_rep`` (Alg. 1).
        blocked: True on cells the tip may not enter (obstacle plus clearance, outside the
            reach annulus), before the start and goal are forgiven.
        passable: The cells the planners may use: not blocked, or forgiven around the start
            and the goal.
    """

    grid: Grid
    attractive: np.ndarray
    repulsive: np.ndarray
    potential: np.ndarray
    blocked: np.ndarray
    passable: np.ndarray

    @property
    def x(self) -> np.ndarray:
        """Cell-centre x coordinates [m], shape (nx,)."""
        return self.grid.x

    @property
    def y(self) -> np.ndarray:
        """Cell-centre y coordinates [m], shape (ny,)."""
        return self.grid.y


def plan_field(
    start: np.ndarray,
    goal: np.ndarray,
    obstacles: Sequence[Obstacle],
    settings: PlannerSettings,
) -> PlannedField:
    """Build the grid and the fields of Alg. 1 for a query, checking its endpoints.

    Args:
        start: Tip start [m], shape (2,).
        goal: Tip goal [m], shape (2,).
        obstacles: Circular obstacles.
        settings: Planner settings.

    Returns:
        The grid, ``U_att``, ``U_rep``, ``U``, the blocked and the passable cells.

    Raises:
        NoPathFound: An endpoint lies off the workspace or inside an obstacle, or the goal
            lies outside the reach annulus.
        ValueError: ``start`` or ``goal`` is not a finite 2-vector.
    """
    start, goal = _as_point(start, "start"), _as_point(goal, "goal")
    obstacles = tuple(obstacles)
    grid = make_grid(settings, start, goal)
    _check_endpoints(grid, start, goal, obstacles, settings)
    u_att, u_rep, u = potential_field(grid, goal, obstacles, settings)
    blocked = blocked_mask(
        grid, obstacles, settings.clearance, settings.min_reach, settings.max_reach
    )
    passable = _passable_cells(grid, blocked, (start, goal), obstacles, settings)
    for array in (u_att, u_rep, u, blocked, passable):
        array.setflags(write=False)
    return PlannedField(grid, u_att, u_rep, u, blocked, passable)


def plan_path(
    start: np.ndarray,
    goal: np.ndarray,
    obstacles: Sequence[Obstacle],
    settings: PlannerSettings,
) -> np.ndarray:
    """Plan the tip's path from ``start`` to ``goal`` around ``obstacles`` (Sec. 2).

    Args:
        start: Tip start [m], shape (2,).
        goal: Tip goal [m], shape (2,).
        obstacles: Circular obstacles.
        settings: Planner settings; ``settings.algorithm`` picks the planner.

    Every step between two waypoints keeps ``settings.clearance`` from every obstacle
    surface (see :func:`~fps_qp.planning.field.blocked_mask`), with two exceptions: near a
    forgiven start or goal (module docstring), and on the first and last steps, which join
    the exact start and goal to cell centres and may cut into the clearance by a few
    hundredths of a millimetre on the default grid (of order ``h^2 / (r + clearance)``).

    Returns:
        The waypoints ``P`` [m], shape (r, 2): the centres of the cells the planner
        visited, with the first replaced by ``start`` and the last by ``goal`` exactly and
        repeated points dropped (r == 1 only when start equals goal); resampled to
        ``settings.waypoint_spacing`` when that is set.

    Raises:
        PlannerStalled: ``"descent"`` stopped in a local minimum of the field.
        NoPathFound: No path exists on the grid, or an endpoint is unusable (see the
            module docstring).
        ValueError: ``start`` or ``goal`` is not a finite 2-vector.
    """
    start, goal = _as_point(start, "start"), _as_point(goal, "goal")
    if settings.algorithm == "none":
        line = resample_path(np.vstack([start, goal]), settings.resolution) if np.any(start != goal) else start[None]
        return line if settings.waypoint_spacing is None else resample_path(line, settings.waypoint_spacing)
    planned = plan_field(start, goal, obstacles, settings)
    grid = planned.grid
    start_cell, goal_cell = grid.cell_of(start), grid.cell_of(goal)
    if settings.algorithm == "descent":
        walkable = np.where(planned.passable, planned.potential, np.inf)
        cells = greedy_descent(grid, walkable, start_cell, goal_cell)
    else:
        penalty = step_penalty(grid, tuple(obstacles), settings)
        cells = astar_path(grid, planned.passable, penalty, start_cell, goal_cell)
    index = np.array(cells)
    path = np.column_stack([grid.x[index[:, 0]], grid.y[index[:, 1]]])
    if path.shape[0] == 1:
        path = np.vstack([start, goal])
    path[0], path[-1] = start, goal
    moving = np.any(np.diff(path, axis=0) != 0, axis=1)
    path = path[np.concatenate([[True], moving])]
    if settings.algorithm == "astar" and settings.smoothing and path.shape[0] > 2:
        centers = np.array([o.center[:2] for o in obstacles]).reshape(-1, 2)
        radii = np.array([o.radius for o in obstacles], dtype=float)
        path = resample_path(pull_taut(path, centers, radii, settings.min_reach), settings.resolution)
    if settings.waypoint_spacing is not None:
        path = resample_path(path, settings.waypoint_spacing)
    return path


def _as_point(value: np.ndarray, name: str) -> np.ndarray:
    point = np.asarray(value, dtype=float).reshape(-1)
    if point.shape != (2,) or not np.all(np.isfinite(point)):
        raise ValueError(f"{name} must be a finite 2-vector [m], got {value!r}")
    return point


def _passable_cells(
    grid: Grid,
    blocked: np.ndarray,
    ends: tuple[np.ndarray, np.ndarray],
    obstacles: Sequence[Obstacle],
    settings: PlannerSettings,
) -> np.ndarray:
    """The cells that are not blocked, plus the forgiven ones around the start and the goal
    (see the module docstring)."""
    passable = ~blocked
    near_ends = [point for point in ends if _near_obstacle(point, obstacles, settings)]
    if near_ends:
        inside = blocked_mask(grid, obstacles, 0.0, settings.min_reach, settings.max_reach)
        only_clearance = blocked & ~inside
        radius = settings.clearance + 2.0 * grid.resolution
        for point in near_ends:
            near = np.hypot(grid.x[:, None] - point[0], grid.y[None, :] - point[1]) <= radius
            passable |= only_clearance & near
    for point in ends:
        passable[grid.cell_of(point)] = True
    return passable


def _near_obstacle(
    point: np.ndarray, obstacles: Sequence[Obstacle], settings: PlannerSettings
) -> bool:
    """Whether ``point`` lies closer than the clearance to an obstacle surface."""
    return any(np.linalg.norm(point - o.center) - o.radius < settings.clearance for o in obstacles)


def _check_endpoints(
    grid: Grid,
    start: np.ndarray,
    goal: np.ndarray,
    obstacles: Sequence[Obstacle],
    settings: PlannerSettings,
) -> None:
    for name, point in (("start", start), ("goal", goal)):
        where = f"the {name} ({point[0]:.4f}, {point[1]:.4f}) m"
        if not grid.contains(point):
            raise NoPathFound(
                f"{where} lies outside the planner workspace x in [{grid.x[0]:.4f}, "
                f"{grid.x[-1]:.4f}] m, y in [{grid.y[0]:.4f}, {grid.y[-1]:.4f}] m"
            )
        for k, obstacle in enumerate(obstacles):
            if np.linalg.norm(point - obstacle.center) <= obstacle.radius:
                cx, cy = obstacle.center
                raise NoPathFound(
                    f"{where} lies inside obstacle {k} (centre ({cx:.4f}, {cy:.4f}) m, "
                    f"radius {obstacle.radius:.4f} m)"
                )
    reach = float(np.linalg.norm(goal))
    outer = settings.max_reach
    if reach < settings.min_reach or (outer is not None and reach > outer):
        outer_text = "inf" if outer is None else f"{outer:.4f}"
        raise NoPathFound(
            f"the goal ({goal[0]:.4f}, {goal[1]:.4f}) m lies {reach:.4f} m from the base, "
            f"outside the arm's reach annulus [{settings.min_reach:.4f}, {outer_text}] m"
        )
