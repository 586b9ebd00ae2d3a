"""The grid: aligned on the goal, centred on the base, counted before it is built."""

from __future__ import annotations

import re

import numpy as np
import pytest
from hypothesis import assume, example, given
from hypothesis import settings as hyp_settings
from hypothesis import strategies as st

from fps_qp.planning import Grid, PlannerSettings, grid_cell_count, make_grid, neighbour_offsets
from tests.planning.conftest import DIMENSIONS, all_offsets


def test_neighbours_follow_alg2_in_the_plane_and_faces_first_in_space() -> None:
    assert neighbour_offsets(2) == ((-1, 0), (1, 0), (0, -1), (0, 1), (-1, -1), (-1, 1), (1, -1), (1, 1))
    offsets = neighbour_offsets(3)
    assert sorted(offsets) == sorted(all_offsets(3)) and len(set(offsets)) == 26
    moved = [sum(map(abs, o)) for o in offsets]
    assert moved == sorted(moved)  # 6 faces, 12 edges, 8 corners
    assert offsets[:2] == ((-1, 0, 0), (1, 0, 0))


@pytest.mark.parametrize("ndim", DIMENSIONS)
def test_grid_is_aligned_on_the_goal_and_counted(ndim: int) -> None:
    settings = PlannerSettings(resolution=0.007, max_reach=0.8)
    start, goal = np.array([0.31, -0.22, 0.4])[:ndim], np.array([-0.123, 0.456, 0.0789])[:ndim]
    grid = make_grid(settings, start, goal)
    assert grid.ndim == ndim
    centre = grid.point_of(*grid.cell_of(goal))
    np.testing.assert_allclose(centre, goal, rtol=0, atol=1e-15)
    if ndim == 3:  # these numbers happen to land exactly (the planar grid starts elsewhere)
        np.testing.assert_array_equal(centre, goal)
    assert grid_cell_count(settings, start, goal) == grid.size == int(np.prod(grid.shape))
    for axis in grid.axes:
        np.testing.assert_allclose(np.diff(axis), 0.007)
    assert grid.contains(start)


def test_the_planar_default_covers_the_whole_reach() -> None:
    goal = np.array([0.002, 0.140])
    grid = make_grid(PlannerSettings(max_reach=0.335), np.array([0.335, 0.0]), goal)
    assert np.min(np.abs(grid.x - 0.002)) < 1e-15
    assert grid.x[0] <= -0.335 and grid.x[-1] >= 0.335 - 0.001
    assert grid.y[0] <= -0.335 and grid.y[-1] >= 0.335 - 0.001
    assert grid.contains(np.array([0.335, 0.0]))


def test_the_3d_default_is_the_box_around_start_and_goal() -> None:
    settings = PlannerSettings(resolution=0.007, max_reach=0.8)
    start, goal = np.array([0.31, -0.22, 0.4]), np.array([-0.123, 0.456, 0.0789])
    grid = make_grid(settings, start, goal)
    # grown by max(0.25 R, 0.1) = 0.2 m, inside +/- (R + h)
    assert grid.x[0] >= -0.123 - 0.2 - 1e-9 and grid.x[0] < -0.123 - 0.2 + 0.007
    assert grid.y[-1] <= 0.656 + 1e-9 and grid.y[-1] > 0.656 - 0.007


@pytest.mark.parametrize("ndim", DIMENSIONS)
def test_the_default_workspace_is_centred_on_the_base(ndim: int) -> None:
    base = np.array([1.0, 2.0, 0.5])[:ndim]
    settings = PlannerSettings(resolution=0.01, max_reach=0.3)
    start = base + np.array([0.25, 0.0, 0.0])[:ndim]
    goal = base + np.array([-0.25, 0.1, 0.0])[:ndim]
    grid = make_grid(settings, start, goal, base)
    for a, axis in enumerate(grid.axes):
        assert base[a] - 0.31 - 1e-9 <= axis[0] and axis[-1] <= base[a] + 0.31 + 1e-9
    assert grid.x[0] < base[0] - 0.3 and grid.x[-1] > base[0] + 0.3 - 0.01
    if ndim == 2:  # the whole reach square around the base
        assert grid.y[0] < base[1] - 0.3 and grid.y[-1] > base[1] + 0.3 - 0.01
    assert grid_cell_count(settings, start, goal, base) == grid.size
    with pytest.raises(ValueError, match="base must be a finite"):
        make_grid(settings, start, goal, base[:1])


@pytest.mark.parametrize(("ndim", "workspace"), [(2, (0, 1, 0, 1, 0, 1)), (3, (0, 1, 0, 1))])
def test_a_workspace_of_the_wrong_dimension_is_refused(ndim: int, workspace: tuple) -> None:
    settings = PlannerSettings(resolution=0.01, workspace=workspace)
    count = 2 * ndim
    with pytest.raises(ValueError, match=f"{ndim}-D planner workspace needs {count} numbers"):
        grid_cell_count(settings, np.zeros(ndim), np.full(ndim, 0.5))
    with pytest.raises(ValueError, match=f"needs {count} numbers"):
        make_grid(settings, np.zeros(ndim), np.full(ndim, 0.5))


@given(
    ndim=st.sampled_from(DIMENSIONS),
    h=st.floats(0.004, 0.05),
    reach=st.one_of(st.none(), st.floats(0.3, 1.2)),
    start=st.tuples(*[st.floats(-0.6, 0.6)] * 3),
    goal=st.tuples(*[st.floats(-0.6, 0.6)] * 3),
    box=st.booleans(),
)
@hyp_settings(max_examples=40, deadline=None)
@example(ndim=3, h=0.01171875, reach=0.3828125, start=(0.5, 0.0, 0.0), goal=(0.4921875, 0.0, 0.0), box=False)
def test_cell_count_matches_grid(ndim, h, reach, start, goal, box) -> None:  # type: ignore[no-untyped-def]
    start, goal = np.array(start[:ndim]), np.array(goal[:ndim])
    workspace = (-0.5, 0.4, -0.3, 0.6, -0.2, 0.5)[:2 * ndim] if box else None
    assume(box or reach is not None or max(np.linalg.norm(start), np.linalg.norm(goal)) > 0.05)
    settings = PlannerSettings(resolution=h, max_reach=reach, workspace=workspace)
    try:
        grid = make_grid(settings, start, goal)
    except ValueError as err:   # e.g. a start and goal beyond the reach crop the box to no cell
        with pytest.raises(ValueError, match=re.escape(str(err))):
            grid_cell_count(settings, start, goal)
        return
    assert grid_cell_count(settings, start, goal) == grid.size


def test_make_grid_stays_inside_the_workspace() -> None:
    settings = PlannerSettings(workspace=(-0.1, 0.1, 0.0, 0.05), resolution=0.003)
    grid = make_grid(settings, np.zeros(2), np.array([0.0101, 0.0202]))
    assert grid.x[0] >= -0.1 and grid.x[-1] <= 0.1
    assert grid.y[0] >= 0.0 and grid.y[-1] <= 0.05
    assert grid.x[0] < -0.1 + 0.003 and grid.x[-1] > 0.1 - 0.003


def test_cell_of_and_point_of_round_trip() -> None:
    grid = Grid((0.002 * np.arange(10), 0.01 + 0.002 * np.arange(7)), resolution=0.002)
    assert grid.shape == (10, 7)
    assert grid.cell_of(np.array([0.0069, 0.0151])) == (3, 3)
    np.testing.assert_allclose(grid.point_of(3, 3), [0.006, 0.016])
    assert grid.points()[3, 3].tolist() == grid.point_of(3, 3).tolist()
    with pytest.raises(ValueError, match="outside the grid"):
        grid.cell_of(np.array([0.0, 0.0]))
    with pytest.raises(AttributeError, match="no z axis"):
        _ = grid.z
    cube = Grid((0.01 * np.arange(3), 0.01 * np.arange(4), 0.01 * np.arange(5)), resolution=0.01)
    assert cube.cell_of(np.array([0.012, 0.029, 0.041])) == (1, 3, 4)
    np.testing.assert_array_equal(cube.points_of([[1, 3, 4], [0, 0, 0]]), [[0.01, 0.03, 0.04], [0, 0, 0]])
