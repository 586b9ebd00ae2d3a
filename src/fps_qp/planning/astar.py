"""The complete planner: A* on the grid of Alg. 1, with the repulsive field as a step cost.

Same grid and neighbours as the paper's descent (Alg. 2: 8 in the plane, 26 in 3-D), but a
best-first search instead of a greedy walk, so it finds a path whenever the free cells
connect the start to the goal, and the cheapest one under the step cost

    cost(a -> b) = L * (1 + (p_a + p_b) / 2),    p = potential_weight * rho,

with ``L`` the step length [m] (``h``, ``h sqrt 2`` or ``h sqrt 3``) and ``rho`` the
repulsive field of Eq. (3) normalised to 1 at half the influence distance. The heuristic
never exceeds the cost to go, so A* returns an optimal path: on a planar grid the euclidean
distance to the goal cell; from three axes on the grid distance of the 26-connected grid,
``h (a1 + (sqrt 2 - 1) a2 + (sqrt 3 - sqrt 2) a3)`` with ``a1 >= a2 >= a3`` the index
differences, which is tighter and about halves the A* time on the 10^6-cell benchmark
(``benchmarks/plan3d.py``). The heuristic also breaks the ties between equally cheap paths:
the planar one is the heuristic the published planar paths were planned with.

One kernel, :func:`_astar_kernel`, written as plain loops, compiled by numba when
:data:`fps_qp.compiled.COMPILED`, else run by Python: the same cells either way, so a planned
path does not depend on numba being installed. Interpreted, it takes about 0.1 s on the
case studies' and the Panda's grids, but up to ~10 s on a 10^6-cell grid with a long detour,
where ``backend="scipy"`` (:func:`scipy.sparse.csgraph.dijkstra` over the same graph: the
same cost, ties possibly broken otherwise) takes ~2.5 s.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Sequence

import numpy as np
from scipy import ndimage

from fps_qp.compiled import COMPILED, interpreted, jit
from fps_qp.errors import NoPathFound
from fps_qp.planning.budget import Deadline
from fps_qp.planning.field import repulsive_field
from fps_qp.planning.grid import Grid, format_point, neighbour_offsets
from fps_qp.planning.settings import PlannerSettings
from fps_qp.scene import Obstacle

__all__ = ["BACKENDS", "astar_path", "step_penalty"]

BACKENDS = ("compiled", "interpreted", "scipy")
"""Valid values of ``astar_path(backend=...)``."""


def step_penalty(
    grid: Grid, obstacles: Sequence[Obstacle], settings: PlannerSettings,
    deadline: Deadline | None = None,
) -> np.ndarray:
    """The per-cell penalty ``p = potential_weight * rho`` of the A* step cost.

    ``rho = (d0/d - 1)^2`` for ``d <= d0`` and 0 beyond, summed over the obstacles: Eq. (3)
    with ``eta = d0^2``, so that it is 1 at ``d = d0/2`` and does not depend on the
    descent's ``repulsive_gain``. It is capped at its value at ``d = h/2`` so that a start
    or goal cell on an obstacle's edge (see :func:`fps_qp.planning.plan_path`) costs a
    finite amount to leave.

    Args:
        grid: The grid.
        obstacles: Spheres and vertical cylinders.
        settings: ``influence`` (``d0`` [m]), ``potential_weight`` and ``resolution``.
        deadline: Checked before each obstacle (:mod:`~fps_qp.planning.budget`).

    Returns:
        Shape ``grid.shape``, finite and ``>= 0``.
    """
    d0 = settings.influence
    rho = repulsive_field(grid, obstacles, eta=d0**2, d0=d0, deadline=deadline)
    cap = max(2.0 * d0 / grid.resolution - 1.0, 0.0) ** 2
    penalty: np.ndarray = settings.potential_weight * np.minimum(rho, cap)
    return penalty


def astar_path(
    grid: Grid,
    passable: np.ndarray,
    penalty: np.ndarray,
    start_cell: tuple[int, ...],
    goal_cell: tuple[int, ...],
    backend: str | None = None,
) -> list[tuple[int, ...]]:
    """Cheapest path between two cells over the passable cells and their neighbours.

    A flood fill (``scipy.ndimage.label``, the same connectivity) first checks that the
    start and the goal share a free region, so an impossible query fails at once with a
    reason instead of after exhausting the grid.

    Args:
        grid: The grid.
        passable: Boolean, shape ``grid.shape``: the cells the tip may enter.
        penalty: Per-cell penalty ``p >= 0`` of the step cost, shape ``grid.shape``
            (:func:`step_penalty`).
        start_cell: Index of the start cell, d integers.
        goal_cell: Index of the goal cell.
        backend: ``"compiled"`` (the numba A*), ``"interpreted"`` (the same A* run by
            Python), ``"scipy"`` (``csgraph.dijkstra``) or None (compiled when numba is
            available, else interpreted).

    Returns:
        The cells of the path, from ``start_cell`` to ``goal_cell`` inclusive.

    Raises:
        NoPathFound: The start or the goal cell is not passable, or no passable path joins
            them.
        ValueError: Unknown backend, or ``"compiled"`` asked for without numba.
    """
    backend = _backend(backend)
    start_cell = tuple(int(v) for v in start_cell)
    goal_cell = tuple(int(v) for v in goal_cell)
    for name, cell in (("start", start_cell), ("goal", goal_cell)):
        if not passable[cell]:
            raise NoPathFound(f"the {name} cell at {format_point(grid.point_of(*cell))} is blocked")
    if start_cell == goal_cell:
        return [start_cell]
    labels, _ = ndimage.label(passable, structure=np.ones((3,) * grid.ndim, dtype=bool))
    if labels[start_cell] != labels[goal_cell]:
        goal_region = int(np.count_nonzero(labels == labels[goal_cell]))
        raise NoPathFound(
            f"no collision-free path from the start cell {format_point(grid.point_of(*start_cell))} "
            f"to the goal cell {format_point(grid.point_of(*goal_cell))}: they lie in "
            f"disconnected free regions of the grid (the goal's has {goal_region} cells of "
            f"{grid.resolution} m); the obstacles grown by the clearance, the reach annulus or "
            "shell or the workspace border wall them apart"
        )
    graph = _PaddedGraph(grid, labels == labels[start_cell], penalty)
    start, goal = graph.node(start_cell), graph.node(goal_cell)
    if backend == "scipy":
        chain = _dijkstra_scipy(graph, start, goal)
    else:
        kernel = _astar_kernel if backend == "compiled" else interpreted(_astar_kernel)
        parent, reached = kernel(graph.is_open, graph.half_penalty, graph.offsets, graph.lengths,
                                 np.int64(start), np.int64(goal), graph.strides[0], graph.strides[1],
                                 float(grid.resolution), grid.ndim > 2)
        if not reached:  # unreachable after the flood fill
            raise NoPathFound("A* exhausted the free cells without reaching the goal")
        chain = _walk_parents(parent, start, goal)
    return graph.cells(chain)


def _backend(backend: str | None) -> str:
    if backend is None:
        return "compiled" if COMPILED else "interpreted"
    if backend not in BACKENDS:
        raise ValueError(f"unknown A* backend {backend!r}; valid: {', '.join(BACKENDS)}")
    if backend == "compiled" and not COMPILED:
        raise ValueError("the compiled A* backend needs numba (installed, FPS_QP_NUMBA not 0)")
    return backend


class _PaddedGraph:
    """The grid as a flat array padded with one blocked cell on every side, so that a
    neighbour is ``node + offset`` with no bounds check; only the start's free region is
    open.

    Attributes:
        is_open: Flat boolean array of the padded grid.
        half_penalty: ``p / 2`` per padded cell (0 on the border).
        offsets: Flat index offset of each neighbour (:func:`neighbour_offsets` order).
        lengths: Step length [m] to each neighbour.
        strides: Flat stride of each axis of the padded grid.
        shape: Shape of the padded grid.
    """

    def __init__(self, grid: Grid, region: np.ndarray, penalty: np.ndarray) -> None:
        padded = tuple(n + 2 for n in grid.shape)
        self.shape = padded
        inner = (slice(1, -1),) * grid.ndim
        is_open = np.zeros(padded, dtype=bool)
        is_open[inner] = region
        half_penalty = np.zeros(padded)
        half_penalty[inner] = 0.5 * penalty
        self.is_open, self.half_penalty = is_open.ravel(), half_penalty.ravel()
        self.strides = np.array([math.prod(padded[a + 1:]) for a in range(grid.ndim)], dtype=np.int64)
        steps = np.array(neighbour_offsets(grid.ndim), dtype=np.int64)
        self.offsets = steps @ self.strides
        self.lengths = grid.resolution * np.sqrt(np.sum(steps * steps, axis=1).astype(float))

    def node(self, cell: tuple[int, ...]) -> int:
        """Flat padded index of a cell."""
        return int(sum((i + 1) * int(s) for i, s in zip(cell, self.strides)))

    def cells(self, chain: np.ndarray) -> list[tuple[int, ...]]:
        """Cell indices of the flat padded nodes ``chain``."""
        index = np.column_stack(np.unravel_index(np.asarray(chain), self.shape)) - 1
        return [tuple(int(v) for v in row) for row in index]


@jit
def _astar_kernel(  # type: ignore[no-untyped-def]
    is_open, half_p, offsets, lengths, start, goal, stride_i, stride_j, h, octile
):
    """A* over the flat padded grid (blocked border: no bounds checks). Returns the parent
    array (-1: none) and whether the goal was reached.

    A node unravels to ``(i, j, k) = (node // stride_i, rest // stride_j, rest % stride_j)``
    with ``rest = node % stride_i`` (the padded grid's first two strides): on a planar grid
    ``stride_j`` is 1 and ``k`` is 0. The
    heap holds ``(f, g, node)``: ties of ``f`` go to the lower cost so far, then to the lower
    index. ``octile`` picks the heuristic (module docstring)."""
    n = is_open.size
    cost = np.full(n, np.inf)
    parent = np.full(n, -1, dtype=np.int64)
    done = np.zeros(n, dtype=np.bool_)
    c2 = math.sqrt(2.0) - 1.0
    c3 = math.sqrt(3.0) - math.sqrt(2.0)
    gi = goal // stride_i
    gj = (goal % stride_i) // stride_j
    gk = (goal % stride_i) % stride_j
    cost[start] = 0.0
    heap = [(0.0, 0.0, start)]
    while len(heap) > 0:
        item = heapq.heappop(heap)
        node = item[2]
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
                rest = nxt % stride_i
                a = abs(nxt // stride_i - gi)
                b = abs(rest // stride_j - gj)
                c = abs(rest % stride_j - gk)
                if octile:
                    hi = max(a, b, c)
                    lo = min(a, b, c)
                    estimate = hi + c2 * (a + b + c - hi - lo) + c3 * lo
                else:
                    estimate = math.sqrt(float(a * a + b * b + c * c))
                heapq.heappush(heap, (new_cost + h * estimate, new_cost, nxt))
    return parent, False


def _walk_parents(parent: np.ndarray, start: int, goal: int) -> np.ndarray:
    chain = [goal]
    node = goal
    while node != start:
        node = int(parent[node])
        if node < 0:  # pragma: no cover - a broken parent chain is a bug
            raise NoPathFound("A* lost the path back to the start")
        chain.append(node)
    return np.array(chain[::-1], dtype=np.int64)


def _dijkstra_scipy(graph: _PaddedGraph, start: int, goal: int) -> np.ndarray:
    """Cheapest path over the open cells by :func:`scipy.sparse.csgraph.dijkstra`
    (undirected, each edge once), as flat padded indices."""
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import dijkstra

    cells = np.flatnonzero(graph.is_open)
    index = np.full(graph.is_open.size, -1, dtype=np.int64)
    index[cells] = np.arange(cells.size)
    rows, cols, weights = [], [], []
    for offset, length in zip(graph.offsets, graph.lengths):
        if offset <= 0:  # each undirected edge once
            continue
        ends = cells + offset
        ok = graph.is_open[ends]
        a, b = cells[ok], ends[ok]
        rows.append(index[a].astype(np.int32))
        cols.append(index[b].astype(np.int32))
        weights.append(length * (1.0 + graph.half_penalty[a] + graph.half_penalty[b]))
    n = cells.size
    matrix = csr_matrix((np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n))
    source, target = int(index[start]), int(index[goal])
    _, predecessors = dijkstra(matrix, directed=False, indices=source, return_predecessors=True)
    chain = [target]
    node = target
    while node != source:
        node = int(predecessors[node])
        if node < 0:  # unreachable after the flood fill
            raise NoPathFound("Dijkstra exhausted the free cells without reaching the goal")
        chain.append(node)
    return cells[np.array(chain[::-1], dtype=np.int64)]
