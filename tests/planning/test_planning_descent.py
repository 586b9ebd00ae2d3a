"""The paper's greedy descent (Alg. 2): reaches the goal in the open, stalls in a cup."""

from __future__ import annotations

import dataclasses
import re

import numpy as np
import pytest

from fps_qp.errors import PlannerStalled, PlanningError
from fps_qp.planning import Grid, PlannerSettings, greedy_descent, path_length, plan_field, plan_path
from tests.planning.conftest import BOX, DIMENSIONS, check_path, cup_scene, obstacle_scene
from tests.planning.test_planning_astar import grid_distance


@pytest.mark.parametrize("ndim", DIMENSIONS)
def test_descent_reaches_the_goal_in_the_open_on_a_shortest_grid_path(ndim: int) -> None:
    if ndim == 2:
        settings = PlannerSettings(algorithm="descent", max_reach=0.335)
        start, goal = np.array([0.3, -0.05]), np.array([-0.1, 0.2])
    else:
        settings = dataclasses.replace(BOX, algorithm="descent")
        start, goal = np.array([0.03, 0.05, 0.2]), np.array([0.25, 0.22, 0.1])
    path = plan_path(start, goal, [], settings)
    check_path(path, start, goal)
    h = settings.resolution
    steps = np.abs(np.diff(path[1:-1], axis=0)) / h
    assert np.all(np.isclose(steps, 0) | np.isclose(steps, 1))
    if ndim == 3:  # start and goal on cell centres: the walk is a shortest grid path
        assert path_length(path) == pytest.approx(grid_distance(np.rint((goal - start) / h), h), rel=1e-9)


@pytest.mark.parametrize("ndim", DIMENSIONS)
def test_descent_reaches_the_goal_past_obstacles(ndim: int) -> None:
    q = obstacle_scene(ndim)
    path = plan_path(q.start, q.goal, q.obstacles, dataclasses.replace(q.settings, algorithm="descent"))
    check_path(path, q.start, q.goal)


@pytest.mark.parametrize("ndim", DIMENSIONS)
def test_descent_walks_strictly_downhill_without_revisits(ndim: int) -> None:
    q = obstacle_scene(ndim)
    planned = plan_field(q.start, q.goal, q.obstacles, q.settings)
    grid = planned.grid
    walkable = np.where(planned.passable, planned.potential, np.inf)
    cells = greedy_descent(grid, walkable, grid.cell_of(q.start), grid.cell_of(q.goal))
    assert len(set(cells)) == len(cells)
    values = np.array([walkable[c] for c in cells])
    assert np.all(np.diff(values) < 0)
    assert all(planned.passable[c] for c in cells)
    # every step goes to the lowest neighbour
    for here, there in zip(cells[:-1], cells[1:]):
        around = walkable[tuple(slice(max(0, i - 1), i + 2) for i in here)]
        assert walkable[there] == around.min()


@pytest.mark.parametrize("ndim", DIMENSIONS)
def test_descent_stalls_in_the_cup_and_says_where(ndim: int) -> None:
    q = cup_scene(ndim)
    with pytest.raises(PlannerStalled) as caught:
        plan_path(q.start, q.goal, q.obstacles, dataclasses.replace(q.settings, algorithm="descent"))
    message = str(caught.value)
    assert "planner.algorithm: astar" in message
    assert caught.value.reason_code == "planner_stalled"
    assert isinstance(caught.value, PlanningError)
    number = r"([-\d.]+)"
    where = re.search(r"stalled at \(" + ", ".join([number] * ndim) + r"\) m", message)
    x, y, *z = map(float, where.groups())
    # inside the cup: in front of its bottom (x = 0.12 m), between its walls
    assert 0.12 < x < 0.18 and 0.08 < y < 0.20
    if ndim == 3:
        assert (y, z[0]) == (0.15, 0.15)


@pytest.mark.parametrize("ndim", DIMENSIONS)
def test_descent_stalls_on_a_plateau_instead_of_looping(ndim: int) -> None:
    grid = Grid((0.01 * np.arange(5),) * ndim, resolution=0.01)
    potential = np.ones(grid.shape)
    potential[(4,) * ndim] = 0.0
    potential[(0,) * ndim] = 2.0  # one step down, to the first lower neighbour of Alg. 2: (+1, 0...)
    where = ", ".join(["0\\.0100"] + ["0\\.0000"] * (ndim - 1))
    with pytest.raises(PlannerStalled, match=rf"stalled at \({where}\) m after 1 steps"):
        greedy_descent(grid, potential, (0,) * ndim, (4,) * ndim)


@pytest.mark.parametrize("ndim", DIMENSIONS)
@pytest.mark.parametrize("seed", range(10))
def test_descent_on_random_fields_never_revisits(ndim: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    shape = (15, 12) if ndim == 2 else (7, 6, 5)
    grid = Grid(tuple(0.01 * np.arange(n) for n in shape), resolution=0.01)
    potential = rng.random(grid.shape)
    potential[rng.random(grid.shape) < 0.2] = np.inf
    goal = np.unravel_index(np.argmin(potential), grid.shape)
    start = tuple(int(rng.integers(n)) for n in shape)
    try:
        cells = greedy_descent(grid, potential, start, goal)
    except PlannerStalled:
        return
    assert len(set(cells)) == len(cells)
    assert cells[0] == start and cells[-1] == goal
