"""The potential field of Alg. 1 (Eq. 1-5) on a grid of any dimension, vectorised.

Pure functions: each takes a :class:`~fps_qp.planning.grid.Grid` and returns an array of
shape ``grid.shape``. Obstacles are measured in the axes they have: a sphere in x-y-z, a
vertical cylinder (infinite height) in x-y only, so that its distance broadcasts over z; on
a planar grid everything is in x-y (a sphere there is its disc in the plane). All lengths in
metres.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

import numpy as np

from fps_qp.planning.budget import Deadline, each_before
from fps_qp.planning.grid import Grid
from fps_qp.planning.settings import PlannerSettings
from fps_qp.scene import Obstacle

__all__ = [
    "attractive_field",
    "blocked_mask",
    "clearance_field",
    "norm",
    "obstacle_axes",
    "point_distance",
    "potential_field",
    "repulsive_field",
    "surface_distance",
]


def obstacle_axes(obstacle: Obstacle, ndim: int) -> int:
    """How many leading axes an obstacle's distance reads on a ``ndim``-D grid: 3 for a
    sphere in 3-D, else 2 (a vertical cylinder's distance ignores z)."""
    return min(obstacle.center.size, ndim)


def norm(components: Sequence[np.ndarray]) -> np.ndarray:
    """Euclidean norm of broadcastable coordinate differences [m]: ``hypot`` for two (exact
    where the squares would under- or overflow; the planar planner's paths are computed with
    it), the square root of the sum of squares for three (numpy has no 3-argument hypot)."""
    if len(components) == 2:
        distance: np.ndarray = np.hypot(*components)
        return distance
    return np.sqrt(sum(c * c for c in components))


def point_distance(grid: Grid, point: np.ndarray) -> np.ndarray:
    """Distance [m] of every cell centre to ``point`` over its first ``len(point)`` axes,
    broadcastable to ``grid.shape`` (shape ``(n_x, n_y, 1)`` for an x-y point on a 3-D grid).
    """
    point = np.asarray(point, dtype=float).reshape(-1)
    axes = grid.open_axes(point.size)
    return norm([axis - c for axis, c in zip(axes, point)])


def _obstacle_distance(grid: Grid, obstacle: Obstacle) -> np.ndarray:
    """Distance [m] of every cell centre to an obstacle's centre (sphere) or axis (cylinder)."""
    return point_distance(grid, obstacle.center[:obstacle_axes(obstacle, grid.ndim)])


def surface_distance(grid: Grid, obstacle: Obstacle) -> np.ndarray:
    """Distance [m] of every cell centre from an obstacle's surface (negative inside),
    broadcastable to ``grid.shape``: a sphere's or a vertical cylinder's from its centre or
    axis, any other shape's from its own distance function
    (:func:`fps_qp.shapes.signed_distance`, on a 3-D grid only)."""
    if not obstacle.is_exact:
        return _obstacle_distance(grid, obstacle) - obstacle.radius
    if grid.ndim != 3:
        raise ValueError(f"a {obstacle.shape} obstacle needs a 3-D planner grid, got {grid.ndim} axes")
    for cached_grid, cached_obstacle, distance in _SURFACE_CACHE:   # one plan asks 3-4 times
        if cached_grid is grid and cached_obstacle is obstacle:
            return distance
    cells = np.stack(np.meshgrid(*grid.axes, indexing="ij"), axis=-1).reshape(-1, 3)
    distance = obstacle.clearance(cells).reshape(grid.shape)
    distance.setflags(write=False)
    _SURFACE_CACHE.insert(0, (grid, obstacle, distance))
    del _SURFACE_CACHE[8:]
    return distance


#: The last few ``(grid, obstacle, surface distance)`` of the exact shapes, matched by identity.
_SURFACE_CACHE: list[tuple[Grid, Obstacle, np.ndarray]] = []


def attractive_field(grid: Grid, goal: np.ndarray, xi: float) -> np.ndarray:
    """Conic attractive field, Eq. (1) with ``k = 1``: ``U_att = 0.5 * xi * ||s_goal - s||``.

    Its force is Eq. (2), ``F_att = -grad U_att``: the downhill direction the descent
    (Alg. 2) follows on the grid.

    Args:
        grid: The grid.
        goal: Goal ``s_goal`` [m], shape (d,).
        xi: Attractive gain ``xi`` [1/m].

    Returns:
        ``U_att`` at every cell, shape ``grid.shape``; its minimum is at the goal's cell.
    """
    u_att: np.ndarray = 0.5 * xi * point_distance(grid, goal)
    return u_att


def clearance_field(grid: Grid, obstacles: Sequence[Obstacle]) -> np.ndarray:
    """Distance [m] of every cell centre to the nearest obstacle surface (negative inside).

    Returns:
        Shape ``grid.shape``; ``+inf`` everywhere when there are no obstacles.
    """
    clearance = np.full(grid.shape, np.inf)
    for obstacle in obstacles:
        np.minimum(clearance, surface_distance(grid, obstacle), out=clearance)
    return clearance


def repulsive_field(grid: Grid, obstacles: Sequence[Obstacle], eta: float, d0: float,
                    deadline: Deadline | None = None) -> np.ndarray:
    """Repulsive field, Eq. (3), summed over the obstacles as in Alg. 1.

    With ``d`` the distance of a cell centre from an obstacle's surface [m], each obstacle
    contributes ``eta * (1/d - 1/d0)^2`` for ``0 < d <= d0``, 0 for ``d > d0`` and
    ``+inf`` for ``d <= 0`` (inside the obstacle or on its surface). Its force, Eq. (4),
    points away from the obstacle.

    Args:
        grid: The grid.
        obstacles: Spheres and vertical cylinders.
        eta: Repulsive gain ``eta`` [m^2] (Eq. 3).
        d0: Influence distance ``d0`` [m], from the surface.
        deadline: Checked before each obstacle (:mod:`~fps_qp.planning.budget`).

    Returns:
        ``U_rep`` at every cell, shape ``grid.shape``, ``>= 0``.

    Raises:
        PlanningTimeout: ``deadline`` passed.
    """
    distances = (surface_distance(grid, o) for o in each_before(obstacles, deadline, "the repulsive field (Eq. 3)"))
    return _repulsive_sum(distances, grid.shape, eta, d0)


def _repulsive_sum(surface_distances: Iterable[np.ndarray], shape: tuple[int, ...], eta: float,
                   d0: float) -> np.ndarray:
    """Eq. (3) summed over the obstacles, from each one's distance-to-surface array [m]."""
    u_rep = np.zeros(shape)
    for d in surface_distances:  # vectorised over the cells; obstacles are few
        d = np.broadcast_to(d, shape)
        near = (d > 0) & (d <= d0)
        u_rep[near] += eta * (1.0 / d[near] - 1.0 / d0) ** 2
        u_rep[d <= 0] = np.inf
    return u_rep


def potential_field(
    grid: Grid, goal: np.ndarray, obstacles: Sequence[Obstacle], settings: PlannerSettings,
    deadline: Deadline | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The field of Alg. 1: ``U = U_att + U_rep`` (Eq. 1 and 3), the matrix ``F(q)`` of
    Eq. (5), whose forces (Eq. 2 and 4) the paper sums.

    Args:
        grid: The grid.
        goal: Goal [m], shape (d,).
        obstacles: Spheres and vertical cylinders.
        settings: ``attractive_gain`` (``xi``), ``repulsive_gain`` (``eta``) and
            ``influence`` (``d0``).
        deadline: As :func:`repulsive_field`.

    Returns:
        ``(U_att, U_rep, U)``, each of shape ``grid.shape``.
    """
    u_att = attractive_field(grid, goal, settings.attractive_gain)
    u_rep = repulsive_field(grid, obstacles, settings.repulsive_gain, settings.influence, deadline)
    return u_att, u_rep, u_att + u_rep


def blocked_mask(
    grid: Grid,
    obstacles: Sequence[Obstacle],
    clearance: float,
    min_reach: float = 0.0,
    max_reach: float | None = None,
    base: np.ndarray | None = None,
    deadline: Deadline | None = None,
) -> np.ndarray:
    """Cells the tip may not pass: too near an obstacle, or outside the reach annulus/shell.

    A cell is blocked when its centre lies closer than ``sqrt((r + clearance)^2 + d h^2/4)``
    to the centre (or axis) of an obstacle of radius ``r``, ``d`` the grid's dimension. The
    ``d h^2/4`` makes the guarantee hold for the path, not just its cells: a step between
    two free neighbours is a chord of length at most ``h sqrt(d)``, and such a chord stays
    ``clearance`` away from the surface. It costs a margin of about ``d h^2 / (8 (r +
    clearance))``: 0.05 mm for a 12 mm obstacle on the planar 2 mm grid with 10 mm
    clearance. The same holds for the inner ball of the reach shell around ``base``; cells
    farther than ``max_reach`` from it are blocked (the ball is convex). Cells outside the
    workspace do not exist: the grid is the workspace.

    Args:
        grid: The grid.
        obstacles: Spheres and vertical cylinders.
        clearance: Minimum distance of the tip from every obstacle surface [m].
        min_reach: Inner radius of the reach shell around ``base`` [m].
        max_reach: Outer radius [m]; None for no outer limit.
        base: Arm base [m], shape (d,); the origin when None.
        deadline: Checked before each obstacle (:mod:`~fps_qp.planning.budget`).

    Returns:
        Boolean array, shape ``grid.shape``, True where blocked.

    Raises:
        PlanningTimeout: ``deadline`` passed.
    """
    half_chord2 = 0.25 * grid.ndim * grid.resolution**2
    blocked = np.zeros(grid.shape, dtype=bool)
    for obstacle in each_before(obstacles, deadline, "the blocked cells"):
        if obstacle.is_exact:
            # Any shape: a chord whose ends lie sqrt(c^2 + L^2/4) from the nearest surface point
            # keeps c from it (Stewart's theorem on the triangle of the chord and that point).
            blocked |= surface_distance(grid, obstacle) < math.sqrt(clearance**2 + half_chord2)
            continue
        keep_out = math.sqrt((obstacle.radius + clearance) ** 2 + half_chord2)
        blocked |= _obstacle_distance(grid, obstacle) < keep_out
    if min_reach > 0 or max_reach is not None:
        base_distance = point_distance(grid, np.zeros(grid.ndim) if base is None else base)
        if min_reach > 0:
            blocked |= base_distance < math.sqrt(min_reach**2 + half_chord2)
        if max_reach is not None:
            blocked |= base_distance > max_reach
    return blocked
