"""The planning grid: regular cell centres over a box of any dimension, centred on the arm.

One :class:`Grid` serves the planar task (axes x, y) and the 3-D task (x, y, z); every field
on it has shape ``grid.shape == (n_x, n_y[, n_z])``, indexed ``[i, j[, k]]`` for the cell at
``(grid.x[i], grid.y[j][, grid.z[k]])``, as the paper's ``F(q)[x, y]``. For an image with x
to the right, plot the transpose: ``pcolormesh(grid.x, grid.y, U.T)``. All lengths in metres.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from fps_qp.planning.settings import PlannerSettings

__all__ = ["AXIS_NAMES", "Grid", "as_point", "format_point", "grid_cell_count", "make_grid", "neighbour_offsets"]

AXIS_NAMES = ("x", "y", "z")
"""The task-space axes in grid order."""

_DIMENSIONS = (2, 3)


def as_point(value: np.ndarray, name: str, ndim: int | None = None) -> np.ndarray:
    """``value`` as a finite float vector [m] of ``ndim`` values (2 or 3 when None).

    Raises:
        ValueError: Not finite, or of the wrong length.
    """
    point = np.asarray(value, dtype=float).reshape(-1)
    sizes = _DIMENSIONS if ndim is None else (ndim,)
    if point.size not in sizes or not np.all(np.isfinite(point)):
        wanted = " or ".join(f"{n}" for n in sizes)
        like = "" if ndim is None else " like the start"
        raise ValueError(f"{name} must be a finite {wanted}-vector [m]{like}, got {value!r}")
    return point


def format_point(point: np.ndarray) -> str:
    """``"(x, y[, z]) m"`` with 4 decimals, for messages."""
    return "(" + ", ".join(f"{v:.4f}" for v in point) + ") m"


def neighbour_offsets(ndim: int) -> tuple[tuple[int, ...], ...]:
    """The ``3^d - 1`` neighbour offsets of a cell, in the order of Alg. 2 (ties go first).

    The cells sharing a face come first, then those sharing an edge, then the corners; within
    a group, the earlier axes first, then ``-1`` before ``+1``. In 2-D this is the paper's
    order: ``(-1, 0), (1, 0), (0, -1), (0, 1), (-1, -1), (-1, 1), (1, -1), (1, 1)``.
    """
    offsets = [o for o in itertools.product((-1, 0, 1), repeat=ndim) if any(o)]
    offsets.sort(key=lambda o: (sum(map(abs, o)), tuple(v == 0 for v in o), o))
    return tuple(offsets)


@dataclass(frozen=True, eq=False)
class Grid:
    """A regular grid of cell centres over a box.

    Attributes:
        axes: Cell-centre coordinates [m] along x, y (and z), each increasing by
            ``resolution``; read-only.
        resolution: Cell size ``h`` [m].
    """

    axes: tuple[np.ndarray, ...]
    resolution: float

    def __post_init__(self) -> None:
        axes = []
        for values in self.axes:
            values = np.array(values, dtype=float).reshape(-1)
            values.setflags(write=False)
            axes.append(values)
        if len(axes) not in _DIMENSIONS:
            raise ValueError(f"a planning grid has 2 or 3 axes, got {len(axes)}")
        object.__setattr__(self, "axes", tuple(axes))

    @property
    def ndim(self) -> int:
        """Number of axes ``d`` (2 or 3)."""
        return len(self.axes)

    @property
    def shape(self) -> tuple[int, ...]:
        """``(n_x, n_y[, n_z])``: the shape of every field on this grid."""
        return tuple(axis.size for axis in self.axes)

    @property
    def size(self) -> int:
        """Number of cells."""
        return math.prod(self.shape)

    @property
    def x(self) -> np.ndarray:
        """Cell-centre x coordinates [m], shape (n_x,)."""
        return self.axes[0]

    @property
    def y(self) -> np.ndarray:
        """Cell-centre y coordinates [m], shape (n_y,)."""
        return self.axes[1]

    @property
    def z(self) -> np.ndarray:
        """Cell-centre z coordinates [m], shape (n_z,) (3-D grids only)."""
        if self.ndim < 3:
            raise AttributeError("a planar grid has no z axis")
        return self.axes[2]

    def open_axes(self, count: int | None = None) -> tuple[np.ndarray, ...]:
        """The first ``count`` axes (all when None) shaped to broadcast over the grid [m]:
        ``(n_x, 1[, 1])``, ``(1, n_y[, 1])``, ... ."""
        count = self.ndim if count is None else count
        return tuple(
            axis.reshape([-1 if b == a else 1 for b in range(self.ndim)])
            for a, axis in enumerate(self.axes[:count])
        )

    def points(self) -> np.ndarray:
        """Every cell centre [m], shape ``grid.shape + (d,)``."""
        return np.stack(np.meshgrid(*self.axes, indexing="ij"), axis=-1)

    def contains(self, point: np.ndarray) -> bool:
        """Whether ``point`` [m] lies on the grid (within half a cell of a cell centre)."""
        point = as_point(point, "point", self.ndim)
        half = 0.5 * self.resolution + 1e-12  # a point on the outer cell face is on the grid
        return all(axis[0] - half <= v <= axis[-1] + half for axis, v in zip(self.axes, point))

    def cell_of(self, point: np.ndarray) -> tuple[int, ...]:
        """Index of the cell whose centre is nearest to ``point`` [m], shape (d,).

        Raises:
            ValueError: The point lies off the grid.
        """
        if not self.contains(point):
            raise ValueError(f"point {np.asarray(point).tolist()} m lies outside the grid")
        point = as_point(point, "point", self.ndim)
        index = []
        for axis, value in zip(self.axes, point):
            n = round((value - axis[0]) / self.resolution)
            index.append(min(max(int(n), 0), axis.size - 1))
        return tuple(index)

    def point_of(self, *cell: int) -> np.ndarray:
        """Centre [m] of the cell with index ``cell`` (d integers), shape (d,)."""
        return np.array([axis[i] for axis, i in zip(self.axes, cell, strict=True)])

    def points_of(self, cells: np.ndarray) -> np.ndarray:
        """Centres [m] of the cells ``cells`` (p, d) of indices, shape (p, d)."""
        cells = np.asarray(cells, dtype=np.intp).reshape(-1, self.ndim)
        return np.column_stack([axis[cells[:, a]] for a, axis in enumerate(self.axes)])


def _default_bounds(
    settings: PlannerSettings, start: np.ndarray, goal: np.ndarray, base: np.ndarray
) -> list[tuple[float, float]]:
    """The default workspace: the reach box ``base +/- (R + h)``, cropped in 3-D to the
    box around start and goal grown by ``max(0.25 R, 0.1 m)`` (see PlannerSettings)."""
    h = settings.resolution
    if settings.max_reach is not None:
        reach = float(settings.max_reach)
    else:
        reach = max(float(np.linalg.norm(start - base)), float(np.linalg.norm(goal - base)))
    if reach <= 0:
        raise ValueError("cannot size the default workspace: start and goal at the base")
    bounds = [(base[a] - reach - h, base[a] + reach + h) for a in range(base.size)]
    if base.size == 2:  # the whole reach square: ~1e5 cells, and the field figure shows it all
        return bounds
    margin = max(0.25 * reach, 0.1)
    cropped = []
    for a, (low, high) in enumerate(bounds):
        low = max(min(start[a], goal[a]) - margin, low)
        high = min(max(start[a], goal[a]) + margin, high)
        if high < low:  # start and goal both far off the reach box: one cell at the goal
            low = high = goal[a]
        cropped.append((low, high))
    return cropped


def _grid_axes(
    settings: PlannerSettings, start: np.ndarray, goal: np.ndarray, base: np.ndarray | None
) -> list[tuple[float, int]]:
    """``(first cell centre [m], cell count)`` along each axis (see :func:`make_grid`)."""
    start = as_point(start, "start")
    goal = as_point(goal, "goal", start.size)
    base = np.zeros(start.size) if base is None else as_point(base, "base", start.size)
    h = settings.resolution
    if settings.workspace is not None:
        if len(settings.workspace) != 2 * start.size:
            names = ", ".join(f"{n}min, {n}max" for n in AXIS_NAMES[:start.size])
            raise ValueError(
                f"a {start.size}-D planner workspace needs {2 * start.size} numbers ({names}) "
                f"[m], got {settings.workspace!r}"
            )
        values = [float(v) for v in settings.workspace]
        bounds = [(values[2 * a], values[2 * a + 1]) for a in range(start.size)]
    else:
        bounds = _default_bounds(settings, start, goal, base)
    axes = []
    for (low, high), anchor in zip(bounds, goal):
        # The slack keeps a bound that lies on the grid up to rounding.
        first = anchor - h * math.floor((anchor - low) / h + 1e-9)
        count = math.floor((high - first) / h + 1e-9) + 1
        if count < 1:
            raise ValueError(f"the workspace {bounds!r} m holds no grid cell")
        axes.append((first, count))
    return axes


def grid_cell_count(
    settings: PlannerSettings, start: np.ndarray, goal: np.ndarray, base: np.ndarray | None = None
) -> float:
    """The number of cells :func:`make_grid` would build, without allocating them.

    Args:
        settings: Planner settings (``resolution``, ``workspace``, ``max_reach``).
        start: Tip start [m], shape (d,) with d = 2 or 3.
        goal: Tip goal [m], shape (d,).
        base: Arm base [m], shape (d,); the origin when None.

    Raises:
        ValueError: ``settings.workspace`` has not ``2 d`` values (4 in 2-D, 6 in 3-D) or
            holds no cell, the default one cannot be sized, or a point is not a finite
            d-vector.
    """
    return float(math.prod(n for _, n in _grid_axes(settings, start, goal, base)))


def make_grid(
    settings: PlannerSettings, start: np.ndarray, goal: np.ndarray, base: np.ndarray | None = None
) -> Grid:
    """The grid over ``settings.workspace``, or over the default box around the arm's base.

    The grid is aligned on the goal: one cell centre is ``goal`` exactly, as on the paper's
    grid, where the goal's cell holds the minimum of the field (Fig. 3). Otherwise a goal on
    a cell boundary would leave two cells with the same lowest ``U_att``, and the descent
    (Alg. 2) could stop on the wrong one. Cell centres step by ``settings.resolution`` and
    lie inside the workspace. The default workspace (see
    :attr:`~fps_qp.planning.settings.PlannerSettings.workspace`) is centred on ``base`` and
    grown by one cell, so that the tip of the stretched arm lies on the grid.

    Args:
        settings: Planner settings (``resolution``, ``workspace``, ``max_reach``).
        start: Tip start [m], shape (d,) with d = 2 or 3; sizes the default workspace when
            ``max_reach`` is None.
        goal: Tip goal [m], shape (d,): a cell centre of the grid.
        base: Arm base [m], shape (d,); the origin when None.

    Raises:
        ValueError: As :func:`grid_cell_count`.
    """
    h = settings.resolution
    axes = [first + h * np.arange(n) for first, n in _grid_axes(settings, start, goal, base)]
    return Grid(axes=tuple(axes), resolution=h)
