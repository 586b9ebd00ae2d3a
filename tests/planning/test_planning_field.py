"""The grid and the fields of Alg. 1 against hand computation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fps_qp.planning import (
    Grid,
    PlannerSettings,
    attractive_field,
    blocked_mask,
    clearance_field,
    make_grid,
    potential_field,
    repulsive_field,
)
from fps_qp.scene import Obstacle


def line_grid() -> Grid:
    """Ten cells along x from 0 to 0.045 m at y = 0."""
    return Grid(x=0.005 * np.arange(10), y=np.array([0.0]), resolution=0.005)


def test_attractive_field_matches_eq1_by_hand() -> None:
    grid = Grid(x=0.002 * np.arange(6), y=0.002 * np.arange(5), resolution=0.002)
    u = attractive_field(grid, np.array([0.004, 0.006]), xi=3.0)
    # 0.5 * 3 * sqrt(0.004^2 + 0.006^2) = 1.5 * 0.0072111026
    assert u[0, 0] == pytest.approx(0.01081665383, rel=1e-9)
    # (0.010, 0.000): 1.5 * sqrt(0.006^2 + 0.006^2) = 1.5 * 0.0084852814
    assert u[5, 0] == pytest.approx(0.01272792206, rel=1e-9)
    assert u[2, 3] == 0.0


def test_attractive_field_is_lowest_at_the_goal_cell() -> None:
    goal = np.array([0.0123, -0.0456])
    grid = make_grid(PlannerSettings(workspace=(-0.1, 0.1, -0.1, 0.1)), goal, goal)
    u = attractive_field(grid, goal, xi=1.0)
    assert np.unravel_index(np.argmin(u), u.shape) == grid.cell_of(goal)
    assert u.min() == pytest.approx(0.0, abs=1e-15)
    assert np.count_nonzero(u == u.min()) == 1


def test_repulsive_field_matches_eq3_by_hand() -> None:
    grid = line_grid()
    u = repulsive_field(grid, [Obstacle((0.0, 0.0), 0.01)], eta=1e-5, d0=0.03)[:, 0]
    # cells at x = 0, 0.005, 0.010 are inside or on the surface
    assert np.all(np.isinf(u[:3]))
    # d = 0.005: 1e-5 * (200 - 33.33)^2 = 0.277778
    assert u[3] == pytest.approx(0.27777778, rel=1e-7)
    # d = 0.010: 1e-5 * (100 - 33.33)^2 = 0.044444
    assert u[4] == pytest.approx(0.044444444, rel=1e-7)
    # d = 0.020: 1e-5 * (50 - 33.33)^2 = 0.0027778
    assert u[6] == pytest.approx(0.0027778, rel=1e-4)
    # d = 0.030 = d0 and beyond: no repulsion
    assert u[8] == pytest.approx(0.0, abs=1e-15)
    assert u[9] == 0.0


def test_repulsive_field_sums_over_obstacles() -> None:
    grid = line_grid()
    a, b = Obstacle((0.0, 0.0), 0.01), Obstacle((0.045, 0.0), 0.01)
    both = repulsive_field(grid, [a, b], eta=2e-5, d0=0.03)
    apart = repulsive_field(grid, [a], 2e-5, 0.03) + repulsive_field(grid, [b], 2e-5, 0.03)
    np.testing.assert_array_equal(both, apart)
    # x = 0.020 m: d = 0.010 from a and 0.015 from b, both inside d0
    expected = 2e-5 * ((100 - 1 / 0.03) ** 2 + (1 / 0.015 - 1 / 0.03) ** 2)
    assert both[4, 0] == pytest.approx(expected, rel=1e-12)


def test_repulsive_field_is_zero_outside_the_influence_and_without_obstacles() -> None:
    grid = Grid(x=0.002 * np.arange(-50, 51), y=0.002 * np.arange(-50, 51), resolution=0.002)
    obstacle = Obstacle((0.01, -0.02), 0.015)
    u = repulsive_field(grid, [obstacle], eta=1e-5, d0=0.025)
    distance = np.hypot(grid.x[:, None] - 0.01, grid.y[None, :] + 0.02) - 0.015
    assert np.all(u[distance > 0.025] == 0.0)
    assert np.all(u[(distance > 0) & (distance < 0.025)] > 0.0)
    assert np.all(np.isinf(u[distance <= 0]))
    assert np.all(repulsive_field(grid, [], 1e-5, 0.025) == 0.0)


def test_inside_an_obstacle_is_infinite_even_without_repulsive_gain() -> None:
    u = repulsive_field(line_grid(), [Obstacle((0.0, 0.0), 0.01)], eta=0.0, d0=0.03)[:, 0]
    assert np.all(np.isinf(u[:3]))
    assert np.all(u[3:] == 0.0)


def test_potential_field_is_the_sum_of_alg1() -> None:
    settings = PlannerSettings(workspace=(-0.05, 0.05, -0.05, 0.05), attractive_gain=2.0)
    goal = np.array([0.02, 0.0])
    grid = make_grid(settings, goal, goal)
    obstacles = [Obstacle((0.0, 0.0), 0.01)]
    u_att, u_rep, u = potential_field(grid, goal, obstacles, settings)
    np.testing.assert_array_equal(u_att, attractive_field(grid, goal, 2.0))
    np.testing.assert_array_equal(
        u_rep, repulsive_field(grid, obstacles, settings.repulsive_gain, settings.influence)
    )
    np.testing.assert_array_equal(u, u_att + u_rep)


def test_clearance_field() -> None:
    c = clearance_field(line_grid(), [Obstacle((0.0, 0.0), 0.01), Obstacle((0.05, 0.0), 0.002)])
    np.testing.assert_allclose(
        c[:, 0], [-0.01, -0.005, 0, 0.005, 0.01, 0.015, 0.018, 0.013, 0.008, 0.003], atol=1e-15
    )
    assert np.all(np.isinf(clearance_field(line_grid(), [])))


def test_blocked_mask_blocks_clearance_and_annulus() -> None:
    h = 0.001
    grid = Grid(x=h * np.arange(-60, 61), y=h * np.arange(-60, 61), resolution=h)
    obstacle = Obstacle((0.02, 0.0), 0.005)
    blocked = blocked_mask(grid, [obstacle], clearance=0.004, min_reach=0.01, max_reach=0.05)
    radius = np.hypot(grid.x[:, None], grid.y[None, :])
    to_obstacle = np.hypot(grid.x[:, None] - 0.02, grid.y[None, :])
    keep_out = math.sqrt(0.009**2 + 0.5 * h**2)
    inner = math.sqrt(0.01**2 + 0.5 * h**2)
    expected = (to_obstacle < keep_out) | (radius > 0.05) | (radius < inner)
    np.testing.assert_array_equal(blocked, expected)
    # by hand along the x axis: clearance 0.003 blocked, 0.004 + 1 cell free
    assert blocked[grid.cell_of(np.array([0.028, 0.0]))]
    assert not blocked[grid.cell_of(np.array([0.030, 0.0]))]
    assert blocked[grid.cell_of(np.array([0.0, 0.0]))]
    assert not blocked[grid.cell_of(np.array([0.0, 0.011]))]
    assert blocked[grid.cell_of(np.array([0.0, 0.051]))]
    assert not blocked_mask(grid, [], 0.01).any()


def test_a_diagonal_step_cannot_cut_into_the_clearance() -> None:
    # Two diagonal neighbours at the same distance D from an obstacle centre on their
    # bisector: their chord comes sqrt(D^2 - h^2/2) near it, inside r + clearance for any
    # D < sqrt((r + c)^2 + h^2/2). One of the two must be blocked.
    h, radius, clearance = 0.002, 0.012, 0.01
    grid = Grid(x=h * np.arange(40), y=h * np.arange(40), resolution=h)
    a, b = grid.point_of(20, 20), grid.point_of(21, 21)
    distance = math.sqrt((radius + clearance) ** 2 + 0.49 * h**2)
    normal = np.array([1.0, -1.0]) / math.sqrt(2)
    centre = 0.5 * (a + b) + normal * math.sqrt(distance**2 - 0.5 * h**2)
    np.testing.assert_allclose(np.linalg.norm([a - centre, b - centre], axis=1), distance)
    assert np.linalg.norm(0.5 * (a + b) - centre) < radius + clearance
    free = ~blocked_mask(grid, [Obstacle(centre, radius)], clearance)
    assert not (free[20, 20] and free[21, 21])


@pytest.mark.parametrize("seed", range(3))
def test_every_step_between_free_cells_keeps_the_clearance(seed: int) -> None:
    # The guarantee blocked_mask gives: not just the cells, the chords between 8-neighbours.
    rng = np.random.default_rng(seed)
    h, clearance = 0.002, 0.01
    grid = Grid(x=h * np.arange(60), y=h * np.arange(60), resolution=h)
    obstacles = [Obstacle(rng.uniform(0, 0.12, 2), rng.uniform(0.003, 0.03)) for _ in range(6)]
    free = ~blocked_mask(grid, obstacles, clearance)
    points = grid.points()
    for di, dj in ((1, 0), (0, 1), (1, 1), (1, -1)):
        here = (slice(0, 60 - di), slice(max(0, -dj), 60 - max(0, dj)))
        there = (slice(di, 60), slice(max(0, dj), 60 + min(0, dj)))
        both = free[here] & free[there]
        a, b = points[here][both], points[there][both]
        for o in obstacles:
            ab = b - a
            t = np.clip(np.sum((o.center - a) * ab, axis=1) / np.sum(ab * ab, axis=1), 0, 1)
            closest = a + t[:, None] * ab
            gap = np.linalg.norm(closest - o.center, axis=1) - o.radius
            assert gap.min() >= clearance - 1e-12


def test_make_grid_is_aligned_on_the_goal_and_covers_the_reach() -> None:
    goal = np.array([0.002, 0.140])
    grid = make_grid(PlannerSettings(max_reach=0.335), np.array([0.335, 0.0]), goal)
    assert np.any(grid.x == 0.002) or np.min(np.abs(grid.x - 0.002)) < 1e-15
    np.testing.assert_allclose(grid.point_of(*grid.cell_of(goal)), goal, atol=1e-15)
    assert grid.x[0] <= -0.335 and grid.x[-1] >= 0.335 - 0.001
    assert grid.y[0] <= -0.335 and grid.y[-1] >= 0.335 - 0.001
    np.testing.assert_allclose(np.diff(grid.x), 0.002)
    assert grid.contains(np.array([0.335, 0.0]))


def test_make_grid_stays_inside_the_workspace() -> None:
    settings = PlannerSettings(workspace=(-0.1, 0.1, 0.0, 0.05), resolution=0.003)
    grid = make_grid(settings, np.zeros(2), np.array([0.0101, 0.0202]))
    assert grid.x[0] >= -0.1 and grid.x[-1] <= 0.1
    assert grid.y[0] >= 0.0 and grid.y[-1] <= 0.05
    assert grid.x[0] < -0.1 + 0.003 and grid.x[-1] > 0.1 - 0.003


def test_cell_of_and_point_of_round_trip() -> None:
    grid = Grid(x=0.002 * np.arange(10), y=0.01 + 0.002 * np.arange(7), resolution=0.002)
    assert grid.shape == (10, 7)
    assert grid.cell_of(np.array([0.0069, 0.0151])) == (3, 3)
    np.testing.assert_allclose(grid.point_of(3, 3), [0.006, 0.016])
    assert grid.points()[3, 3].tolist() == grid.point_of(3, 3).tolist()
    with pytest.raises(ValueError, match="outside the grid"):
        grid.cell_of(np.array([0.0, 0.0]))
