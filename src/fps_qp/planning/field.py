"""The planning grid and the potential field of Alg. 1, vectorised.

Pure functions: each takes a :class:`Grid` and returns an array of shape ``grid.shape ==
(nx, ny)`` indexed ``[i, j]`` for the cell at ``(grid.x[i], grid.y[j])``, as the paper's
``F(q)[x, y]``. For an image with x to the right, plot the transpose:
``pcolormesh(grid.x, grid.y, U.T)``. All lengths in metres.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from fps_qp.planning.settings import PlannerSettings
from fps_qp.scene import Obstacle

__all__ = [
    "Grid",
    "make_grid",
    "attractive_field",
    "repulsive_field",
    "repulsive_from_distances",
    "potential_field",
    "clearance_field",
    "blocked_mask",
]


@dataclass(frozen=True, eq=False)
class Grid:
    """A regular grid of cell centres over a rectangular workspace.

    Attributes:
        x: Cell-centre x coordinates [m], shape (nx,), increasing by ``resolution``.
        y: Cell-centre y coordinates [m], shape (ny,), increasing by ``resolution``.
        resolution: Cell size ``h`` [m].
    """

    x: np.ndarray
    y: np.ndarray
    resolution: float

    def __post_init__(self) -> None:
        for name in ("x", "y"):
            values = np.array(getattr(self, name), dtype=float).reshape(-1)
            values.setflags(write=False)
            object.__setattr__(self, name, values)

    @property
    def shape(self) -> tuple[int, int]:
        """``(nx, ny)``: the shape of every field on this grid."""
        return (self.x.size, self.y.size)

    def points(self) -> np.ndarray:
        """Every cell centre [m], shape (nx, ny, 2)."""
        xx, yy = np.meshgrid(self.x, self.y, indexing="ij")
        return np.stack([xx, yy], axis=-1)

    def contains(self, point: np.ndarray) -> bool:
        """Whether ``point`` [m] lies on the grid (within half a cell of a cell centre)."""
        px, py = np.asarray(point, dtype=float).reshape(2)
        half = 0.5 * self.resolution + 1e-12  # a point on the outer cell edge is on the grid
        return bool(
            self.x[0] - half <= px <= self.x[-1] + half
            and self.y[0] - half <= py <= self.y[-1] + half
        )

    def cell_of(self, point: np.ndarray) -> tuple[int, int]:
        """Index ``(i, j)`` of the cell whose centre is nearest to ``point``.

        Args:
            point: Position [m], shape (2,).

        Raises:
            ValueError: The point lies off the grid.
        """
        if not self.contains(point):
            raise ValueError(f"point {np.asarray(point).tolist()} m lies outside the grid")
        px, py = np.asarray(point, dtype=float).reshape(2)
        i = round((px - self.x[0]) / self.resolution)
        j = round((py - self.y[0]) / self.resolution)
        return (min(max(i, 0), self.x.size - 1), min(max(j, 0), self.y.size - 1))

    def point_of(self, i: int, j: int) -> np.ndarray:
        """Centre [m] of cell ``(i, j)``, shape (2,)."""
        return np.array([self.x[i], self.y[j]])


def make_grid(settings: PlannerSettings, start: np.ndarray, goal: np.ndarray) -> Grid:
    """The grid over ``settings.workspace``, or over the square bounding the arm's reach.

    The grid is aligned on the goal: one cell centre is ``goal`` exactly, as on the paper's
    grid, where the goal's cell holds the minimum of the field (Fig. 3). Otherwise a goal on
    a cell boundary would leave two cells with the same lowest ``U_att``, and the descent
    (Alg. 2) could stop on the wrong one. Cell centres step by ``settings.resolution`` and
    lie inside the workspace. The default workspace is the square ``[-R, R]^2`` grown by
    one cell, so that a stretched arm's tip (at ``R``) lies on the grid.

    Args:
        settings: Planner settings (``resolution``, ``workspace``, ``max_reach``).
        start: Tip start [m], shape (2,); sizes the default workspace when ``max_reach``
            is ``None``.
        goal: Tip goal [m], shape (2,): a cell centre of the grid.

    Raises:
        ValueError: The default workspace would be empty (start and goal at the base) or
            holds no cell.
    """
    h = settings.resolution
    if settings.workspace is not None:
        xmin, xmax, ymin, ymax = settings.workspace
    else:
        if settings.max_reach is not None:
            reach = settings.max_reach
        else:
            reach = max(float(np.linalg.norm(start)), float(np.linalg.norm(goal)))
        if reach <= 0:
            raise ValueError("cannot size the default workspace: start and goal at the base")
        xmin, xmax, ymin, ymax = -reach - h, reach + h, -reach - h, reach + h
    goal = np.asarray(goal, dtype=float).reshape(2)
    axes = []
    for low, high, anchor in ((xmin, xmax, goal[0]), (ymin, ymax, goal[1])):
        # The slack keeps a bound that lies on the grid up to rounding.
        first = anchor - h * math.floor((anchor - low) / h + 1e-9)
        count = math.floor((high - first) / h + 1e-9) + 1
        if count < 1:
            raise ValueError(f"the workspace {settings.workspace!r} holds no grid cell")
        axes.append(first + h * np.arange(count))
    return Grid(x=axes[0], y=axes[1], resolution=h)


def attractive_field(grid: Grid, goal: np.ndarray, xi: float) -> np.ndarray:
    """Conic attractive field, Eq. (1) with ``k = 1``: ``U_att = 0.5 * xi * ||s_goal - s||``.

    Args:
        grid: The grid.
        goal: Goal ``s_goal`` [m], shape (2,).
        xi: Attractive gain ``xi`` [1/m].

    Returns:
        ``U_att`` at every cell, shape (nx, ny); its minimum is at the cell nearest the goal.
    """
    goal = np.asarray(goal, dtype=float).reshape(2)
    dx = grid.x[:, None] - goal[0]
    dy = grid.y[None, :] - goal[1]
    u_att: np.ndarray = 0.5 * xi * np.hypot(dx, dy)
    return u_att


def _centre_distance(grid: Grid, obstacle: Obstacle) -> np.ndarray:
    """Distance [m] of every cell centre to the obstacle's centre, shape (nx, ny)."""
    cx, cy = obstacle.center
    distance: np.ndarray = np.hypot(grid.x[:, None] - cx, grid.y[None, :] - cy)
    return distance


def clearance_field(grid: Grid, obstacles: Sequence[Obstacle]) -> np.ndarray:
    """Distance [m] of every cell centre to the nearest obstacle surface (negative inside).

    Returns:
        Shape (nx, ny); ``+inf`` everywhere when there are no obstacles.
    """
    clearance = np.full(grid.shape, np.inf)
    for obstacle in obstacles:
        np.minimum(clearance, _centre_distance(grid, obstacle) - obstacle.radius, out=clearance)
    return clearance


def repulsive_field(grid: Grid, obstacles: Sequence[Obstacle], eta: float, d0: float) -> np.ndarray:
    """Repulsive field, Eq. (3), summed over the obstacles as in Alg. 1.

    With ``d`` the distance of a cell centre from an obstacle's surface [m], each obstacle
    contributes ``eta * (1/d - 1/d0)^2`` for ``0 < d <= d0``, 0 for ``d > d0`` and
    ``+inf`` for ``d <= 0`` (inside the obstacle or on its surface).

    Args:
        grid: The grid.
        obstacles: Circular obstacles.
        eta: Repulsive gain ``eta`` [m^2] (Eq. 3).
        d0: Influence distance ``d0`` [m], from the surface.

    Returns:
        ``U_rep`` at every cell, shape (nx, ny), ``>= 0``.
    """
    return repulsive_from_distances((_centre_distance(grid, o) - o.radius for o in obstacles), grid.shape,
                                    eta, d0)


def repulsive_from_distances(surface_distances, shape: tuple[int, ...], eta: float, d0: float) -> np.ndarray:
    """Eq. (3) summed over the obstacles, from each obstacle's distance-to-surface array [m]
    (broadcast to ``shape``): the body of :func:`repulsive_field` on any grid (the 3-D
    planner's too). ``+inf`` where a distance is <= 0."""
    u_rep = np.zeros(shape)
    for d in surface_distances:  # vectorised over the cells; obstacles are few
        d = np.broadcast_to(d, shape)
        near = (d > 0) & (d <= d0)
        u_rep[near] += eta * (1.0 / d[near] - 1.0 / d0) ** 2
        u_rep[d <= 0] = np.inf
    return u_rep


def potential_field(
    grid: Grid, goal: np.ndarray, obstacles: Sequence[Obstacle], settings: PlannerSettings
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The field of Alg. 1: ``U = U_att + U_rep`` (Eq. 1 and 3).

    Args:
        grid: The grid.
        goal: Goal [m], shape (2,).
        obstacles: Circular obstacles.
        settings: ``attractive_gain`` (``xi``), ``repulsive_gain`` (``eta``) and
            ``influence`` (``d0``).

    Returns:
        ``(U_att, U_rep, U)``, each of shape (nx, ny).
    """
    u_att = attractive_field(grid, goal, settings.attractive_gain)
    u_rep = repulsive_field(grid, obstacles, settings.repulsive_gain, settings.influence)
    return u_att, u_rep, u_att + u_rep


def blocked_mask(
    grid: Grid,
    obstacles: Sequence[Obstacle],
    clearance: float,
    min_reach: float = 0.0,
    max_reach: float | None = None,
) -> np.ndarray:
    """Cells the tip may not pass: too near an obstacle, or outside the reach annulus.

    A cell is blocked when its centre lies closer than ``sqrt((r + clearance)^2 + h^2/2)``
    to the centre of an obstacle of radius ``r``. The ``h^2/2`` makes the guarantee hold for
    the path, not just its cells: a step between two free 8-neighbours is a chord of length
    at most ``h sqrt(2)``, and such a chord stays ``clearance`` away from the surface. It
    costs a margin of about ``h^2 / (4 (r + clearance))``: 0.05 mm for a 12 mm obstacle on
    the default 2 mm grid with 10 mm clearance. The same holds for the inner circle of the
    reach annulus; the outer disc is convex. Cells outside the workspace do not exist: the
    grid is the workspace.

    Args:
        grid: The grid.
        obstacles: Circular obstacles.
        clearance: Minimum distance of the tip from every obstacle surface [m].
        min_reach: Inner radius of the reach annulus around the base (origin) [m].
        max_reach: Outer radius [m]; ``None`` for no outer limit.

    Returns:
        Boolean array, shape (nx, ny), True where blocked.
    """
    h2 = grid.resolution**2
    blocked = np.zeros(grid.shape, dtype=bool)
    for obstacle in obstacles:
        keep_out = math.sqrt((obstacle.radius + clearance) ** 2 + 0.5 * h2)
        blocked |= _centre_distance(grid, obstacle) < keep_out
    base_distance = np.hypot(grid.x[:, None], grid.y[None, :])
    if min_reach > 0:
        blocked |= base_distance < math.sqrt(min_reach**2 + 0.5 * h2)
    if max_reach is not None:
        blocked |= base_distance > max_reach
    return blocked
