"""Scenes and independent path checks shared by the planning tests (2-D and 3-D)."""

from __future__ import annotations

import heapq
import itertools
import math
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import pytest

from fps_qp.compiled import COMPILED
from fps_qp.planning import PlannerSettings
from fps_qp.scene import Obstacle

REACH = 0.335  # the paper's arms: 5 x 67 mm = 20 x 16.75 mm
DIMENSIONS = [2, 3]
BACKENDS = ["interpreted", "scipy"] + (["compiled"] if COMPILED else [])

BOX = PlannerSettings(resolution=0.01, workspace=(0.0, 0.3) * 3, clearance=0.01, influence=0.03)
"""A 0.3 m cube at 1 cm for the 3-D scenes."""


@dataclass(frozen=True)
class Query:
    start: np.ndarray
    goal: np.ndarray
    obstacles: tuple[Obstacle, ...]
    settings: PlannerSettings


def sphere(x: float, y: float, z: float, r: float) -> Obstacle:
    return Obstacle((x, y, z), r, "sphere")


def _u_wall() -> tuple[Obstacle, ...]:
    """A cup of overlapping discs, open toward +x: its back wall at x = 0.12 m, y in
    [0.08, 0.20] m, its arms along y = 0.08 and y = 0.20 m out to x = 0.18 m."""
    back = [Obstacle((0.12, y), 0.012) for y in np.arange(0.08, 0.2001, 0.02)]
    arms = [Obstacle((x, y), 0.012) for x in (0.14, 0.16, 0.18) for y in (0.08, 0.20)]
    return tuple(back + arms)


def _sphere_cup() -> tuple[Obstacle, ...]:
    """A cup of spheres open toward +x, its bottom at x = 0.12 m around y = z = 0.15 m."""
    rows = np.arange(0.09, 0.211, 0.02)
    bottom = [sphere(0.12, y, z, 0.015) for y in rows for z in rows]
    rim = [sphere(x, y, z, 0.015) for x in (0.14, 0.16) for y in rows for z in rows
           if min(y, z) < 0.1 or max(y, z) > 0.2]
    return tuple(bottom + rim)


def cup_scene(ndim: int) -> Query:
    """Start in front of the cup's mouth, goal behind its bottom: the greedy descent (Alg. 2)
    walks into the cup and stalls; a complete planner goes around."""
    if ndim == 2:
        return Query(np.array([0.30, 0.14]), np.array([0.05, 0.14]), _u_wall(),
                     PlannerSettings(max_reach=REACH))
    return Query(np.array([0.27, 0.15, 0.15]), np.array([0.03, 0.15, 0.15]), _sphere_cup(), BOX)


def obstacle_scene(ndim: int) -> Query:
    """2-D: a stand-in for the case study (stretched 0.335 m arm, goal (0.002, 0.140) m, five
    obstacles of 12 mm between them); 3-D: three spheres across the cube's diagonal."""
    if ndim == 2:
        centres = [(0.25, 0.06), (0.18, 0.12), (0.12, 0.05), (0.08, 0.16), (0.20, 0.22)]
        return Query(np.array([REACH, 0.0]), np.array([0.002, 0.140]),
                     tuple(Obstacle(c, 0.012) for c in centres), PlannerSettings(max_reach=REACH))
    spheres = (sphere(0.15, 0.15, 0.15, 0.05), sphere(0.08, 0.2, 0.1, 0.03), sphere(0.22, 0.1, 0.2, 0.03))
    return Query(np.array([0.03, 0.03, 0.03]), np.array([0.27, 0.27, 0.27]), spheres, BOX)


@pytest.fixture(scope="session")
def u_scene() -> Query:
    return cup_scene(2)


@pytest.fixture(scope="session")
def reference_scene() -> Query:
    return obstacle_scene(2)


def pair_clearance(a: np.ndarray, b: np.ndarray, obstacles: Sequence[Obstacle]) -> np.ndarray:
    """Smallest distance [m] of each segment ``a[j] -> b[j]`` (shape (p, d)) to each obstacle
    surface, shape (p, k): the closest point of the segment, not just its ends; a cylinder
    (and anything on a planar path) in x-y only. Written apart from the planner's check."""
    out = np.empty((a.shape[0], len(obstacles)))
    for m, o in enumerate(obstacles):
        axes = min(o.center.size, a.shape[1])
        p, q, c = a[:, :axes], b[:, :axes], o.center[:axes]
        pq = q - p
        n2 = np.einsum("ij,ij->i", pq, pq)
        t = np.einsum("ij,ij->i", c - p, pq) / np.where(n2 > 0, n2, 1.0)
        closest = p + np.clip(t, 0.0, 1.0)[:, None] * pq
        out[:, m] = np.sqrt(np.sum((closest - c) ** 2, axis=1)) - o.radius
    return out


def segment_clearance(path: np.ndarray, obstacles: Sequence[Obstacle]) -> np.ndarray:
    """:func:`pair_clearance` of the segments of ``path`` (r, d), shape (r - 1, k)."""
    return pair_clearance(path[:-1], path[1:], obstacles)


def min_clearance(path: np.ndarray, obstacles: Sequence[Obstacle]) -> float:
    """The smallest clearance [m] anywhere along the polyline ``path`` (a point alone too)."""
    if not obstacles:
        return math.inf
    if path.shape[0] == 1:
        path = np.vstack([path, path])
    return float(segment_clearance(path, obstacles).min())


@pytest.fixture(scope="session")
def min_segment_clearance() -> Callable[[np.ndarray, Sequence[Obstacle]], float]:
    """``f(path, obstacles)``: the smallest clearance [m] anywhere along the path."""
    return min_clearance


def check_path(path: np.ndarray, start: np.ndarray, goal: np.ndarray) -> None:
    """The shape every planned path has: (r, d) floats, exact ends, no repeated waypoint."""
    assert path.dtype == np.float64 and path.ndim == 2 and path.shape[1] == start.size
    np.testing.assert_array_equal(path[0], start)
    np.testing.assert_array_equal(path[-1], goal)
    assert np.all(np.any(np.diff(path, axis=0) != 0, axis=1)), "repeated waypoint"


def all_offsets(ndim: int) -> list[tuple[int, ...]]:
    """Every neighbour offset of a cell, in no particular order."""
    return [o for o in itertools.product((-1, 0, 1), repeat=ndim) if any(o)]


def reference_cost(passable: np.ndarray, penalty: np.ndarray, h: float, s: tuple, g: tuple) -> float:
    """Optimal cost of the A* step cost by a plain Dijkstra over a dict of neighbours
    (independent of the planner's code); inf when the goal cannot be reached."""
    shape = passable.shape
    best = {s: 0.0}
    todo = [(0.0, s)]
    while todo:
        c, u = heapq.heappop(todo)
        if u == g:
            return c
        if c > best[u]:
            continue
        for du in all_offsets(len(shape)):
            v = tuple(a + b for a, b in zip(u, du))
            if not all(0 <= v[m] < shape[m] for m in range(len(shape))) or not passable[v]:
                continue
            nc = c + h * math.sqrt(sum(d * d for d in du)) * (1 + 0.5 * (penalty[u] + penalty[v]))
            if nc < best.get(v, math.inf):
                best[v] = nc
                heapq.heappush(todo, (nc, v))
    return math.inf


def connected(free: np.ndarray, a: tuple[int, ...], b: tuple[int, ...]) -> bool:
    """Breadth-first flood fill over every neighbour (8 in 2-D, 26 in 3-D)."""
    seen = {a}
    todo = deque([a])
    while todo:
        u = todo.popleft()
        if u == b:
            return True
        for du in all_offsets(free.ndim):
            v = tuple(x + d for x, d in zip(u, du))
            if all(0 <= v[m] < free.shape[m] for m in range(free.ndim)) and free[v] and v not in seen:
                seen.add(v)
                todo.append(v)
    return False
