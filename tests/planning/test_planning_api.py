"""plan_path and plan_field: exact ends, forgiving starts, clear refusals, settings checks."""

from __future__ import annotations

import numpy as np
import pytest

from fps_qp.errors import NoPathFound
from fps_qp.planning import PlannerSettings, blocked_mask, plan_field, plan_path
from fps_qp.scene import Obstacle

ALGORITHMS = ["astar", "descent"]


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_plan_path_starts_and_ends_exactly(reference_scene, algorithm: str) -> None:
    q = reference_scene
    settings = PlannerSettings(algorithm=algorithm, max_reach=0.335, smoothing=False)
    path = plan_path(q.start, q.goal, q.obstacles, settings)
    assert path.dtype == np.float64 and path.ndim == 2 and path.shape[1] == 2
    np.testing.assert_array_equal(path[0], q.start)
    np.testing.assert_array_equal(path[-1], q.goal)
    assert np.all(np.linalg.norm(np.diff(path, axis=0), axis=1) > 0)
    # the interior waypoints are the visited cells' centres, one 8-neighbour step apart
    steps = np.abs(np.diff(path[1:-1], axis=0)) / settings.resolution
    np.testing.assert_allclose(np.round(steps), steps, atol=1e-9)
    assert np.all(np.round(steps) <= 1)


def test_plan_path_with_start_equal_to_goal_or_in_the_goal_cell() -> None:
    settings = PlannerSettings(max_reach=0.335)
    goal = np.array([0.1, 0.1])
    np.testing.assert_array_equal(plan_path(goal, goal, [], settings), [goal])
    near = goal + 0.0004
    np.testing.assert_array_equal(plan_path(near, goal, [], settings), [near, goal])


def test_waypoint_spacing_resamples_the_path(reference_scene) -> None:
    q = reference_scene
    settings = PlannerSettings(max_reach=0.335, waypoint_spacing=0.01)
    path = plan_path(q.start, q.goal, q.obstacles, settings)
    np.testing.assert_array_equal(path[0], q.start)
    np.testing.assert_array_equal(path[-1], q.goal)
    assert np.all(np.linalg.norm(np.diff(path, axis=0), axis=1) <= 0.01 + 1e-12)
    assert path.shape[0] < 60


def test_a_stretched_arm_may_start_on_its_reach() -> None:
    settings = PlannerSettings(max_reach=0.335)
    start = np.array([0.335 * np.cos(0.1), 0.335 * np.sin(0.1)])
    goal = np.array([0.0, 0.2])
    planned = plan_field(start, goal, [], settings)
    start_cell = planned.grid.cell_of(start)
    assert np.linalg.norm(planned.grid.point_of(*start_cell)) > 0.335  # beyond the reach
    assert planned.blocked[start_cell] and planned.passable[start_cell]
    path = plan_path(start, goal, [], settings)
    np.testing.assert_array_equal(path[0], start)
    assert np.all(np.linalg.norm(path[1:], axis=1) <= 0.335)


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_a_start_within_the_clearance_is_forgiven(algorithm: str, min_segment_clearance) -> None:
    obstacle = Obstacle((0.2, 0.0), 0.012)
    start = np.array([0.2, 0.016])  # 4 mm off the surface, clearance is 10 mm
    goal = np.array([0.0, 0.2])
    settings = PlannerSettings(algorithm=algorithm, max_reach=0.335)
    planned = plan_field(start, goal, [obstacle], settings)
    assert planned.blocked[planned.grid.cell_of(start)]
    path = plan_path(start, goal, [obstacle], settings)
    np.testing.assert_array_equal(path[0], start)
    assert min_segment_clearance(path, [obstacle]) > 0.0  # never into the obstacle
    clearance = np.linalg.norm(path - obstacle.center, axis=1) - obstacle.radius
    leaves = int(np.argmax(clearance >= settings.clearance))
    assert 0 < leaves <= 8  # out of the clearance band within a few cells
    assert np.all(clearance[leaves:] >= settings.clearance)


def test_a_goal_within_the_clearance_is_reached(min_segment_clearance) -> None:
    obstacle = Obstacle((0.0, 0.2), 0.012)
    goal = np.array([0.0, 0.185])  # 3 mm off the surface
    path = plan_path(np.array([0.3, 0.0]), goal, [obstacle], PlannerSettings(max_reach=0.335))
    np.testing.assert_array_equal(path[-1], goal)
    assert min_segment_clearance(path, [obstacle]) > 0.0


@pytest.mark.parametrize("angle", np.linspace(0.0, 2 * np.pi, 8, endpoint=False))
def test_ends_just_outside_the_clearance_are_not_forgiven(angle: float, min_segment_clearance):
    # Only the end cells are let free: the path keeps the clearance, but for the first and
    # last steps, which join the exact ends to cell centres (of order h^2 / (r + c)).
    obstacle = Obstacle((0.0, 0.0), 0.012)
    settings = PlannerSettings(workspace=(-0.1, 0.1, -0.1, 0.1), potential_weight=0.0)
    direction = np.array([np.cos(angle), np.sin(angle)])
    start = 0.0221 * direction  # clearance 10.1 mm
    goal = 0.0221 * np.array([-direction[1], direction[0]])
    path = plan_path(start, goal, [obstacle], settings)
    h2 = settings.resolution**2
    assert min_segment_clearance(path, [obstacle]) >= settings.clearance - h2 / 0.022
    assert min_segment_clearance(path[1:-1], [obstacle]) >= settings.clearance - 1e-12


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_a_goal_inside_an_obstacle_is_refused(algorithm: str) -> None:
    obstacle = Obstacle((0.0, 0.14), 0.012)
    settings = PlannerSettings(algorithm=algorithm, max_reach=0.335)
    with pytest.raises(NoPathFound, match=r"goal \(0\.0050, 0\.1400\) m lies inside obstacle 0"):
        plan_path(np.array([0.335, 0.0]), np.array([0.005, 0.14]), [obstacle], settings)


def test_a_start_inside_an_obstacle_is_refused() -> None:
    obstacle = Obstacle((0.3, 0.0), 0.012)
    with pytest.raises(NoPathFound, match="start .* lies inside obstacle 0"):
        plan_path(np.array([0.31, 0.0]), np.array([0.0, 0.2]), [obstacle], PlannerSettings())


def test_unreachable_or_off_workspace_ends_are_refused() -> None:
    settings = PlannerSettings(max_reach=0.335, min_reach=0.05)
    with pytest.raises(NoPathFound, match="outside the arm's reach annulus"):
        plan_path(np.array([0.3, 0.0]), np.array([0.01, 0.02]), [], settings)
    with pytest.raises(NoPathFound, match="outside the arm's reach annulus"):
        plan_path(np.array([0.3, 0.0]), np.array([0.3, 0.2]), [], settings)
    boxed = PlannerSettings(workspace=(0.0, 0.1, 0.0, 0.1))
    with pytest.raises(NoPathFound, match="start .* outside the planner workspace"):
        plan_path(np.array([0.2, 0.05]), np.array([0.05, 0.05]), [], boxed)


def test_plan_field_gives_the_heat_map_arrays(reference_scene) -> None:
    q = reference_scene
    planned = plan_field(q.start, q.goal, q.obstacles, q.settings)
    shape = (planned.x.size, planned.y.size)
    for array in (planned.attractive, planned.repulsive, planned.potential, planned.blocked):
        assert array.shape == shape
        assert not array.flags.writeable
    np.testing.assert_array_equal(planned.potential, planned.attractive + planned.repulsive)
    np.testing.assert_array_equal(
        planned.blocked, blocked_mask(planned.grid, q.obstacles, 0.01, 0.0, 0.335)
    )
    # forgiven: only the start's cell, whose centre (0.336, 0) m lies beyond the reach
    assert np.count_nonzero(planned.passable & planned.blocked) == 1


def test_the_scene_influence_does_not_reach_the_planner(reference_scene) -> None:
    q = reference_scene
    near = PlannerSettings(max_reach=0.335, influence=0.03)
    far = PlannerSettings(max_reach=0.335, influence=0.06)
    assert not np.array_equal(
        plan_field(q.start, q.goal, q.obstacles, near).repulsive,
        plan_field(q.start, q.goal, q.obstacles, far).repulsive,
    )


@pytest.mark.parametrize(
    ("key", "value", "match"),
    [
        ("algorithm", "dijkstra", "valid: astar, descent"),
        ("resolution", 0.0, "resolution"),
        ("resolution", float("nan"), "resolution"),
        ("influence", -0.01, "influence"),
        ("repulsive_gain", -1.0, "repulsive_gain"),
        ("clearance", -0.001, "clearance"),
        ("potential_weight", -1.0, "potential_weight"),
        ("max_reach", 0.0, "max_reach"),
        ("waypoint_spacing", 0.0, "waypoint_spacing"),
        ("workspace", (0.0, 0.001, 0.0, 1.0), "at least one cell"),
    ],
)
def test_settings_reject_bad_values(key: str, value: object, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        PlannerSettings(**{key: value})


def test_settings_reject_an_empty_annulus() -> None:
    with pytest.raises(ValueError, match="must exceed min_reach"):
        PlannerSettings(max_reach=0.1, min_reach=0.2)


def test_bad_points_are_value_errors() -> None:
    with pytest.raises(ValueError, match="goal must be a finite 2-vector"):
        plan_path(np.zeros(2) + 0.1, np.array([np.nan, 0.0]), [], PlannerSettings())
    with pytest.raises(ValueError, match="start must be a finite 2-vector"):
        plan_path(np.zeros(3), np.array([0.1, 0.0]), [], PlannerSettings())


def test_smoothing_pulls_the_path_taut_without_coming_closer(reference_scene) -> None:
    from tests.planning.conftest import segment_clearance
    q = reference_scene
    grid_path = plan_path(q.start, q.goal, q.obstacles, PlannerSettings(max_reach=0.335, smoothing=False))
    taut = plan_path(q.start, q.goal, q.obstacles, PlannerSettings(max_reach=0.335))
    np.testing.assert_array_equal(taut[0], q.start)
    np.testing.assert_array_equal(taut[-1], q.goal)
    from fps_qp.planning import path_length
    assert path_length(taut) < path_length(grid_path)
    # Never closer to an obstacle than the grid path (beyond the exact endpoints' first steps).
    assert segment_clearance(taut, q.obstacles).min() >= segment_clearance(grid_path, q.obstacles).min() - 1e-6
    # Waypoints keep the grid's spacing.
    assert np.linalg.norm(np.diff(taut, axis=0), axis=1).max() <= 0.002 + 1e-12


def test_smoothed_path_leaves_a_stretched_start_off_the_axis() -> None:
    # From the stretched arm's tip the 8-connected path runs along -x (singular for the arm);
    # the taut one heads for the goal.
    start, goal = np.array([0.335, 0.0]), np.array([0.002, 0.14])
    grid_path = plan_path(start, goal, [], PlannerSettings(max_reach=0.335, smoothing=False))
    taut = plan_path(start, goal, [], PlannerSettings(max_reach=0.335))
    assert abs(grid_path[3, 1]) < 1e-12
    direction = (taut[3] - taut[0]) / np.linalg.norm(taut[3] - taut[0])
    expected = (goal - start) / np.linalg.norm(goal - start)
    assert direction @ expected > 0.999
