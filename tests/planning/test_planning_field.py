"""The fields of Alg. 1 (Eq. 1-5) against hand computation, and the blocked cells' guarantee."""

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
    plan_field,
    potential_field,
    repulsive_field,
)
from fps_qp.scene import Obstacle
from tests.planning.conftest import BOX, DIMENSIONS, all_offsets, pair_clearance, sphere


def line_grid() -> Grid:
    """Ten cells along x from 0 to 0.045 m at y = 0."""
    return Grid((0.005 * np.arange(10), np.array([0.0])), resolution=0.005)


def test_attractive_field_matches_eq1_by_hand() -> None:
    grid = Grid((0.002 * np.arange(6), 0.002 * np.arange(5)), resolution=0.002)
    u = attractive_field(grid, np.array([0.004, 0.006]), xi=3.0)
    # 0.5 * 3 * sqrt(0.004^2 + 0.006^2) = 1.5 * 0.0072111026
    assert u[0, 0] == pytest.approx(0.01081665383, rel=1e-9)
    # (0.010, 0.000): 1.5 * sqrt(0.006^2 + 0.006^2) = 1.5 * 0.0084852814
    assert u[5, 0] == pytest.approx(0.01272792206, rel=1e-9)
    assert u[2, 3] == 0.0
    cube = Grid((0.01 * np.arange(3),) * 3, resolution=0.01)
    u = attractive_field(cube, np.array([0.0, 0.01, 0.02]), xi=2.0)
    assert u[2, 2, 2] == pytest.approx(math.sqrt(0.02**2 + 0.01**2), rel=1e-12)


@pytest.mark.parametrize("ndim", DIMENSIONS)
def test_attractive_field_is_lowest_at_the_goal_cell(ndim: int) -> None:
    goal = np.array([0.0123, -0.0456, 0.0789])[:ndim]
    grid = make_grid(PlannerSettings(workspace=(-0.1, 0.1) * ndim, resolution=0.005), goal, goal)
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
    grid = Grid((0.002 * np.arange(-50, 51), 0.002 * np.arange(-50, 51)), resolution=0.002)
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


@pytest.mark.parametrize("ndim", DIMENSIONS)
def test_potential_field_is_the_sum_of_alg1(ndim: int) -> None:
    settings = PlannerSettings(workspace=(-0.05, 0.05) * ndim, attractive_gain=2.0, resolution=0.004)
    goal = np.array([0.02, 0.0, 0.01])[:ndim]
    grid = make_grid(settings, goal, goal)
    obstacles = [Obstacle((0.0, 0.0), 0.01), sphere(-0.03, 0.02, 0.0, 0.01)]
    u_att, u_rep, u = potential_field(grid, goal, obstacles, settings)
    np.testing.assert_array_equal(u_att, attractive_field(grid, goal, 2.0))
    np.testing.assert_array_equal(
        u_rep, repulsive_field(grid, obstacles, settings.repulsive_gain, settings.influence)
    )
    np.testing.assert_array_equal(u, u_att + u_rep)
    assert u.shape == grid.shape


def test_clearance_field() -> None:
    c = clearance_field(line_grid(), [Obstacle((0.0, 0.0), 0.01), Obstacle((0.05, 0.0), 0.002)])
    np.testing.assert_allclose(
        c[:, 0], [-0.01, -0.005, 0, 0.005, 0.01, 0.015, 0.018, 0.013, 0.008, 0.003], atol=1e-15
    )
    assert np.all(np.isinf(clearance_field(line_grid(), [])))


def test_3d_fields_measure_spheres_in_space_and_cylinders_in_the_plane() -> None:
    obstacles = [sphere(0.15, 0.15, 0.15, 0.04), Obstacle((0.05, 0.25), 0.02)]
    start, goal = np.array([0.02, 0.02, 0.02]), np.array([0.28, 0.28, 0.28])
    field = plan_field(start, goal, obstacles, BOX)
    grid = field.grid
    assert field.potential.shape == field.blocked.shape == field.passable.shape == grid.shape
    assert field.attractive[grid.cell_of(goal)] == 0.0
    assert np.isinf(field.repulsive[grid.cell_of(np.array([0.15, 0.15, 0.15]))])
    # the cylinder is infinite in z: its axis is +inf at every height
    i, j, _ = grid.cell_of(np.array([0.05, 0.25, 0.0]))
    assert np.all(np.isinf(field.repulsive[i, j, :]))
    assert field.repulsive[grid.cell_of(np.array([0.28, 0.02, 0.28]))] == 0.0
    clearance = clearance_field(grid, obstacles[1:])
    np.testing.assert_array_equal(clearance, np.broadcast_to(clearance[:, :, :1], grid.shape))
    with pytest.raises(ValueError):
        field.potential[0, 0, 0] = 1.0


def test_a_planar_grid_reads_a_sphere_as_its_disc() -> None:
    grid = Grid((0.01 * np.arange(11), 0.01 * np.arange(11)), resolution=0.01)
    disc = clearance_field(grid, [Obstacle((0.05, 0.05), 0.02)])
    np.testing.assert_array_equal(clearance_field(grid, [sphere(0.05, 0.05, 0.3, 0.02)]), disc)


def test_blocked_mask_blocks_clearance_and_annulus() -> None:
    h = 0.001
    grid = Grid((h * np.arange(-60, 61), h * np.arange(-60, 61)), resolution=h)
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
    # the annulus follows the base
    base = np.array([0.03, -0.01])
    moved = blocked_mask(grid, [], 0.0, min_reach=0.01, max_reach=0.05, base=base)
    around = np.hypot(grid.x[:, None] - 0.03, grid.y[None, :] + 0.01)
    np.testing.assert_array_equal(moved, (around > 0.05) | (around < inner))


def test_a_diagonal_step_cannot_cut_into_the_clearance() -> None:
    # Two diagonal neighbours at the same distance D from an obstacle centre on their
    # bisector: their chord comes sqrt(D^2 - h^2/2) near it, inside r + clearance for any
    # D < sqrt((r + c)^2 + h^2/2). One of the two must be blocked.
    h, radius, clearance = 0.002, 0.012, 0.01
    grid = Grid((h * np.arange(40), h * np.arange(40)), resolution=h)
    a, b = grid.point_of(20, 20), grid.point_of(21, 21)
    distance = math.sqrt((radius + clearance) ** 2 + 0.49 * h**2)
    normal = np.array([1.0, -1.0]) / math.sqrt(2)
    centre = 0.5 * (a + b) + normal * math.sqrt(distance**2 - 0.5 * h**2)
    np.testing.assert_allclose(np.linalg.norm([a - centre, b - centre], axis=1), distance)
    assert np.linalg.norm(0.5 * (a + b) - centre) < radius + clearance
    free = ~blocked_mask(grid, [Obstacle(centre, radius)], clearance)
    assert not (free[20, 20] and free[21, 21])


def _neighbour_pairs(free: np.ndarray, points: np.ndarray):  # type: ignore[no-untyped-def]
    """``(a, b)``: the centres of every pair of free neighbouring cells, each pair once."""
    shape = free.shape
    for step in all_offsets(free.ndim):
        if step < (0,) * free.ndim:
            continue
        here = tuple(slice(max(0, -d), n - max(0, d)) for d, n in zip(step, shape))
        there = tuple(slice(max(0, d), n + min(0, d)) for d, n in zip(step, shape))
        both = free[here] & free[there]
        yield points[here][both], points[there][both]


@pytest.mark.parametrize(("ndim", "seed"), [(2, 0), (2, 1), (2, 2), (3, 0), (3, 1)])
def test_every_step_between_free_cells_keeps_the_clearance(ndim: int, seed: int) -> None:
    # The guarantee blocked_mask gives: not just the cells, the chords between neighbours.
    rng = np.random.default_rng(seed)
    h, clearance, n = (0.002, 0.01, 60) if ndim == 2 else (0.008, 0.01, 30)
    grid = Grid((h * np.arange(n),) * ndim, resolution=h)
    span = h * n
    obstacles = [Obstacle(rng.uniform(0, span, 2), rng.uniform(0.003, 0.03)) for _ in range(4)]
    obstacles += [sphere(*rng.uniform(0, span, 3), rng.uniform(0.01, 0.04)) for _ in range(3)]
    free = ~blocked_mask(grid, obstacles, clearance)
    worst = math.inf
    for a, b in _neighbour_pairs(free, grid.points()):
        if len(a):
            worst = min(worst, float(pair_clearance(a, b, obstacles).min()))
    assert worst >= clearance - 1e-12
