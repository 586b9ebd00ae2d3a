"""The complete planner: optimal against an independent Dijkstra, finds what descent misses,
keeps the clearance, knows when to give up; in 2-D and 3-D, on every backend."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import event, given
from hypothesis import settings as hyp_settings
from hypothesis import strategies as st

from fps_qp.compiled import COMPILED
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
from tests.planning.conftest import (
    BACKENDS,
    BOX,
    DIMENSIONS,
    check_path,
    cup_scene,
    obstacle_scene,
    reference_cost,
    sphere,
)


def cells_cost(cells: list, penalty: np.ndarray, h: float) -> float:
    """The step cost summed along ``cells``, checking that each step goes to a neighbour."""
    total = 0.0
    for u, v in zip(cells[:-1], cells[1:]):
        step = np.subtract(v, u)
        assert np.max(np.abs(step)) == 1, "not a neighbour step"
        total += h * math.sqrt(float(step @ step)) * (1 + 0.5 * (penalty[u] + penalty[v]))
    return total


@given(
    ndim=st.sampled_from(DIMENSIONS),
    backend=st.sampled_from(BACKENDS),
    seed=st.integers(0, 2**32 - 1),
    density=st.floats(0.0, 0.9),
    scale=st.sampled_from([0.0, 0.5, 3.0]),  # 0: pure length, many ties
)
@hyp_settings(max_examples=100, deadline=None)
def test_astar_cost_equals_dijkstra(ndim, backend, seed, density, scale) -> None:  # type: ignore[no-untyped-def]
    rng = np.random.default_rng(seed)
    shape = (14, 11) if ndim == 2 else (9, 8, 7)
    h = 0.01
    grid = Grid(tuple(h * np.arange(n) for n in shape), resolution=h)
    passable = rng.random(shape) > density
    penalty = rng.random(shape) * scale
    s = tuple(int(rng.integers(n)) for n in shape)
    g = tuple(int(rng.integers(n)) for n in shape)
    passable[s] = passable[g] = True
    want = reference_cost(passable, penalty, h, s, g)
    event("no path" if math.isinf(want) else "path")
    if math.isinf(want):
        with pytest.raises(NoPathFound, match="disconnected"):
            astar_path(grid, passable, penalty, s, g, backend=backend)
        return
    cells = astar_path(grid, passable, penalty, s, g, backend=backend)
    assert cells[0] == s and cells[-1] == g
    assert all(passable[c] for c in cells)
    assert cells_cost(cells, penalty, h) == pytest.approx(want, rel=1e-9)


@pytest.mark.parametrize("ndim", DIMENSIONS)
def test_random_grids_give_both_outcomes(ndim: int) -> None:
    """Guard for the test above: the same kind of grid is solvable at 35 % blocked cells and
    not at 80 % (95 % in 3-D, where 26 neighbours percolate through sparser cells)."""
    rng = np.random.default_rng(0)
    shape = (14, 11) if ndim == 2 else (9, 8, 7)
    ends = (0,) * ndim, tuple(n - 1 for n in shape)
    for density, solvable in ((0.35, True), (0.8 if ndim == 2 else 0.95, False)):
        passable = rng.random(shape) > density
        passable[ends[0]] = passable[ends[1]] = True
        cost = reference_cost(passable, np.zeros(shape), 0.01, *ends)
        assert math.isfinite(cost) == solvable


@pytest.mark.parametrize("ndim", DIMENSIONS)
def test_the_interpreted_kernel_is_the_compiled_one(ndim: int) -> None:
    """The fallback runs the same kernel: the same cells, not just the same cost."""
    if not COMPILED:
        pytest.skip("numba not available")
    q = obstacle_scene(ndim)
    field = plan_field(q.start, q.goal, q.obstacles, q.settings)
    penalty = step_penalty(field.grid, q.obstacles, q.settings)
    args = (field.grid, field.passable, penalty, field.grid.cell_of(q.start), field.grid.cell_of(q.goal))
    assert astar_path(*args, backend="compiled") == astar_path(*args, backend="interpreted")


@pytest.mark.parametrize("ndim", DIMENSIONS)
def test_astar_goes_around_the_cup_where_descent_stalls(ndim: int, min_segment_clearance) -> None:
    q = cup_scene(ndim)
    with pytest.raises(PlannerStalled):
        plan_path(q.start, q.goal, q.obstacles, dataclasses.replace(q.settings, algorithm="descent"))
    path = plan_path(q.start, q.goal, q.obstacles, q.settings)
    check_path(path, q.start, q.goal)
    assert min_segment_clearance(path, q.obstacles) >= q.settings.clearance - 1e-12
    # it has to leave the band of the cup (obstacles included) sideways
    low, high = (0.068, 0.212) if ndim == 2 else (0.075, 0.225)
    assert path[:, 1].max() > high or path[:, 1].min() < low or (
        ndim == 3 and (path[:, 2].max() > high or path[:, 2].min() < low))


@pytest.mark.parametrize("ndim", DIMENSIONS)
@pytest.mark.parametrize("smoothing", [True, False])
def test_astar_path_keeps_the_clearance_on_a_scene(ndim: int, smoothing: bool, min_segment_clearance) -> None:
    q = obstacle_scene(ndim)
    settings = dataclasses.replace(q.settings, smoothing=smoothing)
    path = plan_path(q.start, q.goal, q.obstacles, settings)
    check_path(path, q.start, q.goal)
    planned = plan_field(q.start, q.goal, q.obstacles, settings)
    for point in path:
        assert planned.passable[planned.grid.cell_of(point)]
    assert min_segment_clearance(path, q.obstacles) >= settings.clearance - 1e-12
    h = settings.resolution
    longest = h if smoothing else h * math.sqrt(ndim)
    assert np.all(np.linalg.norm(np.diff(path, axis=0), axis=1) <= longest + 1e-12)
    if ndim == 2:
        assert np.all(np.linalg.norm(path, axis=1) <= 0.335 + 1e-12)


@pytest.mark.parametrize("ndim", DIMENSIONS)
def test_astar_raises_no_path_when_the_goal_is_enclosed(ndim: int) -> None:
    if ndim == 2:
        goal, start, settings = np.array([0.05, 0.15]), np.array([0.3, 0.0]), PlannerSettings(max_reach=0.335)
        ring = [Obstacle(goal + 0.05 * np.array([math.cos(a), math.sin(a)]), 0.012)
                for a in np.linspace(0, 2 * math.pi, 16, endpoint=False)]
    else:
        goal, start, settings = np.full(3, 0.15), np.full(3, 0.02), BOX
        k = np.arange(120) + 0.5
        polar, azimuth = np.arccos(1 - 2 * k / 120), math.pi * (1 + 5**0.5) * k
        shell = goal + 0.08 * np.column_stack(
            [np.sin(polar) * np.cos(azimuth), np.sin(polar) * np.sin(azimuth), np.cos(polar)])
        ring = [sphere(*c, 0.025) for c in shell]
    with pytest.raises(NoPathFound, match="disconnected free regions") as caught:
        plan_path(start, goal, ring, settings)
    assert caught.value.reason_code == "no_path"


def test_a_wall_of_cylinders_stops_the_3d_planner_at_every_height() -> None:
    wall = [Obstacle((0.15, y), 0.03) for y in np.arange(0.0, 0.31, 0.04)]  # full height
    with pytest.raises(NoPathFound, match=r"\(0\.0500, 0\.1500, 0\.1500\) m"):
        plan_path(np.array([0.05, 0.15, 0.15]), np.array([0.25, 0.15, 0.15]), wall, BOX)


@pytest.mark.parametrize("ndim", DIMENSIONS)
def test_astar_refuses_a_blocked_end_cell(ndim: int) -> None:
    grid = Grid((0.01 * np.arange(4),) * ndim, resolution=0.01)
    passable = np.ones(grid.shape, dtype=bool)
    passable[(3,) * ndim] = False
    where = ", ".join(["0\\.0300"] * ndim)
    with pytest.raises(NoPathFound, match=rf"goal cell at \({where}\) m is blocked"):
        astar_path(grid, passable, np.zeros(grid.shape), (0,) * ndim, (3,) * ndim)


def grid_distance(cells: np.ndarray, h: float) -> float:
    """The shortest path [m] on an empty grid whose neighbours include every diagonal."""
    a = sorted(np.abs(cells).tolist(), reverse=True)
    return h * sum((math.sqrt(k + 1) - math.sqrt(k)) * v for k, v in enumerate(a))


@pytest.mark.parametrize("ndim", DIMENSIONS)
@pytest.mark.parametrize("weight", [0.0, 1.0])
def test_astar_on_an_empty_grid_is_optimal(ndim: int, weight: float) -> None:
    h = 0.002 if ndim == 2 else 0.01
    settings = PlannerSettings(workspace=(0.0, 0.2) * ndim if ndim == 2 else (0.0, 0.3) * 3,
                               resolution=h, potential_weight=weight, smoothing=False)
    goal = np.array([0.171, 0.093, 0.2])[:ndim]
    steps = np.array([79, 43] if ndim == 2 else [17, 9, 5])
    start = goal - h * steps  # on the grid: the grid is aligned on the goal
    path = plan_path(start, goal, [], settings)
    assert path_length(path) == pytest.approx(grid_distance(steps, h), rel=1e-9)
    off_grid = start + np.array([0.0007, -0.0004, 0.0002])[:ndim]
    path = plan_path(off_grid, goal, [], settings)
    assert abs(path_length(path) - grid_distance((goal - off_grid) / h, h)) <= h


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


@pytest.mark.parametrize("ndim", DIMENSIONS)
@pytest.mark.parametrize("radius", [0.012, 0.019, 0.031])
def test_a_path_hugging_an_obstacle_keeps_the_clearance_between_cells(
    ndim: int, radius: float, min_segment_clearance
) -> None:
    # With no potential cost the shortest path wraps tightly around the obstacle, in
    # diagonal steps whose chords cut toward it: the clearance must hold along them too.
    h = 0.002 if ndim == 2 else 0.005
    settings = PlannerSettings(workspace=(-0.1, 0.1) * ndim, resolution=h, potential_weight=0.0)
    obstacles = [Obstacle((0.0, 0.0), radius) if ndim == 2 else sphere(0.0, 0.0, 0.0, radius)]
    start = np.array([-0.07, 0.003, 0.002])[:ndim]
    goal = np.array([0.07, -0.001, -0.001])[:ndim]
    path = plan_path(start, goal, obstacles, settings)
    clearance = min_segment_clearance(path, obstacles)
    assert settings.clearance - 1e-12 <= clearance < settings.clearance + settings.resolution
