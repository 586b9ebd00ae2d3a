"""Properties over random scenes, in 2-D and 3-D: a found path keeps the clearance, a "no
path" is true (by an independent flood fill), an endpoint inside an obstacle is refused."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, event, given
from hypothesis import settings as hyp_settings
from hypothesis import strategies as st

from fps_qp.errors import NoPathFound, PlannerStalled
from fps_qp.planning import Grid, PlannerSettings, plan_field, plan_path
from fps_qp.scene import Obstacle
from tests.planning.conftest import check_path, connected, min_clearance, sphere

PLANAR = PlannerSettings(workspace=(0.0, 0.1, 0.0, 0.1), resolution=0.004, clearance=0.004, influence=0.012)
SPATIAL = PlannerSettings(resolution=0.015, workspace=(0.0, 0.3) * 3, clearance=0.01, influence=0.03)
SETTINGS = {2: PLANAR, 3: SPATIAL}


@st.composite
def scenes(draw: st.DrawFn, ndim: int) -> list[Obstacle]:
    """Random discs (2-D) or spheres and vertical cylinders (3-D); half the time a wall across
    the middle with a gap (0 to 40 % of the workspace wide), so that both outcomes, a path and
    no path, come up often."""
    span = 0.1 if ndim == 2 else 0.3
    coordinate = st.floats(0.0, span)
    radius = st.floats(0.04 * span, 0.2 * span)
    obstacles = [Obstacle(c, r) for c, r in draw(st.lists(st.tuples(st.tuples(coordinate, coordinate), radius),
                                                           max_size=12 if ndim == 2 else 3))]
    if ndim == 3:
        spheres = draw(st.lists(st.tuples(st.tuples(coordinate, coordinate, coordinate), radius), max_size=5))
        obstacles += [sphere(*c, r) for c, r in spheres]
    if draw(st.booleans()):
        x = draw(st.floats(0.45 * span, 0.55 * span))
        gap_low = draw(st.floats(0.0, span))
        gap_high = gap_low + draw(st.floats(0.0, 0.4 * span))
        obstacles += [Obstacle((x, y), 0.06 * span) for y in np.arange(0.0, 1.001 * span, 0.08 * span)
                      if not gap_low < y < gap_high]
    return obstacles


def free_cells(grid: Grid, obstacles: list[Obstacle], clearance: float) -> np.ndarray:
    """The cells the planner may use, by the definition in ``blocked_mask``'s docstring."""
    free = np.ones(grid.shape, dtype=bool)
    points = grid.points()
    for o in obstacles:
        axes = min(o.center.size, grid.ndim)
        keep_out = math.sqrt((o.radius + clearance) ** 2 + 0.25 * grid.ndim * grid.resolution**2)
        free &= np.linalg.norm(points[..., :axes] - o.center[:axes], axis=-1) >= keep_out
    return free


@pytest.mark.parametrize("ndim", [2, 3])
@hyp_settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                     HealthCheck.filter_too_much])
@given(data=st.data())
def test_paths_are_collision_free_and_no_path_is_true(ndim: int, data: st.DataObject) -> None:
    settings = SETTINGS[ndim]
    h, c = settings.resolution, settings.clearance
    obstacles = data.draw(scenes(ndim))
    algorithm = data.draw(st.sampled_from(["astar", "astar", "descent"]))
    # start in the first fifth of the workspace along x, goal in the last: across the wall
    span = settings.workspace[1]
    across = st.floats(0.05 * span, 0.95 * span)
    start = np.array([data.draw(st.floats(0.05 * span, 0.25 * span))] + [data.draw(across) for _ in range(ndim - 1)])
    goal = np.array([data.draw(st.floats(0.75 * span, 0.95 * span))] + [data.draw(across) for _ in range(ndim - 1)])
    obstacles = [o for o in obstacles if min(min_clearance(p[None, :], [o]) for p in (start, goal)) > c + 2 * h]
    settings = dataclasses.replace(settings, algorithm=algorithm)
    try:
        path = plan_path(start, goal, obstacles, settings)
    except PlannerStalled:
        event("descent stalled")
        return
    except NoPathFound:
        event(f"{algorithm}: no path")
        assert algorithm == "astar"
        grid = plan_field(start, goal, obstacles, settings).grid
        free = free_cells(grid, obstacles, c)
        assert not connected(free, grid.cell_of(start), grid.cell_of(goal))
        return
    event(f"{algorithm}: path found")
    check_path(path, start, goal)
    assert min_clearance(path, obstacles) >= c - 1e-12
    high = settings.workspace[1]
    assert np.all((path >= -h / 2) & (path <= high + h / 2))


@pytest.mark.parametrize("ndim", [2, 3])
@hyp_settings(max_examples=15, deadline=None)
@given(data=st.data())
def test_an_endpoint_inside_an_obstacle_is_refused(ndim: int, data: st.DataObject) -> None:
    settings = SETTINGS[ndim]
    obstacles = data.draw(scenes(ndim).filter(bool))
    span = settings.workspace[1]
    point = np.array(data.draw(st.tuples(*[st.floats(0.03 * span, 0.97 * span)] * ndim)))
    o = obstacles[0]
    inside = np.concatenate([o.center, point[o.center.size:]])[:ndim]
    inside[0] += 0.5 * o.radius
    h = settings.resolution
    assume(np.all((inside >= h) & (inside <= span - h)))
    with pytest.raises(NoPathFound, match="inside obstacle"):
        plan_path(point, inside, obstacles, settings)
    with pytest.raises(NoPathFound, match="inside obstacle"):
        plan_path(inside, point, obstacles, settings)
