"""The 3-D planner: grid, potential field (Alg. 1) and path search in x-y-z, vectorised.

The 3-D counterpart of :mod:`fps_qp.planning.field`, :mod:`~fps_qp.planning.astar` and
:mod:`~fps_qp.planning.descent`, for a Panda or UR5 tip reaching around spheres and
vertical cylinders (infinite height, distances in x-y only). Every field has shape
``grid.shape == (nx, ny, nz)``, indexed ``[i, j, k]`` for the cell at
``(grid.x[i], grid.y[j], grid.z[k])``. The arm's base is at ``base`` (the origin by
default); the reach shell ``min_reach <= ||s - base|| <= max_reach`` is centred on it.

:func:`plan_path_3d` is the entry point; ``settings.algorithm`` picks the planner:

* ``"astar"``: complete on the 26-connected grid, cheapest path under the step cost
  ``L * (1 + (p_a + p_b) / 2)`` of :func:`fps_qp.planning.astar.step_penalty`. A compiled
  A* (numba) when numba is installed and not disabled (``FPS_QP_NUMBA=0``), else
  :func:`scipy.sparse.csgraph.dijkstra` over the passable cells of the start's free region:
  both return a cheapest path (the costs agree; ties may be broken differently).
* ``"descent"``: the paper's Alg. 2 over the 26 neighbours; stalls in local minima.
* ``"none"``: the straight segment from start to goal.

Start and goal near obstacles are handled as in :mod:`fps_qp.planning` (planar): an
endpoint off the workspace or inside an obstacle, or a goal outside the reach shell, raises
:class:`~fps_qp.errors.NoPathFound`; an endpoint closer than ``clearance`` to an obstacle
(but outside it) is forgiven, its cell and the cells within ``clearance + 2 h`` of it that
are blocked only by the clearance become passable. The start may lie outside the reach
shell: its cell is passable. All lengths in metres.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from fps_qp.errors import NoPathFound, PlannerStalled
from fps_qp.planning.astar import capped_penalty
from fps_qp.planning.field import repulsive_from_distances
from fps_qp.planning.path import path_length, resample_polyline
from fps_qp.planning.settings import PlannerSettings
from fps_qp.robot import _numba_jit
from fps_qp.scene import Obstacle

__all__ = [
    "COMPILED",
    "Grid3D",
    "NEIGHBOURS_3D",
    "PlannedField3D",
    "astar_path_3d",
    "attractive_field_3d",
    "blocked_mask_3d",
    "clearance_field_3d",
    "grid_cell_count_3d",
    "greedy_descent_3d",
    "make_grid_3d",
    "path_length_3d",
    "plan_field_3d",
    "plan_path_3d",
    "potential_field_3d",
    "pull_taut_3d",
    "repulsive_field_3d",
    "resample_path_3d",
    "segment_clearance_3d",
    "step_penalty_3d",
    "subdivide_path_3d",
]

NEIGHBOURS_3D: tuple[tuple[int, int, int], ...] = tuple(
    (di, dj, dk)
    for di in (-1, 0, 1)
    for dj in (-1, 0, 1)
    for dk in (-1, 0, 1)
    if (di, dj, dk) != (0, 0, 0)
)
"""The 26-neighbour offsets ``(di, dj, dk)``, lexicographic (ties of the descent go to the
first)."""


# -- grid ------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Grid3D:
    """A regular grid of cell centres over a box.

    Attributes:
        x: Cell-centre x coordinates [m], shape (nx,), increasing by ``resolution``.
        y: Cell-centre y coordinates [m], shape (ny,).
        z: Cell-centre z coordinates [m], shape (nz,).
        resolution: Cell size ``h`` [m].
    """

    x: np.ndarray
    y: np.ndarray
    z: np.ndarray
    resolution: float

    def __post_init__(self) -> None:
        for name in ("x", "y", "z"):
            values = np.array(getattr(self, name), dtype=float).reshape(-1)
            values.setflags(write=False)
            object.__setattr__(self, name, values)

    @property
    def shape(self) -> tuple[int, int, int]:
        """``(nx, ny, nz)``: the shape of every field on this grid."""
        return (self.x.size, self.y.size, self.z.size)

    @property
    def size(self) -> int:
        """Number of cells."""
        return self.x.size * self.y.size * self.z.size

    def axes(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The axes as broadcastable arrays, shapes (nx,1,1), (1,ny,1), (1,1,nz) [m]."""
        return self.x[:, None, None], self.y[None, :, None], self.z[None, None, :]

    def contains(self, point: np.ndarray) -> bool:
        """Whether ``point`` [m] lies on the grid (within half a cell of a cell centre)."""
        p = np.asarray(point, dtype=float).reshape(3)
        half = 0.5 * self.resolution + 1e-12  # a point on the outer cell face is on the grid
        return bool(
            all(a[0] - half <= v <= a[-1] + half for a, v in zip((self.x, self.y, self.z), p))
        )

    def cell_of(self, point: np.ndarray) -> tuple[int, int, int]:
        """Index ``(i, j, k)`` of the cell whose centre is nearest to ``point`` [m], shape (3,).

        Raises:
            ValueError: The point lies off the grid.
        """
        if not self.contains(point):
            raise ValueError(f"point {np.asarray(point).tolist()} m lies outside the grid")
        p = np.asarray(point, dtype=float).reshape(3)
        index = []
        for axis, value in zip((self.x, self.y, self.z), p):
            n = round((value - axis[0]) / self.resolution)
            index.append(min(max(int(n), 0), axis.size - 1))
        return (index[0], index[1], index[2])

    def point_of(self, i: int, j: int, k: int) -> np.ndarray:
        """Centre [m] of cell ``(i, j, k)``, shape (3,)."""
        return np.array([self.x[i], self.y[j], self.z[k]])

    def points_of(self, cells: np.ndarray) -> np.ndarray:
        """Centres [m] of the cells ``cells`` (p, 3) of indices, shape (p, 3)."""
        cells = np.asarray(cells, dtype=np.intp).reshape(-1, 3)
        return np.column_stack([self.x[cells[:, 0]], self.y[cells[:, 1]], self.z[cells[:, 2]]])


def _grid_axes(
    settings: PlannerSettings, start: np.ndarray, goal: np.ndarray, base: np.ndarray
) -> list[tuple[float, int]]:
    """``(first cell centre [m], cell count)`` along x, y and z (see :func:`make_grid_3d`)."""
    h = settings.resolution
    start, goal = _as_point(start, "start"), _as_point(goal, "goal")
    base = _as_point(base, "base")
    if settings.workspace is not None:
        if len(settings.workspace) != 6:
            raise ValueError(
                "a 3-D planner workspace needs 6 numbers (xmin, xmax, ymin, ymax, zmin, zmax) "
                f"[m], got {settings.workspace!r}"
            )
        values = [float(v) for v in settings.workspace]
        bounds = [(values[2 * a], values[2 * a + 1]) for a in range(3)]
    else:
        if settings.max_reach is not None:
            reach = float(settings.max_reach)
        else:
            reach = max(float(np.linalg.norm(start - base)), float(np.linalg.norm(goal - base)))
        if reach <= 0:
            raise ValueError("cannot size the default workspace: start and goal at the base")
        margin = max(0.25 * reach, 0.1)
        bounds = []
        for a in range(3):
            low = max(min(start[a], goal[a]) - margin, base[a] - reach - h)
            high = min(max(start[a], goal[a]) + margin, base[a] + reach + h)
            if high < low:  # start and goal both far off the reach cube: one cell at the goal
                low = high = goal[a]
            bounds.append((low, high))
    axes = []
    for (low, high), anchor in zip(bounds, goal):
        # The slack keeps a bound that lies on the grid up to rounding (as make_grid does).
        first = anchor - h * math.floor((anchor - low) / h + 1e-9)
        count = math.floor((high - first) / h + 1e-9) + 1
        if count < 1:
            raise ValueError(f"the workspace {bounds!r} m holds no grid cell")
        axes.append((first, count))
    return axes


def grid_cell_count_3d(
    settings: PlannerSettings, start: np.ndarray, goal: np.ndarray, base: np.ndarray | None = None
) -> int:
    """The number of cells :func:`make_grid_3d` would build, without allocating them.

    Args:
        settings: Planner settings (``resolution``, ``workspace``, ``max_reach``).
        start: Tip start [m], shape (3,).
        goal: Tip goal [m], shape (3,).
        base: Arm base [m], shape (3,); the origin when None.
    """
    base = np.zeros(3) if base is None else base
    count = 1
    for _, n in _grid_axes(settings, start, goal, base):
        count *= n
    return count


def make_grid_3d(
    settings: PlannerSettings, start: np.ndarray, goal: np.ndarray, base: np.ndarray | None = None
) -> Grid3D:
    """The grid over ``settings.workspace``, or over the box around start and goal.

    The default box is the bounding box of start and goal grown by ``max(0.25 R, 0.1 m)``
    on every side, clipped to the cube ``base +/- (R + h)``, with ``R = settings.max_reach``
    (when None: the larger distance of start and goal from the base). As
    :func:`fps_qp.planning.field.make_grid` does, the grid is aligned on the goal (one cell
    centre is ``goal`` exactly) and its cell centres lie inside the box.

    Args:
        settings: Planner settings (``resolution``, ``workspace`` with 6 values,
            ``max_reach``).
        start: Tip start [m], shape (3,).
        goal: Tip goal [m], shape (3,).
        base: Arm base [m], shape (3,); the origin when None.

    Raises:
        ValueError: The workspace has not 6 values, holds no cell, or the default one
            cannot be sized (start and goal at the base with no ``max_reach``).
    """
    base = np.zeros(3) if base is None else base
    h = settings.resolution
    axes = [first + h * np.arange(n) for first, n in _grid_axes(settings, start, goal, base)]
    return Grid3D(x=axes[0], y=axes[1], z=axes[2], resolution=h)


# -- fields ----------------------------------------------------------------------------------


def _axis_distance(grid: Grid3D, obstacle: Obstacle) -> np.ndarray:
    """Distance [m] of every cell centre to a sphere's centre, shape (nx, ny, nz), or to a
    vertical cylinder's axis (in x-y), shape (nx, ny, 1) (broadcasts over z)."""
    x, y, z = grid.axes()
    c = obstacle.center
    if obstacle.is_sphere:
        distance: np.ndarray = np.sqrt((x - c[0]) ** 2 + (y - c[1]) ** 2 + (z - c[2]) ** 2)
    else:
        distance = np.hypot(x - c[0], y - c[1])
    return distance


def _base_distance(grid: Grid3D, base: np.ndarray) -> np.ndarray:
    x, y, z = grid.axes()
    distance: np.ndarray = np.sqrt((x - base[0]) ** 2 + (y - base[1]) ** 2 + (z - base[2]) ** 2)
    return distance


def attractive_field_3d(grid: Grid3D, goal: np.ndarray, xi: float) -> np.ndarray:
    """Conic attractive field, Eq. (1) with ``k = 1``: ``U_att = 0.5 * xi * ||s_goal - s||``.

    Args:
        grid: The grid.
        goal: Goal ``s_goal`` [m], shape (3,).
        xi: Attractive gain ``xi`` [1/m].

    Returns:
        ``U_att`` at every cell, shape (nx, ny, nz); 0 at the goal's cell.
    """
    u_att: np.ndarray = 0.5 * xi * _base_distance(grid, _as_point(goal, "goal"))
    return u_att


def clearance_field_3d(grid: Grid3D, obstacles: Sequence[Obstacle]) -> np.ndarray:
    """Distance [m] of every cell centre to the nearest obstacle surface (negative inside).

    Returns:
        Shape (nx, ny, nz); ``+inf`` everywhere when there are no obstacles.
    """
    clearance = np.full(grid.shape, np.inf)
    for obstacle in obstacles:
        np.minimum(clearance, _axis_distance(grid, obstacle) - obstacle.radius, out=clearance)
    return clearance


def repulsive_field_3d(
    grid: Grid3D, obstacles: Sequence[Obstacle], eta: float, d0: float
) -> np.ndarray:
    """Repulsive field, Eq. (3), summed over the obstacles as in Alg. 1.

    With ``d`` the distance of a cell centre from an obstacle's surface [m] (a cylinder's in
    x-y), each obstacle contributes ``eta * (1/d - 1/d0)^2`` for ``0 < d <= d0``, 0 beyond
    and ``+inf`` for ``d <= 0``.

    Args:
        grid: The grid.
        obstacles: Spheres and vertical cylinders.
        eta: Repulsive gain [m^2].
        d0: Influence distance [m], from the surface.

    Returns:
        ``U_rep``, shape (nx, ny, nz), ``>= 0``.
    """
    return repulsive_from_distances((_axis_distance(grid, o) - o.radius for o in obstacles), grid.shape,
                                    eta, d0)


def potential_field_3d(
    grid: Grid3D, goal: np.ndarray, obstacles: Sequence[Obstacle], settings: PlannerSettings
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The field of Alg. 1: ``(U_att, U_rep, U = U_att + U_rep)``, each (nx, ny, nz)."""
    u_att = attractive_field_3d(grid, goal, settings.attractive_gain)
    u_rep = repulsive_field_3d(grid, obstacles, settings.repulsive_gain, settings.influence)
    return u_att, u_rep, u_att + u_rep


def blocked_mask_3d(
    grid: Grid3D,
    obstacles: Sequence[Obstacle],
    clearance: float,
    min_reach: float = 0.0,
    max_reach: float | None = None,
    base: np.ndarray | None = None,
) -> np.ndarray:
    """Cells the tip may not pass: too near an obstacle, or outside the reach shell.

    A cell is blocked when its centre lies closer than ``sqrt((r + clearance)^2 + 3 h^2/4)``
    to a sphere's centre or a cylinder's axis (radius ``r``): a step between two free
    26-neighbours is a chord of length at most ``h sqrt(3)``, and such a chord stays
    ``clearance`` away from the surface (the planar chord argument of
    :func:`fps_qp.planning.field.blocked_mask`). The same holds for the inner ball of the
    reach shell; cells farther than ``max_reach`` from ``base`` are blocked (the ball is
    convex).

    Args:
        grid: The grid.
        obstacles: Spheres and vertical cylinders.
        clearance: Minimum distance of the tip from every obstacle surface [m].
        min_reach: Inner radius of the reach shell around ``base`` [m].
        max_reach: Outer radius [m]; None for no outer limit.
        base: Arm base [m], shape (3,); the origin when None.

    Returns:
        Boolean, shape (nx, ny, nz), True where blocked.
    """
    base = np.zeros(3) if base is None else _as_point(base, "base")
    chord = 0.75 * grid.resolution**2
    blocked = np.zeros(grid.shape, dtype=bool)
    for obstacle in obstacles:
        keep_out = math.sqrt((obstacle.radius + clearance) ** 2 + chord)
        blocked |= _axis_distance(grid, obstacle) < keep_out
    if min_reach > 0 or max_reach is not None:
        distance = _base_distance(grid, base)
        if min_reach > 0:
            blocked |= distance < math.sqrt(min_reach**2 + chord)
        if max_reach is not None:
            blocked |= distance > max_reach
    return blocked


def step_penalty_3d(
    grid: Grid3D, obstacles: Sequence[Obstacle], settings: PlannerSettings
) -> np.ndarray:
    """The per-cell penalty ``p = potential_weight * rho`` of the A* step cost, as
    :func:`fps_qp.planning.astar.step_penalty`: ``rho = (d0/d - 1)^2`` summed over the
    obstacles, capped at its value at ``d = h/2``. Shape (nx, ny, nz), finite, ``>= 0``."""
    d0 = settings.influence
    return capped_penalty(repulsive_field_3d(grid, obstacles, eta=d0**2, d0=d0), settings, grid.resolution)


@dataclass(frozen=True, eq=False)
class PlannedField3D:
    """The grid and the fields of Alg. 1 in 3-D, as the planner sees them.

    Every array has shape ``grid.shape == (nx, ny, nz)``, read-only.

    Attributes:
        grid: The grid.
        attractive: ``U_att``, Eq. (1) with ``k = 1``.
        repulsive: ``U_rep``, Eq. (3); ``+inf`` inside obstacles.
        potential: ``U = U_att + U_rep``.
        blocked: Cells the tip may not enter, before the start and goal are forgiven.
        passable: Not blocked, or forgiven around the start and the goal.
    """

    grid: Grid3D
    attractive: np.ndarray
    repulsive: np.ndarray
    potential: np.ndarray
    blocked: np.ndarray
    passable: np.ndarray


def plan_field_3d(
    start: np.ndarray,
    goal: np.ndarray,
    obstacles: Sequence[Obstacle],
    settings: PlannerSettings,
    base: np.ndarray | None = None,
) -> PlannedField3D:
    """Build the 3-D grid and the fields of Alg. 1 for a query, checking its endpoints.

    Args:
        start: Tip start [m], shape (3,).
        goal: Tip goal [m], shape (3,).
        obstacles: Spheres and vertical cylinders.
        settings: Planner settings.
        base: Arm base [m], shape (3,); the origin when None.

    Raises:
        NoPathFound: An endpoint lies off the workspace or inside an obstacle, or the goal
            lies outside the reach shell.
        ValueError: ``start``, ``goal`` or ``base`` is not a finite 3-vector.
    """
    start, goal = _as_point(start, "start"), _as_point(goal, "goal")
    base = np.zeros(3) if base is None else _as_point(base, "base")
    obstacles = tuple(obstacles)
    grid = make_grid_3d(settings, start, goal, base)
    _check_endpoints(grid, start, goal, obstacles, settings, base)
    u_att, u_rep, u = potential_field_3d(grid, goal, obstacles, settings)
    blocked = blocked_mask_3d(
        grid, obstacles, settings.clearance, settings.min_reach, settings.max_reach, base
    )
    passable = _passable_cells(grid, blocked, (start, goal), obstacles, settings, base)
    for array in (u_att, u_rep, u, blocked, passable):
        array.setflags(write=False)
    return PlannedField3D(grid, u_att, u_rep, u, blocked, passable)


def _as_point(value: np.ndarray, name: str) -> np.ndarray:
    point = np.asarray(value, dtype=float).reshape(-1)
    if point.shape != (3,) or not np.all(np.isfinite(point)):
        raise ValueError(f"{name} must be a finite 3-vector [m], got {value!r}")
    return point


def _fmt(point: np.ndarray) -> str:
    return "(" + ", ".join(f"{v:.4f}" for v in point) + ") m"


def _obstacle_text(k: int, obstacle: Obstacle) -> str:
    c = ", ".join(f"{v:.4f}" for v in obstacle.center)
    kind = "sphere" if obstacle.is_sphere else "vertical cylinder with axis at"
    return f"obstacle {k} ({kind} ({c}) m, radius {obstacle.radius:.4f} m)"


def _check_endpoints(
    grid: Grid3D,
    start: np.ndarray,
    goal: np.ndarray,
    obstacles: Sequence[Obstacle],
    settings: PlannerSettings,
    base: np.ndarray,
) -> None:
    for name, point in (("start", start), ("goal", goal)):
        where = f"the {name} {_fmt(point)}"
        if not grid.contains(point):
            raise NoPathFound(
                f"{where} lies outside the planner workspace x in [{grid.x[0]:.4f}, "
                f"{grid.x[-1]:.4f}] m, y in [{grid.y[0]:.4f}, {grid.y[-1]:.4f}] m, "
                f"z in [{grid.z[0]:.4f}, {grid.z[-1]:.4f}] m"
            )
        for k, obstacle in enumerate(obstacles):
            if obstacle.clearance(point[None, :])[0] <= 0:
                raise NoPathFound(f"{where} lies inside {_obstacle_text(k, obstacle)}")
    reach = float(np.linalg.norm(goal - base))
    outer = settings.max_reach
    if reach < settings.min_reach or (outer is not None and reach > outer):
        outer_text = "inf" if outer is None else f"{outer:.4f}"
        raise NoPathFound(
            f"the goal {_fmt(goal)} lies {reach:.4f} m from the base {_fmt(base)}, outside "
            f"the arm's reach shell [{settings.min_reach:.4f}, {outer_text}] m"
        )


def _passable_cells(
    grid: Grid3D,
    blocked: np.ndarray,
    ends: tuple[np.ndarray, np.ndarray],
    obstacles: Sequence[Obstacle],
    settings: PlannerSettings,
    base: np.ndarray,
) -> np.ndarray:
    """Not blocked, plus the forgiven cells around the start and the goal (module docstring)."""
    passable = ~blocked
    near_ends = [
        p for p in ends if any(o.clearance(p[None, :])[0] < settings.clearance for o in obstacles)
    ]
    if near_ends:
        inside = blocked_mask_3d(grid, obstacles, 0.0, settings.min_reach, settings.max_reach, base)
        only_clearance = blocked & ~inside
        radius = settings.clearance + 2.0 * grid.resolution
        for point in near_ends:
            passable |= only_clearance & (_base_distance(grid, point) <= radius)
    for point in ends:
        passable[grid.cell_of(point)] = True
    return passable


# -- A* --------------------------------------------------------------------------------------


def _astar_kernel(  # type: ignore[no-untyped-def]
    is_open, half_p, offsets, lengths, start, goal, stride_i, stride_j, h
):
    """A* over the flat padded grid (blocked border: no bounds checks). Returns the parent
    array (-1: none) and whether the goal was reached. The heuristic is the 26-connected
    grid distance ``h (a + (sqrt2 - 1) b + (sqrt3 - sqrt2) c)``, ``a >= b >= c`` the index
    differences, which never exceeds the cost to go (every step costs at least its length)."""
    n = is_open.size
    cost = np.full(n, np.inf)
    parent = np.full(n, -1, dtype=np.int64)
    done = np.zeros(n, dtype=np.bool_)
    c2 = math.sqrt(2.0) - 1.0
    c3 = math.sqrt(3.0) - math.sqrt(2.0)
    gi = goal // stride_i
    gj = (goal % stride_i) // stride_j
    gk = goal % stride_j
    cost[start] = 0.0
    heap = [(0.0, start)]
    while len(heap) > 0:
        item = heapq.heappop(heap)
        node = item[1]
        if done[node]:
            continue
        if node == goal:
            return parent, True
        done[node] = True
        base_cost = cost[node]
        p_node = half_p[node]
        for m in range(offsets.size):
            nxt = node + offsets[m]
            if not is_open[nxt] or done[nxt]:
                continue
            new_cost = base_cost + lengths[m] * (1.0 + p_node + half_p[nxt])
            if new_cost < cost[nxt]:
                cost[nxt] = new_cost
                parent[nxt] = node
                a = abs(nxt // stride_i - gi)
                b = abs((nxt % stride_i) // stride_j - gj)
                c = abs(nxt % stride_j - gk)
                hi = max(a, b, c)
                lo = min(a, b, c)
                mid = a + b + c - hi - lo
                heuristic = h * (hi + c2 * mid + c3 * lo)
                heapq.heappush(heap, (new_cost + heuristic, nxt))
    return parent, False


_jit = _numba_jit()
_astar_compiled = None if _jit is None else _jit(_astar_kernel)
#: True when :func:`astar_path_3d` uses the compiled (numba) A* by default.
COMPILED = _astar_compiled is not None


def astar_path_3d(
    grid: Grid3D,
    passable: np.ndarray,
    penalty: np.ndarray,
    start_cell: tuple[int, int, int],
    goal_cell: tuple[int, int, int],
    backend: str | None = None,
) -> list[tuple[int, int, int]]:
    """Cheapest 26-connected path over the passable cells.

    Step cost ``L * (1 + (p_a + p_b) / 2)`` with ``L`` the step length (``h``, ``h sqrt 2``
    or ``h sqrt 3``) [m]. A flood fill (``scipy.ndimage.label``, 26-connectivity) first
    checks that the start and the goal share a free region.

    Args:
        grid: The grid.
        passable: Boolean, shape ``grid.shape``.
        penalty: Per-cell penalty ``p >= 0`` (:func:`step_penalty_3d`), shape ``grid.shape``.
        start_cell: Index ``(i, j, k)`` of the start cell.
        goal_cell: Index ``(i, j, k)`` of the goal cell.
        backend: ``"numba"`` (compiled A*), ``"scipy"`` (``csgraph.dijkstra``) or None
            (numba when available).

    Returns:
        The cells of the path, from ``start_cell`` to ``goal_cell`` inclusive.

    Raises:
        NoPathFound: The start or the goal cell is blocked, or no passable path joins them.
        ValueError: Unknown backend, or ``"numba"`` asked for without numba.
    """
    if backend is None:
        backend = "numba" if COMPILED else "scipy"
    if backend not in ("numba", "scipy"):
        raise ValueError(f"unknown A* backend {backend!r}; valid: numba, scipy")
    if backend == "numba" and not COMPILED:
        raise ValueError("the numba A* backend needs numba (installed, FPS_QP_NUMBA not 0)")
    start_cell = tuple(int(v) for v in start_cell)  # type: ignore[assignment]
    goal_cell = tuple(int(v) for v in goal_cell)  # type: ignore[assignment]
    for name, cell in (("start", start_cell), ("goal", goal_cell)):
        if not passable[cell]:
            raise NoPathFound(f"the {name} cell at {_fmt(grid.point_of(*cell))} is blocked")
    if start_cell == goal_cell:
        return [start_cell]
    labels, _ = ndimage.label(passable, structure=np.ones((3, 3, 3), dtype=bool))
    region = labels[start_cell]
    if region != labels[goal_cell]:
        goal_region = int(np.count_nonzero(labels == labels[goal_cell]))
        raise NoPathFound(
            f"no collision-free path from the start cell {_fmt(grid.point_of(*start_cell))} "
            f"to the goal cell {_fmt(grid.point_of(*goal_cell))}: they lie in disconnected "
            f"free regions of the 3-D grid (the goal's has {goal_region} cells of "
            f"{grid.resolution} m); the obstacles grown by the clearance, the reach shell or "
            "the workspace border wall them apart"
        )

    nx, ny, nz = grid.shape
    stride_j = nz + 2
    stride_i = (ny + 2) * stride_j
    open_cells = np.zeros((nx + 2, ny + 2, nz + 2), dtype=bool)
    open_cells[1:-1, 1:-1, 1:-1] = labels == region  # only the start's region is searched
    half_penalty = np.zeros((nx + 2, ny + 2, nz + 2))
    half_penalty[1:-1, 1:-1, 1:-1] = 0.5 * penalty
    d = np.array(NEIGHBOURS_3D, dtype=np.int64)
    offsets = d[:, 0] * stride_i + d[:, 1] * stride_j + d[:, 2]
    lengths = grid.resolution * np.sqrt(np.sum(d * d, axis=1).astype(float))
    start = (start_cell[0] + 1) * stride_i + (start_cell[1] + 1) * stride_j + start_cell[2] + 1
    goal = (goal_cell[0] + 1) * stride_i + (goal_cell[1] + 1) * stride_j + goal_cell[2] + 1
    is_open, half_p = open_cells.ravel(), half_penalty.ravel()
    if backend == "numba":
        parent, reached = _astar_compiled(  # type: ignore[misc]
            is_open, half_p, offsets, lengths, np.int64(start), np.int64(goal),
            np.int64(stride_i), np.int64(stride_j), float(grid.resolution),
        )
        if not reached:  # unreachable after the flood fill
            raise NoPathFound("A* exhausted the free cells without reaching the goal")
        chain = _walk_parents(parent, start, goal)
    else:
        chain = _dijkstra_scipy(is_open, half_p, offsets, lengths, start, goal)
    i, rest = np.divmod(chain, stride_i)
    j, k = np.divmod(rest, stride_j)
    return [(int(a) - 1, int(b) - 1, int(c) - 1) for a, b, c in zip(i, j, k)]


def _walk_parents(parent: np.ndarray, start: int, goal: int) -> np.ndarray:
    chain = [goal]
    node = goal
    while node != start:
        node = int(parent[node])
        if node < 0:  # pragma: no cover - a broken parent chain is a bug
            raise NoPathFound("A* lost the path back to the start")
        chain.append(node)
    return np.array(chain[::-1], dtype=np.int64)


def _dijkstra_scipy(
    is_open: np.ndarray,
    half_p: np.ndarray,
    offsets: np.ndarray,
    lengths: np.ndarray,
    start: int,
    goal: int,
) -> np.ndarray:
    """Cheapest path over the open cells of the flat padded grid by
    :func:`scipy.sparse.csgraph.dijkstra` (undirected, 13 half-offsets), as flat indices."""
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import dijkstra

    cells = np.flatnonzero(is_open)
    index = np.full(is_open.size, -1, dtype=np.int64)
    index[cells] = np.arange(cells.size)
    rows, cols, weights = [], [], []
    for off, length in zip(offsets, lengths):
        if off <= 0:  # each undirected edge once
            continue
        ends = cells + off
        ok = is_open[ends]
        a, b = cells[ok], ends[ok]
        rows.append(index[a].astype(np.int32))
        cols.append(index[b].astype(np.int32))
        weights.append(length * (1.0 + half_p[a] + half_p[b]))
    n = cells.size
    graph = csr_matrix(
        (np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n)
    )
    source, target = int(index[start]), int(index[goal])
    _, predecessors = dijkstra(graph, directed=False, indices=source, return_predecessors=True)
    chain = [target]
    node = target
    while node != source:
        node = int(predecessors[node])
        if node < 0:  # unreachable after the flood fill
            raise NoPathFound("Dijkstra exhausted the free cells without reaching the goal")
        chain.append(node)
    return cells[np.array(chain[::-1], dtype=np.int64)]


# -- descent ---------------------------------------------------------------------------------


def greedy_descent_3d(
    grid: Grid3D,
    potential: np.ndarray,
    start_cell: tuple[int, int, int],
    goal_cell: tuple[int, int, int],
) -> list[tuple[int, int, int]]:
    """Alg. 2 in 3-D: step to the 26-neighbour of lowest ``potential`` until the goal cell.

    Every step goes strictly downhill, so the walk ends at the goal or where no neighbour is
    lower (a local minimum or a plateau of ``U``).

    Args:
        grid: The grid (for the coordinates in error messages).
        potential: ``U``, shape ``grid.shape``, ``+inf`` on the cells the tip may not enter.
        start_cell: Index ``(i, j, k)`` of the start cell.
        goal_cell: Index ``(i, j, k)`` of the goal cell.

    Returns:
        The visited cells, from ``start_cell`` to ``goal_cell`` inclusive.

    Raises:
        PlannerStalled: No neighbour is lower than the current cell.
    """
    nx, ny, nz = potential.shape
    padded = np.full((nx + 2, ny + 2, nz + 2), np.inf)
    padded[1:-1, 1:-1, 1:-1] = potential
    d = np.array(NEIGHBOURS_3D, dtype=np.intp)
    cell = tuple(int(v) for v in start_cell)
    goal = tuple(int(v) for v in goal_cell)
    path = [cell]
    while cell != goal:
        i, j, k = cell
        here = padded[i + 1, j + 1, k + 1]
        values = padded[i + 1 + d[:, 0], j + 1 + d[:, 1], k + 1 + d[:, 2]]
        m = int(np.argmin(values))
        if not values[m] < here:
            x = grid.point_of(*cell)
            g = grid.point_of(*goal)
            raise PlannerStalled(
                f"greedy descent (Alg. 2, 3-D) stalled at {_fmt(x)} after {len(path) - 1} "
                f"steps, {np.linalg.norm(g - x):.4f} m from the goal {_fmt(g)}: no "
                "26-neighbour has a lower potential (a local minimum of U, e.g. inside a "
                "concave group of obstacles); set planner.algorithm: astar for the complete "
                "planner"
            )
        cell = (i + int(d[m, 0]), j + int(d[m, 1]), k + int(d[m, 2]))
        path.append(cell)
    return path


# -- path post-processing --------------------------------------------------------------------


def path_length_3d(path: np.ndarray) -> float:
    """Arc length [m] of the polyline through ``path`` (r, 3)."""
    return path_length(path)


def resample_path_3d(path: np.ndarray, spacing: float) -> np.ndarray:
    """Waypoints at equal arc length along the polyline ``path`` (r, 3), at most ``spacing``
    [m] apart, first and last exactly kept, as :func:`fps_qp.planning.path.resample_path`
    (whose chords cut the polyline's corners by at most ``spacing / 2``).

    Returns:
        Shape (n + 1, 3); ``path[:1]`` when the path has zero length.
    """
    return resample_polyline(_as_path(path), spacing)


def subdivide_path_3d(path: np.ndarray, spacing: float) -> np.ndarray:
    """Split every segment of ``path`` (r, 3) into equal steps of at most ``spacing`` [m],
    keeping every vertex: the polyline, and so its clearance, stays the same. Repeated
    points are dropped."""
    path = _as_path(path)
    if not (math.isfinite(spacing) and spacing > 0):
        raise ValueError(f"spacing must be a finite number > 0, got {spacing!r}")
    steps = np.linalg.norm(np.diff(path, axis=0), axis=1)
    keep = np.concatenate([[True], steps > 0])
    path, steps = path[keep], steps[steps > 0]
    if path.shape[0] == 1:
        return path.copy()
    pieces = np.maximum(np.ceil(steps / spacing).astype(np.intp), 1)
    seg = np.repeat(np.arange(steps.size), pieces)
    first = np.concatenate([[0], np.cumsum(pieces)[:-1]])
    t = (np.arange(seg.size) - first[seg]) / pieces[seg]
    points = path[seg] + t[:, None] * (path[seg + 1] - path[seg])
    return np.vstack([points, path[-1:]])


def segment_clearance_3d(
    a: np.ndarray, b: np.ndarray, obstacles: Sequence[Obstacle]
) -> np.ndarray:
    """Clearance [m] of the segments ``a[j] -> b[j]`` from each obstacle surface (a sphere's
    in 3-D, a vertical cylinder's in x-y), shape (p, k); negative where a segment enters.

    Args:
        a: Segment starts [m], shape (p, 3) or (3,) (shared).
        b: Segment ends [m], shape (p, 3).
        obstacles: Spheres and vertical cylinders.
    """
    b = np.atleast_2d(np.asarray(b, dtype=float))
    a = np.broadcast_to(np.asarray(a, dtype=float), b.shape)
    out = np.empty((b.shape[0], len(obstacles)))
    for m, obstacle in enumerate(obstacles):
        dim = obstacle.center.size
        distance = _point_segment_distance(a[:, :dim], b[:, :dim], obstacle.center)
        out[:, m] = distance - obstacle.radius
    return out


def _point_segment_distance(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    seg = b - a
    len2 = np.maximum(np.sum(seg * seg, axis=1), 1e-300)
    t = np.clip(np.sum((c[None, :] - a) * seg, axis=1) / len2, 0.0, 1.0)
    distance: np.ndarray = np.linalg.norm(a + t[:, None] * seg - c[None, :], axis=1)
    return distance


def pull_taut_3d(
    path: np.ndarray,
    obstacles: Sequence[Obstacle],
    clearance: float,
    min_reach: float = 0.0,
    base: np.ndarray | None = None,
) -> np.ndarray:
    """Shortcut a grid path by line of sight in 3-D ("string pulling").

    From each kept waypoint, jump to the farthest later waypoint that a straight segment
    reaches while keeping ``clearance`` from every obstacle surface, or, where the replaced
    stretch of path was closer (near a forgiven start or goal), as far as that stretch from
    waypoint ``i + 1`` on; and ``min_reach`` from ``base`` (the outer reach ball is convex).

    Args:
        path: Collision-free waypoints [m], shape (r, 3).
        obstacles: Spheres and vertical cylinders.
        clearance: Least distance of a shortcut from every obstacle surface [m].
        min_reach: Inner radius of the reach shell [m].
        base: Arm base [m], shape (3,); the origin when None.

    Returns:
        The kept waypoints, first and last included, shape (r', 3).
    """
    path = _as_path(path)
    base = np.zeros(3) if base is None else _as_point(base, "base")
    obstacles = tuple(obstacles)
    last = path.shape[0] - 1
    if obstacles:
        point_clearance = np.column_stack([o.clearance(path) for o in obstacles]).min(axis=1)
    else:
        point_clearance = np.full(path.shape[0], np.inf)
    kept = [0]
    i = 0
    while i < last:
        ends = path[i + 1:]
        required = np.minimum(np.minimum.accumulate(point_clearance[i + 1:]), clearance)
        free = np.ones(ends.shape[0], dtype=bool)
        if obstacles:
            free &= segment_clearance_3d(path[i], ends, obstacles).min(axis=1) >= required - 1e-12
        if min_reach > 0:
            a = np.broadcast_to(path[i], ends.shape)
            free &= _point_segment_distance(a, ends, base) >= min_reach
        free[0] = True  # consecutive waypoints are joined: the grid path itself is free
        i = i + 1 + int(np.flatnonzero(free)[-1])
        kept.append(i)
    return path[kept]


def _as_path(path: np.ndarray) -> np.ndarray:
    path = np.asarray(path, dtype=float)
    if path.ndim != 2 or path.shape[1] != 3 or path.shape[0] < 1:
        raise ValueError(f"a 3-D path must have shape (r, 3) with r >= 1, got {path.shape}")
    return path


# -- entry point -----------------------------------------------------------------------------


def plan_path_3d(
    start: np.ndarray,
    goal: np.ndarray,
    obstacles: Sequence[Obstacle],
    settings: PlannerSettings,
    base: np.ndarray | None = None,
    backend: str | None = None,
) -> np.ndarray:
    """Plan the tip's 3-D path from ``start`` to ``goal`` around ``obstacles``.

    ``"astar"`` paths keep ``settings.clearance`` from every obstacle surface on every
    segment (see :func:`blocked_mask_3d`), except near a forgiven start or goal and on the
    first and last steps, which join the exact endpoints to cell centres (a cut of order
    ``h^2 / (r + clearance)``); the smoothing keeps that (:func:`pull_taut_3d`) and resamples
    by splitting segments, so the taut polyline is kept. ``waypoint_spacing`` resamples at
    equal arc length, whose chords may cut corners by up to ``waypoint_spacing / 2``.

    Args:
        start: Tip start [m], shape (3,).
        goal: Tip goal [m], shape (3,).
        obstacles: Spheres and vertical cylinders.
        settings: Planner settings; ``settings.algorithm`` picks the planner.
        base: Arm base [m], shape (3,); the origin when None.
        backend: A* backend, see :func:`astar_path_3d` (None: numba when available).

    Returns:
        Waypoints [m], shape (r, 3): first ``start``, last ``goal`` exactly, no repeated
        points (r == 1 only when start equals goal).

    Raises:
        PlannerStalled: ``"descent"`` stopped in a local minimum of the field.
        NoPathFound: No path on the grid, or an unusable endpoint (module docstring).
        ValueError: ``start``, ``goal`` or ``base`` is not a finite 3-vector.
    """
    start, goal = _as_point(start, "start"), _as_point(goal, "goal")
    base = np.zeros(3) if base is None else _as_point(base, "base")
    obstacles = tuple(obstacles)
    if settings.algorithm == "none":
        path = subdivide_path_3d(np.vstack([start, goal]), settings.resolution)
    else:
        planned = plan_field_3d(start, goal, obstacles, settings, base)
        grid = planned.grid
        start_cell, goal_cell = grid.cell_of(start), grid.cell_of(goal)
        if settings.algorithm == "descent":
            walkable = np.where(planned.passable, planned.potential, np.inf)
            cells = greedy_descent_3d(grid, walkable, start_cell, goal_cell)
        else:
            penalty = step_penalty_3d(grid, obstacles, settings)
            cells = astar_path_3d(grid, planned.passable, penalty, start_cell, goal_cell, backend)
        path = grid.points_of(np.array(cells))
        if path.shape[0] == 1:
            path = np.vstack([start, goal])
        path[0], path[-1] = start, goal
        moving = np.any(np.diff(path, axis=0) != 0, axis=1)
        path = path[np.concatenate([[True], moving])]
        if settings.algorithm == "astar" and settings.smoothing and path.shape[0] > 2:
            taut = pull_taut_3d(path, obstacles, settings.clearance, settings.min_reach, base)
            path = subdivide_path_3d(taut, settings.resolution)
    if settings.waypoint_spacing is not None:
        path = resample_path_3d(path, settings.waypoint_spacing)
    return path
