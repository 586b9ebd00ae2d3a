"""The paper's greedy descent (Alg. 2): reaches the goal in the open, stalls in a cup."""

from __future__ import annotations

import dataclasses
import re

import numpy as np
import pytest

from fps_qp.errors import PlannerStalled, PlanningError
from fps_qp.planning import Grid, PlannerSettings, greedy_descent, plan_field, plan_path


def descent(settings: PlannerSettings) -> PlannerSettings:
    return dataclasses.replace(settings, algorithm="descent")


def test_descent_reaches_the_goal_in_the_open() -> None:
    settings = PlannerSettings(algorithm="descent", max_reach=0.335)
    start, goal = np.array([0.3, -0.05]), np.array([-0.1, 0.2])
    path = plan_path(start, goal, [], settings)
    np.testing.assert_array_equal(path[0], start)
    np.testing.assert_array_equal(path[-1], goal)
    steps = np.abs(np.diff(path[1:-1], axis=0)) / settings.resolution
    assert np.all(np.isclose(steps, 0) | np.isclose(steps, 1))


def test_descent_reaches_the_goal_past_an_obstacle(reference_scene) -> None:
    q = reference_scene
    path = plan_path(q.start, q.goal, q.obstacles, descent(q.settings))
    np.testing.assert_array_equal(path[-1], q.goal)


def test_descent_walks_strictly_downhill_without_revisits(reference_scene) -> None:
    q = reference_scene
    planned = plan_field(q.start, q.goal, q.obstacles, q.settings)
    grid = planned.grid
    walkable = np.where(planned.passable, planned.potential, np.inf)
    cells = greedy_descent(grid, walkable, grid.cell_of(q.start), grid.cell_of(q.goal))
    assert len(set(cells)) == len(cells)
    values = np.array([walkable[c] for c in cells])
    assert np.all(np.diff(values) < 0)
    assert all(planned.passable[c] for c in cells)


def test_descent_stalls_in_the_cup_and_says_where(u_scene) -> None:
    q = u_scene
    with pytest.raises(PlannerStalled) as caught:
        plan_path(q.start, q.goal, q.obstacles, descent(q.settings))
    message = str(caught.value)
    assert "planner.algorithm: astar" in message
    assert caught.value.reason_code == "planner_stalled"
    assert isinstance(caught.value, PlanningError)
    x, y = map(float, re.search(r"stalled at \(([-\d.]+), ([-\d.]+)\) m", message).groups())
    # inside the cup: in front of its back wall (x = 0.12 m), between its arms
    assert 0.12 < x < 0.18 and 0.08 < y < 0.20


def test_descent_stalls_on_a_plateau_instead_of_looping() -> None:
    grid = Grid(x=0.01 * np.arange(5), y=0.01 * np.arange(5), resolution=0.01)
    potential = np.ones((5, 5))
    potential[4, 4] = 0.0
    potential[0, 0] = 2.0  # one step down, to the first lower neighbour of Alg. 2: (+1, 0)
    with pytest.raises(PlannerStalled, match=r"stalled at \(0\.0100, 0\.0000\) m after 1 steps"):
        greedy_descent(grid, potential, (0, 0), (4, 4))


@pytest.mark.parametrize("seed", range(20))
def test_descent_on_random_fields_never_revisits(seed: int) -> None:
    rng = np.random.default_rng(seed)
    grid = Grid(x=0.01 * np.arange(15), y=0.01 * np.arange(12), resolution=0.01)
    potential = rng.random(grid.shape)
    potential[rng.random(grid.shape) < 0.2] = np.inf
    goal = np.unravel_index(np.argmin(potential), grid.shape)
    start = (int(rng.integers(15)), int(rng.integers(12)))
    try:
        cells = greedy_descent(grid, potential, start, goal)
    except PlannerStalled:
        return
    assert len(set(cells)) == len(cells)
    assert cells[0] == start and cells[-1] == goal
