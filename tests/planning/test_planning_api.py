"""plan_path and plan_field: exact ends, a base anywhere, forgiving starts, clear refusals,
settings checks; in 2-D and 3-D."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from fps_qp.errors import NoPathFound
from fps_qp.planning import PlannerSettings, blocked_mask, path_length, plan_field, plan_path
from fps_qp.scene import Obstacle
from tests.planning.conftest import BOX, DIMENSIONS, check_path, obstacle_scene, segment_clearance, sphere

ALGORITHMS = ["astar", "descent"]


@pytest.mark.parametrize("ndim", DIMENSIONS)
@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_plan_path_starts_and_ends_exactly(ndim: int, algorithm: str) -> None:
    q = obstacle_scene(ndim)
    settings = dataclasses.replace(q.settings, algorithm=algorithm, smoothing=False)
    path = plan_path(q.start, q.goal, q.obstacles, settings)
    check_path(path, q.start, q.goal)
    # the interior waypoints are the visited cells' centres, one neighbour step apart
    steps = np.abs(np.diff(path[1:-1], axis=0)) / settings.resolution
    np.testing.assert_allclose(np.round(steps), steps, atol=1e-9)
    assert np.all(np.round(steps) <= 1)


@pytest.mark.parametrize("ndim", DIMENSIONS)
@pytest.mark.parametrize("algorithm", ["astar", "descent", "none"])
def test_plan_path_with_start_equal_to_goal_or_in_the_goal_cell(ndim: int, algorithm: str) -> None:
    settings = PlannerSettings(algorithm=algorithm, max_reach=0.335)
    goal = np.full(ndim, 0.1)
    np.testing.assert_array_equal(plan_path(goal, goal, [], settings), [goal])
    if algorithm != "none":
        near = goal + 0.0004
        np.testing.assert_array_equal(plan_path(near, goal, [], settings), [near, goal])


def test_a_planar_arm_off_the_origin_plans_around_its_base() -> None:
    """The grid, the reach annulus and the goal's reach are centred on the base: the
    reference scene shifted by 0.5 m in x plans as it does at the origin."""
    q = obstacle_scene(2)
    base = np.array([0.5, 0.0])
    shifted = tuple(Obstacle(o.center + base, o.radius) for o in q.obstacles)
    start, goal = q.start + base, q.goal + base
    with pytest.raises(NoPathFound, match="start .* lies outside the planner workspace"):  # base at the origin
        plan_path(start, goal, shifted, q.settings)
    for algorithm in ALGORITHMS:
        settings = dataclasses.replace(q.settings, algorithm=algorithm)
        path = plan_path(start, goal, shifted, settings, base=base)
        check_path(path, start, goal)
        assert np.all(np.linalg.norm(path[1:] - base, axis=1) <= 0.335 + 1e-12)
        assert segment_clearance(path, shifted).min() >= settings.clearance - 1e-12
        at_origin = plan_path(q.start, q.goal, q.obstacles, settings)
        assert path_length(path) == pytest.approx(path_length(at_origin), abs=2 * settings.resolution)


def test_a_3d_path_stays_in_the_reach_shell_around_the_base() -> None:
    base = np.array([0.15, 0.15, 0.0])
    settings = dataclasses.replace(BOX, max_reach=0.28, min_reach=0.1)
    start, goal = np.array([0.02, 0.15, 0.05]), np.array([0.28, 0.15, 0.05])
    path = plan_path(start, goal, [], settings, base=base)
    check_path(path, start, goal)
    r = np.linalg.norm(path - base, axis=1)
    assert r.min() >= 0.1 - 1e-9 and r.max() <= 0.28 + 1e-9


@pytest.mark.parametrize("ndim", DIMENSIONS)
def test_waypoint_spacing_resamples_the_path(ndim: int) -> None:
    q = obstacle_scene(ndim)
    spacing = 0.01 if ndim == 2 else 0.025
    path = plan_path(q.start, q.goal, q.obstacles, dataclasses.replace(q.settings, waypoint_spacing=spacing))
    check_path(path, q.start, q.goal)
    assert np.all(np.linalg.norm(np.diff(path, axis=0), axis=1) <= spacing + 1e-12)
    assert path.shape[0] < (60 if ndim == 2 else 25)


@pytest.mark.parametrize("ndim", DIMENSIONS)
def test_none_is_the_straight_line(ndim: int) -> None:
    settings = PlannerSettings(algorithm="none", resolution=0.01)
    start, goal = np.array([0.01, 0.02, 0.03])[:ndim], np.array([0.29, 0.11, 0.2])[:ndim]
    path = plan_path(start, goal, [sphere(0.15, 0.07, 0.11, 0.05)], settings)  # not checked
    check_path(path, start, goal)
    direction = (goal - start) / np.linalg.norm(goal - start)
    off = (path - start) - ((path - start) @ direction)[:, None] * direction
    assert np.abs(off).max() < 1e-12
    steps = np.linalg.norm(np.diff(path, axis=0), axis=1)
    assert steps.max() <= 0.01 + 1e-12 and np.allclose(steps, steps[0])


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


def near_surface(ndim: int, gap: float) -> tuple[Obstacle, np.ndarray, np.ndarray, PlannerSettings]:
    """An obstacle, a start ``gap`` [m] off its surface, a goal in the open, settings."""
    if ndim == 2:
        return Obstacle((0.2, 0.0), 0.012), np.array([0.2, 0.012 + gap]), np.array([0.0, 0.2]), \
            PlannerSettings(max_reach=0.335)
    return sphere(0.15, 0.15, 0.15, 0.05), np.array([0.15, 0.15, 0.2 + gap]), np.full(3, 0.03), BOX


@pytest.mark.parametrize("ndim", DIMENSIONS)
@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_a_start_within_the_clearance_is_forgiven(ndim: int, algorithm: str, min_segment_clearance) -> None:
    obstacle, start, goal, settings = near_surface(ndim, 0.004)  # clearance is 10 mm
    settings = dataclasses.replace(settings, algorithm=algorithm)
    planned = plan_field(start, goal, [obstacle], settings)
    assert planned.blocked[planned.grid.cell_of(start)]
    path = plan_path(start, goal, [obstacle], settings)
    check_path(path, start, goal)
    assert min_segment_clearance(path, [obstacle]) > 0.0  # never into the obstacle
    clearance = obstacle.clearance(path)
    leaves = int(np.argmax(clearance >= settings.clearance))
    assert 0 < leaves <= 8  # out of the clearance band within a few cells
    assert np.all(clearance[leaves:] >= settings.clearance)


@pytest.mark.parametrize("ndim", DIMENSIONS)
def test_a_goal_within_the_clearance_is_reached(ndim: int, min_segment_clearance) -> None:
    obstacle, goal, start, settings = near_surface(ndim, 0.003)
    path = plan_path(start, goal, [obstacle], settings)
    check_path(path, start, goal)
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
    settings = PlannerSettings(algorithm=algorithm, max_reach=0.335)
    with pytest.raises(NoPathFound, match=r"goal \(0\.0050, 0\.1400\) m lies inside obstacle 0"):
        plan_path(np.array([0.335, 0.0]), np.array([0.005, 0.14]), [Obstacle((0.0, 0.14), 0.012)], settings)
    with pytest.raises(NoPathFound, match=r"the goal \(0\.1600, 0\.1500, 0\.1500\) m lies inside obstacle 0"):
        plan_path(np.full(3, 0.02), np.array([0.16, 0.15, 0.15]), [sphere(0.15, 0.15, 0.15, 0.05)],
                  dataclasses.replace(BOX, algorithm=algorithm))


def test_a_start_inside_an_obstacle_is_refused() -> None:
    obstacle = Obstacle((0.3, 0.0), 0.012)
    with pytest.raises(NoPathFound, match="start .* lies inside obstacle 0"):
        plan_path(np.array([0.31, 0.0]), np.array([0.0, 0.2]), [obstacle], PlannerSettings())
    with pytest.raises(NoPathFound, match="start .* lies inside obstacle 0 .vertical cylinder"):
        plan_path(np.array([0.31, 0.0, 0.7]), np.array([0.0, 0.2, 0.1]), [obstacle], PlannerSettings())


def test_unreachable_or_off_workspace_ends_are_refused() -> None:
    settings = PlannerSettings(max_reach=0.335, min_reach=0.05)
    with pytest.raises(NoPathFound, match="outside the arm's reach"):
        plan_path(np.array([0.3, 0.0]), np.array([0.01, 0.02]), [], settings)
    with pytest.raises(NoPathFound, match="outside the arm's reach"):
        plan_path(np.array([0.3, 0.0]), np.array([0.3, 0.2]), [], settings)
    boxed = PlannerSettings(workspace=(0.0, 0.1, 0.0, 0.1))
    with pytest.raises(NoPathFound, match="start .* outside the planner workspace"):
        plan_path(np.array([0.2, 0.05]), np.array([0.05, 0.05]), [], boxed)
    ok = np.full(3, 0.02)
    with pytest.raises(NoPathFound, match=r"start .* outside the planner workspace .*z in \["):
        plan_path(np.array([0.5, 0.1, 0.1]), ok, [], BOX)
    with pytest.raises(NoPathFound, match=r"lies 0\.4503 m from the base .* outside the arm's reach"):
        plan_path(ok, np.full(3, 0.28), [], dataclasses.replace(BOX, max_reach=0.3), base=np.full(3, 0.02))
    with pytest.raises(NoPathFound, match="outside the arm's reach"):
        plan_path(np.full(3, 0.2), ok, [], dataclasses.replace(BOX, min_reach=0.1))


def test_a_vertical_cylinder_blocks_in_xy_only() -> None:
    """A cylinder between start and goal: the path goes around it, not over it (the z range
    is plenty, and a sphere of the same radius would be flown over)."""
    cylinder = Obstacle((0.15, 0.15), 0.04)
    start, goal = np.array([0.05, 0.05, 0.15]), np.array([0.25, 0.25, 0.15])
    path = plan_path(start, goal, [cylinder], BOX)
    check_path(path, start, goal)
    xy = np.linalg.norm(path[:, :2] - cylinder.center, axis=1) - cylinder.radius
    assert xy.min() >= BOX.clearance - 1e-9
    assert segment_clearance(path, [cylinder]).min() >= BOX.clearance - 1e-9
    # a wide cylinder from the floor to the ceiling of the box: around, not over
    no_go = Obstacle((0.15, 0.15), 0.1)
    path = plan_path(np.array([0.02, 0.15, 0.28]), np.array([0.28, 0.15, 0.28]), [no_go], BOX)
    assert np.all(np.linalg.norm(path[:, :2] - no_go.center, axis=1) >= 0.1 + BOX.clearance - 1e-9)
    assert np.ptp(path[:, 1]) > 0.1  # it went sideways
    # the same sphere is flown over
    over = plan_path(start, goal, [sphere(0.15, 0.15, 0.15, 0.04)], BOX)
    assert np.linalg.norm(over[:, :2] - cylinder.center, axis=1).min() < cylinder.radius


@pytest.mark.parametrize("ndim", DIMENSIONS)
def test_plan_field_gives_the_heat_map_arrays(ndim: int) -> None:
    q = obstacle_scene(ndim)
    planned = plan_field(q.start, q.goal, q.obstacles, q.settings)
    assert planned.grid.shape == tuple(axis.size for axis in planned.grid.axes)
    assert (planned.x.size, planned.y.size) == planned.grid.shape[:2]
    for array in (planned.attractive, planned.repulsive, planned.potential, planned.blocked, planned.passable):
        assert array.shape == planned.grid.shape
        assert not array.flags.writeable
    np.testing.assert_array_equal(planned.potential, planned.attractive + planned.repulsive)
    s = q.settings
    np.testing.assert_array_equal(
        planned.blocked, blocked_mask(planned.grid, q.obstacles, s.clearance, s.min_reach, s.max_reach))
    if ndim == 2:  # forgiven: only the start's cell, whose centre (0.336, 0) m lies beyond the reach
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
        ("workspace", (0.0, 1.0, 0.0, 1.0, 0.0), "4 finite numbers"),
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
    with pytest.raises(ValueError, match="goal must be a finite 3-vector .m. like the start"):
        plan_path(np.zeros(3), np.array([0.1, 0.0]), [], PlannerSettings())
    with pytest.raises(ValueError, match="start must be a finite 2 or 3-vector"):
        plan_path(np.zeros(4), np.zeros(4), [], PlannerSettings())
    with pytest.raises(ValueError, match="base must be a finite 2-vector"):
        plan_path(np.zeros(2), np.full(2, 0.1), [], PlannerSettings(), base=np.zeros(3))


@pytest.mark.parametrize("ndim", DIMENSIONS)
def test_smoothing_pulls_the_path_taut_without_coming_closer(ndim: int) -> None:
    q = obstacle_scene(ndim)
    grid_path = plan_path(q.start, q.goal, q.obstacles, dataclasses.replace(q.settings, smoothing=False))
    taut = plan_path(q.start, q.goal, q.obstacles, q.settings)
    check_path(taut, q.start, q.goal)
    assert path_length(taut) < path_length(grid_path)
    # Never closer to an obstacle than the grid path (beyond the exact endpoints' first steps).
    assert segment_clearance(taut, q.obstacles).min() >= segment_clearance(grid_path, q.obstacles).min() - 1e-6
    # Waypoints keep the grid's spacing.
    assert np.linalg.norm(np.diff(taut, axis=0), axis=1).max() <= q.settings.resolution + 1e-12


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
