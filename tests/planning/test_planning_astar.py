"""The complete planner: finds what descent misses, keeps the clearance, knows when to give up."""

from __future__ import annotations

import dataclasses
import math
from collections import deque

import numpy as np
import pytest
from hypothesis import HealthCheck, given
from hypothesis import settings as hyp_settings
from hypothesis import strategies as st
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from fps_qp.errors import NoPathFound, PlannerStalled
from fps_qp.planning import (
    Grid,
    PlannerSettings,
    astar_path,
    path_length,
    plan_field,
    plan_path,
    step_penalty,
)
from fps_qp.scene import Obstacle

SMALL = PlannerSettings(
    workspace=(0.0, 0.1, 0.0, 0.1), resolution=0.004, clearance=0.004, influence=0.012
)


def test_astar_goes_around_the_cup_where_descent_stalls(u_scene, min_segment_clearance) -> None:
    q = u_scene
    with pytest.raises(PlannerStalled):
        plan_path(
            q.start, q.goal, q.obstacles, PlannerSettings(algorithm="descent", max_reach=0.335)
        )
    path = plan_path(q.start, q.goal, q.obstacles, q.settings)
    np.testing.assert_array_equal(path[0], q.start)
    np.testing.assert_array_equal(path[-1], q.goal)
    assert min_segment_clearance(path, q.obstacles) >= q.settings.clearance - 1e-12
    # it has to leave the band of the cup (y in [0.068, 0.212] m, obstacles included)
    assert path[:, 1].max() > 0.212 + q.settings.clearance or path[:, 1].min() < 0.068


def test_astar_path_keeps_the_clearance_on_the_reference_scene(
    reference_scene, min_segment_clearance
) -> None:
    q = reference_scene
    path = plan_path(q.start, q.goal, q.obstacles, q.settings)
    planned = plan_field(q.start, q.goal, q.obstacles, q.settings)
    for point in path:
        assert planned.passable[planned.grid.cell_of(point)]
    assert min_segment_clearance(path, q.obstacles) >= q.settings.clearance - 1e-12
    assert np.all(np.linalg.norm(path, axis=1) <= 0.335 + 1e-12)


def test_astar_raises_no_path_when_the_goal_is_enclosed() -> None:
    goal = np.array([0.05, 0.15])
    ring = [
        Obstacle(goal + 0.05 * np.array([math.cos(a), math.sin(a)]), 0.012)
        for a in np.linspace(0, 2 * math.pi, 16, endpoint=False)
    ]
    with pytest.raises(NoPathFound, match="disconnected") as caught:
        plan_path(np.array([0.3, 0.0]), goal, ring, PlannerSettings(max_reach=0.335))
    assert caught.value.reason_code == "no_path"


def test_astar_refuses_a_blocked_end_cell() -> None:
    grid = Grid(x=0.01 * np.arange(4), y=0.01 * np.arange(4), resolution=0.01)
    passable = np.ones(grid.shape, dtype=bool)
    passable[3, 3] = False
    with pytest.raises(NoPathFound, match=r"goal cell at \(0\.0300, 0\.0300\) m is blocked"):
        astar_path(grid, passable, np.zeros(grid.shape), (0, 0), (3, 3))


def octile(a: np.ndarray, b: np.ndarray) -> float:
    dx, dy = np.abs(b - a)
    return float(max(dx, dy) - min(dx, dy) + math.sqrt(2) * min(dx, dy))


@pytest.mark.parametrize("weight", [0.0, 1.0])
def test_astar_on_an_empty_grid_is_octile_optimal(weight: float) -> None:
    settings = PlannerSettings(workspace=(0.0, 0.2, 0.0, 0.2), potential_weight=weight, smoothing=False)
    h = settings.resolution
    goal = np.array([0.171, 0.093])
    start = goal - h * np.array([79, 43])  # on the grid: the grid is aligned on the goal
    path = plan_path(start, goal, [], settings)
    assert path_length(path) == pytest.approx(h * (79 - 43 + 43 * math.sqrt(2)), rel=1e-9)
    off_grid = start + np.array([0.0007, -0.0004])
    path = plan_path(off_grid, goal, [], settings)
    assert abs(path_length(path) - octile(off_grid, goal)) <= h


def test_potential_weight_keeps_the_path_off_the_obstacle(min_segment_clearance) -> None:
    start, goal = np.array([-0.08, 0.0]), np.array([0.08, 0.0])
    obstacles = [Obstacle((0.0, 0.025), 0.012)]  # 13 mm off the straight line
    ws = (-0.1, 0.1, -0.1, 0.1)
    hugging = plan_path(start, goal, obstacles, PlannerSettings(workspace=ws, potential_weight=0))
    keeping_off = plan_path(start, goal, obstacles, PlannerSettings(workspace=ws))
    assert path_length(hugging) == pytest.approx(0.16)
    assert (
        min_segment_clearance(keeping_off, obstacles)
        > min_segment_clearance(hugging, obstacles) + 0.005
    )


@pytest.mark.parametrize("radius", [0.012, 0.019, 0.031])
def test_a_path_hugging_an_obstacle_keeps_the_clearance_between_cells(
    radius: float, min_segment_clearance
) -> None:
    # With no potential cost the shortest path wraps tightly around the obstacle, in
    # diagonal steps whose chords cut toward it: the clearance must hold along them too.
    settings = PlannerSettings(workspace=(-0.1, 0.1, -0.1, 0.1), potential_weight=0.0)
    obstacles = [Obstacle((0.0, 0.0), radius)]
    path = plan_path(np.array([-0.07, 0.003]), np.array([0.07, -0.001]), obstacles, settings)
    clearance = min_segment_clearance(path, obstacles)
    assert settings.clearance - 1e-12 <= clearance < settings.clearance + settings.resolution


# --- properties over random scenes -------------------------------------------------------

points = st.tuples(st.floats(0.005, 0.095), st.floats(0.005, 0.095))
left_points = st.tuples(st.floats(0.005, 0.025), st.floats(0.005, 0.095))
right_points = st.tuples(st.floats(0.075, 0.095), st.floats(0.005, 0.095))
discs = st.lists(
    st.tuples(st.floats(0.0, 0.1), st.floats(0.0, 0.1), st.floats(0.004, 0.025)), max_size=12
)


@st.composite
def obstacle_lists(draw: st.DrawFn) -> list[tuple[float, float, float]]:
    """Random discs, and half the time a wall across the middle of the workspace with a gap
    (0 to 40 mm wide) in it, so that both outcomes, a path and no path, come up often."""
    raw = draw(discs)
    if draw(st.booleans()):
        x = draw(st.floats(0.045, 0.055))
        gap_low = draw(st.floats(0.0, 0.1))
        gap_high = gap_low + draw(st.floats(0.0, 0.04))
        raw += [(x, y, 0.006) for y in np.arange(0.0, 0.1001, 0.008) if not gap_low < y < gap_high]
    return raw


def away_from(
    raw: list[tuple[float, float, float]], *ends: np.ndarray, margin: float
) -> list[Obstacle]:
    """The obstacles of ``raw`` whose surface lies farther than ``margin`` from every end."""
    return [
        Obstacle((x, y), r)
        for x, y, r in raw
        if all(np.hypot(x - e[0], y - e[1]) - r > margin for e in ends)
    ]


def free_cells(grid: Grid, obstacles: list[Obstacle], clearance: float) -> np.ndarray:
    """The cells the planner may use, by the definition in ``blocked_mask``'s docstring."""
    free = np.ones(grid.shape, dtype=bool)
    points = grid.points()
    for o in obstacles:
        keep_out = math.sqrt((o.radius + clearance) ** 2 + 0.5 * grid.resolution**2)
        free &= np.linalg.norm(points - o.center, axis=-1) >= keep_out
    return free


def connected(free: np.ndarray, a: tuple[int, int], b: tuple[int, int]) -> bool:
    """Breadth-first flood fill over 8-neighbours."""
    seen = {a}
    todo = deque([a])
    while todo:
        i, j = todo.popleft()
        if (i, j) == b:
            return True
        for di in (-1, 0, 1):
            for dj in (-1, 0, 1):
                n = (i + di, j + dj)
                if (
                    0 <= n[0] < free.shape[0]
                    and 0 <= n[1] < free.shape[1]
                    and free[n]
                    and n not in seen
                ):
                    seen.add(n)
                    todo.append(n)
    return False


@hyp_settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(start=left_points, goal=right_points, raw=obstacle_lists())
def test_astar_paths_are_collision_free_and_no_path_is_true(
    min_segment_clearance, start, goal, raw
) -> None:
    start, goal = np.array(start), np.array(goal)
    c, h = SMALL.clearance, SMALL.resolution
    obstacles = away_from(raw, start, goal, margin=c + 2 * h)
    try:
        path = plan_path(start, goal, obstacles, SMALL)
    except NoPathFound:
        grid = plan_field(start, goal, obstacles, SMALL).grid
        free = free_cells(grid, obstacles, c)
        assert not connected(free, grid.cell_of(start), grid.cell_of(goal))
        return
    assert path.dtype == float and path.shape[1] == 2
    np.testing.assert_array_equal(path[0], start)
    np.testing.assert_array_equal(path[-1], goal)
    assert np.all(np.any(np.diff(path, axis=0) != 0, axis=1))
    assert min_segment_clearance(path, obstacles) >= c - 1e-12
    assert np.all((path >= -h / 2) & (path <= 0.1 + h / 2))


def dijkstra_cost(passable: np.ndarray, penalty: np.ndarray, h: float, a, b) -> float:
    """Optimal cost of the A* step cost, by scipy's Dijkstra on the explicit grid graph."""
    nx, ny = passable.shape
    index = np.arange(nx * ny).reshape(nx, ny)
    rows, cols, weights = [], [], []
    for di, dj in ((1, 0), (0, 1), (1, 1), (1, -1)):
        here = (slice(0, nx - di), slice(max(0, -dj), ny - max(0, dj)))
        there = (slice(di, nx), slice(max(0, dj), ny + min(0, dj)))
        ok = passable[here] & passable[there]
        rows.append(index[here][ok])
        cols.append(index[there][ok])
        mean = 0.5 * (penalty[here][ok] + penalty[there][ok])
        weights.append(h * math.hypot(di, dj) * (1 + mean))
    graph = coo_matrix(
        (np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))),
        shape=(nx * ny, nx * ny),
    ).tocsr()
    return float(dijkstra(graph, directed=False, indices=index[a])[index[b]])


@hyp_settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(start=points, goal=points, raw=obstacle_lists(), weight=st.sampled_from([0.0, 0.5, 3.0]))
def test_astar_cost_equals_dijkstra(start, goal, raw, weight) -> None:
    start, goal = np.array(start), np.array(goal)
    obstacles = away_from(raw, start, goal, margin=0.0)
    settings = dataclasses.replace(SMALL, potential_weight=weight)
    planned = plan_field(start, goal, obstacles, settings)
    grid = planned.grid
    penalty = step_penalty(grid, obstacles, settings)
    a, b = grid.cell_of(start), grid.cell_of(goal)
    optimum = dijkstra_cost(planned.passable, penalty, grid.resolution, a, b)
    try:
        cells = astar_path(grid, planned.passable, penalty, a, b)
    except NoPathFound:
        assert optimum == math.inf
        return
    cost = 0.0
    for u, v in zip(cells[:-1], cells[1:], strict=True):
        step = math.hypot(v[0] - u[0], v[1] - u[1])
        assert step in (1.0, math.sqrt(2)) and planned.passable[v]
        cost += grid.resolution * step * (1 + 0.5 * (penalty[u] + penalty[v]))
    assert cost == pytest.approx(optimum, rel=1e-9)
