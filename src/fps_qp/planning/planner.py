"""The planner's entry points: :func:`plan_path` and :func:`plan_field`, in 2-D or 3-D.

The dimension is the length of ``start`` (2: x-y, the paper's planar task; 3: x-y-z); the
grid has that many axes, centred on the arm's ``base``. Start and goal near obstacles:

* an endpoint inside an obstacle, or a goal outside the reach annulus (shell in 3-D) around
  the base, or an endpoint off the workspace, raises :class:`~fps_qp.errors.NoPathFound`;
* an endpoint closer than ``clearance`` to an obstacle (but outside it) is forgiven: its
  cell, and the cells within ``clearance + 2 h`` of it that are blocked only by the
  clearance, become passable, so the path can leave the start (or reach the goal); the
  A* cost and the descent's field push it away from the surface. The start may also lie
  outside the reach annulus (the tip is there, after all): its cell is passable.

Both take a ``deadline`` (:class:`~fps_qp.planning.budget.Deadline`): planning that runs
past it raises :class:`~fps_qp.planning.budget.PlanningTimeout` (reason code ``budget``).
All lengths in metres.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from fps_qp.errors import NoPathFound
from fps_qp.planning.astar import astar_path, step_penalty
from fps_qp.planning.budget import Deadline, check_deadline, each_before
from fps_qp.planning.descent import greedy_descent
from fps_qp.planning.field import blocked_mask, obstacle_axes, point_distance, potential_field
from fps_qp.planning.grid import AXIS_NAMES, Grid, as_point, format_point, make_grid
from fps_qp.planning.path import pull_taut, resample_path
from fps_qp.planning.settings import PlannerSettings
from fps_qp.scene import Obstacle

__all__ = ["PlannedField", "plan_field", "plan_path"]


@dataclass(frozen=True, eq=False)
class PlannedField:
    """The grid and the fields of Alg. 1, as the planner sees them (for plots, too).

    Every array has shape ``grid.shape`` and is read-only; in 2-D it is indexed ``[i, j]``
    for the cell at ``(grid.x[i], grid.y[j])``: a heat map is
    ``pcolormesh(grid.x, grid.y, potential.T)``.

    Attributes:
        grid: The grid.
        attractive: ``U_att``, Eq. (1) with ``k = 1``.
        repulsive: ``U_rep``, Eq. (3); ``+inf`` inside obstacles.
        potential: ``U = U_att + U_rep`` (Alg. 1, Eq. 5).
        blocked: True on cells the tip may not enter (obstacle plus clearance, outside the
            reach annulus or shell), before the start and goal are forgiven.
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
        """Cell-centre x coordinates [m], shape (n_x,)."""
        return self.grid.x

    @property
    def y(self) -> np.ndarray:
        """Cell-centre y coordinates [m], shape (n_y,)."""
        return self.grid.y


def plan_field(
    start: np.ndarray,
    goal: np.ndarray,
    obstacles: Sequence[Obstacle],
    settings: PlannerSettings,
    base: np.ndarray | None = None,
    *, deadline: Deadline | None = None,
) -> PlannedField:
    """Build the grid and the fields of Alg. 1 for a query, checking its endpoints.

    Args:
        start: Tip start [m], shape (d,) with d = 2 or 3.
        goal: Tip goal [m], shape (d,).
        obstacles: Spheres and vertical cylinders.
        settings: Planner settings.
        base: Arm base [m], shape (d,): the centre of the default workspace and of the
            reach annulus or shell; the origin when None.
        deadline: When planning must be done; None: no limit.

    Returns:
        The grid, ``U_att``, ``U_rep``, ``U``, the blocked and the passable cells.

    Raises:
        NoPathFound: An endpoint lies off the workspace or inside an obstacle, or the goal
            lies outside the reach annulus or shell.
        PlanningTimeout: ``deadline`` passed.
        ValueError: ``start`` is not a finite 2- or 3-vector, or ``goal`` or ``base`` not
            one of the same length; ``settings.workspace`` has not ``2 d`` values.
    """
    start, goal, base = _as_query(start, goal, base)
    obstacles = tuple(obstacles)
    grid = make_grid(settings, start, goal, base)
    _check_endpoints(grid, start, goal, obstacles, settings, base, deadline)
    u_att, u_rep, u = potential_field(grid, goal, obstacles, settings, deadline)
    blocked = blocked_mask(
        grid, obstacles, settings.clearance, settings.min_reach, settings.max_reach, base, deadline
    )
    passable = _passable_cells(grid, blocked, (start, goal), obstacles, settings, base, deadline)
    for array in (u_att, u_rep, u, blocked, passable):
        array.setflags(write=False)
    return PlannedField(grid, u_att, u_rep, u, blocked, passable)


def plan_path(
    start: np.ndarray,
    goal: np.ndarray,
    obstacles: Sequence[Obstacle],
    settings: PlannerSettings,
    base: np.ndarray | None = None,
    *,
    backend: str | None = None,
    deadline: Deadline | None = None,
) -> np.ndarray:
    """Plan the tip's path from ``start`` to ``goal`` around ``obstacles`` (Sec. 2).

    Every step between two grid waypoints keeps ``settings.clearance`` from every obstacle
    surface (see :func:`~fps_qp.planning.field.blocked_mask`), with two exceptions: near a
    forgiven start or goal (module docstring), and on the first and last steps, which join
    the exact start and goal to cell centres and may cut into the clearance by a few
    hundredths of a millimetre on the default grid (of order ``h^2 / (r + clearance)``).
    With ``settings.smoothing`` the A* path is then pulled taut, never closer to an obstacle
    than the grid waypoints it replaces (:func:`~fps_qp.planning.path.pull_taut`), and
    resampled at ``resolution``, whose chords cut the taut corners by at most
    ``resolution / 2`` (in practice far less: the corners turn by a few degrees).

    Args:
        start: Tip start [m], shape (d,) with d = 2 (x-y) or 3 (x-y-z).
        goal: Tip goal [m], shape (d,).
        obstacles: Spheres and vertical cylinders (in 2-D both are measured in x-y).
        settings: Planner settings; ``settings.algorithm`` picks the planner.
        base: Arm base [m] (the first joint's origin), shape (d,); the origin when None.
        backend: The A* backend (:func:`~fps_qp.planning.astar.astar_path`); None: the
            compiled A* when numba is available, else the same A* interpreted.
        deadline: When planning must be done (:mod:`~fps_qp.planning.budget`); None: no
            limit.

    Returns:
        The waypoints ``P`` [m], shape (r, d): the centres of the cells the planner
        visited, with the first replaced by ``start`` and the last by ``goal`` exactly and
        repeated points dropped (r == 1 only when start equals goal); resampled to
        ``settings.waypoint_spacing`` when that is set.

    Raises:
        PlannerStalled: ``"descent"`` stopped in a local minimum of the field.
        NoPathFound: No path exists on the grid, or an endpoint is unusable (see the
            module docstring).
        PlanningTimeout: ``deadline`` passed.
        ValueError: As :func:`plan_field`.
    """
    start, goal, base = _as_query(start, goal, base)
    obstacles = tuple(obstacles)
    if settings.algorithm == "none":
        path = resample_path(np.vstack([start, goal]), settings.resolution) if np.any(start != goal) else start[None]
    else:
        path = _grid_path(start, goal, obstacles, settings, base, backend, deadline)
        if settings.algorithm == "astar" and settings.smoothing and path.shape[0] > 2:
            taut = pull_taut(path, obstacles, settings.min_reach, base, deadline)
            path = resample_path(taut, settings.resolution)
    if settings.waypoint_spacing is not None:
        path = resample_path(path, settings.waypoint_spacing)
    return path


def _grid_path(start: np.ndarray, goal: np.ndarray, obstacles: tuple[Obstacle, ...],
               settings: PlannerSettings, base: np.ndarray, backend: str | None,
               deadline: Deadline | None) -> np.ndarray:
    """The cell centres the planner visits, from the exact start to the exact goal."""
    planned = plan_field(start, goal, obstacles, settings, base, deadline=deadline)
    grid = planned.grid
    start_cell, goal_cell = grid.cell_of(start), grid.cell_of(goal)
    if settings.algorithm == "descent":
        walkable = np.where(planned.passable, planned.potential, np.inf)
        cells = greedy_descent(grid, walkable, start_cell, goal_cell, deadline)
    else:
        penalty = step_penalty(grid, obstacles, settings, deadline)
        check_deadline(deadline, "the A* search")
        cells = astar_path(grid, planned.passable, penalty, start_cell, goal_cell, backend)
        check_deadline(deadline, "the A* search")
    path = grid.points_of(np.array(cells))
    if path.shape[0] == 1:
        path = np.vstack([start, goal])
    path[0], path[-1] = start, goal
    moving = np.any(np.diff(path, axis=0) != 0, axis=1)
    return path[np.concatenate([[True], moving])]


def _as_query(start: np.ndarray, goal: np.ndarray, base: np.ndarray | None
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    start = as_point(start, "start")
    goal = as_point(goal, "goal", start.size)
    base = np.zeros(start.size) if base is None else as_point(base, "base", start.size)
    return start, goal, base


def _clearance(point: np.ndarray, obstacle: Obstacle) -> float:
    """Distance [m] of ``point`` from an obstacle's surface, in the obstacle's axes."""
    if obstacle.is_exact:
        return float(obstacle.clearance(point[None, :])[0])
    k = obstacle_axes(obstacle, point.size)
    return float(np.linalg.norm(point[:k] - obstacle.center[:k])) - obstacle.radius


def _passable_cells(
    grid: Grid,
    blocked: np.ndarray,
    ends: tuple[np.ndarray, np.ndarray],
    obstacles: Sequence[Obstacle],
    settings: PlannerSettings,
    base: np.ndarray,
    deadline: Deadline | None,
) -> np.ndarray:
    """The cells that are not blocked, plus the forgiven ones around the start and the goal
    (see the module docstring)."""
    passable = ~blocked
    near_ends = [p for p in ends if any(_clearance(p, o) < settings.clearance
                                        for o in each_before(obstacles, deadline, "the endpoints' clearance"))]
    if near_ends:
        inside = blocked_mask(grid, obstacles, 0.0, settings.min_reach, settings.max_reach, base, deadline)
        only_clearance = blocked & ~inside
        radius = settings.clearance + 2.0 * grid.resolution
        for point in near_ends:
            passable |= only_clearance & (point_distance(grid, point) <= radius)
    for point in ends:
        passable[grid.cell_of(point)] = True
    return passable


def _obstacle_text(k: int, obstacle: Obstacle) -> str:
    if obstacle.is_exact:
        return f"obstacle {k} ({obstacle.shape} at {format_point(obstacle.center)})"
    kind = "sphere" if obstacle.is_sphere else "vertical cylinder with axis at"
    return f"obstacle {k} ({kind} {format_point(obstacle.center)}, radius {obstacle.radius:.4f} m)"


def _check_endpoints(
    grid: Grid,
    start: np.ndarray,
    goal: np.ndarray,
    obstacles: Sequence[Obstacle],
    settings: PlannerSettings,
    base: np.ndarray,
    deadline: Deadline | None,
) -> None:
    for name, point in (("start", start), ("goal", goal)):
        where = f"the {name} {format_point(point)}"
        if not grid.contains(point):
            ranges = ", ".join(f"{n} in [{axis[0]:.4f}, {axis[-1]:.4f}] m" for n, axis in zip(AXIS_NAMES, grid.axes))
            raise NoPathFound(f"{where} lies outside the planner workspace {ranges}")
        for k, obstacle in enumerate(each_before(obstacles, deadline, "the endpoint checks")):
            if _clearance(point, obstacle) <= 0:
                raise NoPathFound(f"{where} lies inside {_obstacle_text(k, obstacle)}")
    reach = float(np.linalg.norm(goal - base))
    outer = settings.max_reach
    if reach < settings.min_reach or (outer is not None and reach > outer):
        outer_text = "inf" if outer is None else f"{outer:.4f}"
        raise NoPathFound(
            f"the goal {format_point(goal)} lies {reach:.4f} m from the base {format_point(base)}, "
            f"outside the arm's reach [{settings.min_reach:.4f}, {outer_text}] m"
        )
