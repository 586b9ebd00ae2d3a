"""The 3-D planner (fps_qp.planning.grid3d): grid, fields, A*, descent, straight line."""

from __future__ import annotations

import dataclasses
import heapq
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, event, given
from hypothesis import settings as hyp_settings
from hypothesis import strategies as st

from fps_qp.errors import NoPathFound, PlannerStalled
from fps_qp.planning.grid3d import (
    COMPILED,
    NEIGHBOURS_3D,
    Grid3D,
    astar_path_3d,
    blocked_mask_3d,
    grid_cell_count_3d,
    make_grid_3d,
    path_length_3d,
    plan_field_3d,
    plan_path_3d,
    resample_path_3d,
    step_penalty_3d,
    subdivide_path_3d,
)
from fps_qp.planning.settings import PlannerSettings
from fps_qp.scene import Obstacle

H = 0.01
BOX = PlannerSettings(
    resolution=H, workspace=(0.0, 0.3, 0.0, 0.3, 0.0, 0.3), clearance=0.01, influence=0.03
)
BACKENDS = ["scipy"] + (["numba"] if COMPILED else [])


def sphere(x: float, y: float, z: float, r: float) -> Obstacle:
    return Obstacle((x, y, z), r, "sphere")


def segment_clearances(a: np.ndarray, b: np.ndarray, obstacles: list[Obstacle]) -> np.ndarray:
    """Distance [m] of each segment ``a[j] -> b[j]`` to the nearest obstacle surface (closest
    point of the segment; a cylinder in x-y only). Written apart from the planner's check."""
    out = np.full(a.shape[0], np.inf)
    for o in obstacles:
        d = o.center.size
        p, ab = a[:, :d], b[:, :d] - a[:, :d]
        n2 = np.einsum("ij,ij->i", ab, ab)
        t = np.einsum("ij,ij->i", o.center - p, ab) / np.where(n2 > 0, n2, 1.0)
        q = p + np.clip(t, 0, 1)[:, None] * ab
        out = np.minimum(out, np.sqrt(np.sum((q - o.center) ** 2, axis=1)) - o.radius)
    return out


def min_clearance(path: np.ndarray, obstacles: list[Obstacle]) -> float:
    """Smallest distance [m] of the polyline ``path`` to any obstacle surface."""
    if not obstacles:
        return math.inf
    if path.shape[0] == 1:
        path = np.vstack([path, path])
    return float(segment_clearances(path[:-1], path[1:], obstacles).min())


def check_path(path: np.ndarray, start: np.ndarray, goal: np.ndarray) -> None:
    assert path.ndim == 2 and path.shape[1] == 3
    assert np.array_equal(path[0], start)
    assert np.array_equal(path[-1], goal)
    assert np.all(np.any(np.diff(path, axis=0) != 0, axis=1)), "repeated waypoint"


# -- grid ------------------------------------------------------------------------------------


def test_grid_aligned_on_goal_and_counted() -> None:
    settings = PlannerSettings(resolution=0.007, max_reach=0.8)
    start, goal = np.array([0.31, -0.22, 0.4]), np.array([-0.123, 0.456, 0.0789])
    grid = make_grid_3d(settings, start, goal)
    i, j, k = grid.cell_of(goal)
    assert np.array_equal(grid.point_of(i, j, k), goal)
    assert grid_cell_count_3d(settings, start, goal) == grid.size == int(np.prod(grid.shape))
    for axis in (grid.x, grid.y, grid.z):
        assert np.allclose(np.diff(axis), 0.007)
    # the default box: start/goal box grown by max(0.25 R, 0.1) = 0.2 m, inside +/- (R + h)
    assert grid.x[0] >= -0.123 - 0.2 - 1e-9 and grid.x[0] < -0.123 - 0.2 + 0.007
    assert grid.y[-1] <= 0.656 + 1e-9 and grid.y[-1] > 0.656 - 0.007
    assert grid.contains(start)


def test_default_box_clipped_to_reach_cube_around_base() -> None:
    base = np.array([1.0, 2.0, 0.5])
    settings = PlannerSettings(resolution=0.01, max_reach=0.3)
    start, goal = base + [0.25, 0.0, 0.0], base + [-0.25, 0.1, 0.0]
    grid = make_grid_3d(settings, start, goal, base)
    assert grid.x[0] >= base[0] - 0.31 - 1e-9 and grid.x[-1] <= base[0] + 0.31 + 1e-9
    assert grid.x[0] < base[0] - 0.3 and grid.x[-1] > base[0] + 0.3 - 0.01
    assert grid_cell_count_3d(settings, start, goal, base) == grid.size


def test_planar_workspace_rejected() -> None:
    settings = PlannerSettings(resolution=0.01, workspace=(0, 1, 0, 1))
    with pytest.raises(ValueError, match="6 numbers"):
        make_grid_3d(settings, np.zeros(3), np.ones(3) * 0.5)


@given(
    h=st.floats(0.004, 0.05),
    reach=st.one_of(st.none(), st.floats(0.3, 1.2)),
    start=st.tuples(*[st.floats(-0.6, 0.6)] * 3),
    goal=st.tuples(*[st.floats(-0.6, 0.6)] * 3),
    box=st.booleans(),
)
@hyp_settings(max_examples=25, deadline=None)
def test_cell_count_matches_grid(h, reach, start, goal, box) -> None:  # type: ignore[no-untyped-def]
    start, goal = np.array(start), np.array(goal)
    workspace = (-0.5, 0.4, -0.3, 0.6, -0.2, 0.5) if box else None
    assume(box or reach is not None or max(np.linalg.norm(start), np.linalg.norm(goal)) > 0.05)
    settings = PlannerSettings(resolution=h, max_reach=reach, workspace=workspace)
    grid = make_grid_3d(settings, start, goal)
    assert grid_cell_count_3d(settings, start, goal) == grid.size


# -- fields ----------------------------------------------------------------------------------


def test_fields_shapes_and_values() -> None:
    obstacles = [sphere(0.15, 0.15, 0.15, 0.04), Obstacle((0.05, 0.25), 0.02)]
    start, goal = np.array([0.02, 0.02, 0.02]), np.array([0.28, 0.28, 0.28])
    field = plan_field_3d(start, goal, obstacles, BOX)
    grid = field.grid
    assert field.potential.shape == field.blocked.shape == field.passable.shape == grid.shape
    assert field.attractive[grid.cell_of(goal)] == 0.0
    assert np.isinf(field.repulsive[grid.cell_of(np.array([0.15, 0.15, 0.15]))])
    # the cylinder is infinite in z: its axis is +inf at every height
    i, j, _ = grid.cell_of(np.array([0.05, 0.25, 0.0]))
    assert np.all(np.isinf(field.repulsive[i, j, :]))
    far = grid.cell_of(np.array([0.28, 0.02, 0.28]))
    assert field.repulsive[far] == 0.0
    with pytest.raises(ValueError):
        field.potential[0, 0, 0] = 1.0


def test_blocked_cells_keep_every_26_step_clear() -> None:
    """The chord argument: any step between two unblocked 26-neighbours keeps the clearance."""
    obstacles = [sphere(0.1, 0.12, 0.11, 0.033), Obstacle((0.2, 0.2), 0.027)]
    settings = dataclasses.replace(BOX, resolution=0.008)
    grid = make_grid_3d(settings, np.array([0.01] * 3), np.array([0.29] * 3))
    free = ~blocked_mask_3d(grid, obstacles, settings.clearance)
    nx, ny, nz = grid.shape
    xs, ys, zs = np.meshgrid(grid.x, grid.y, grid.z, indexing="ij")
    pts = np.stack([xs, ys, zs], axis=-1)
    worst = math.inf
    for di, dj, dk in NEIGHBOURS_3D:
        if (di, dj, dk) < (0, 0, 0):
            continue
        a = (slice(max(0, -di), nx - max(0, di)), slice(max(0, -dj), ny - max(0, dj)),
             slice(max(0, -dk), nz - max(0, dk)))
        b = (slice(max(0, di), nx + min(0, di) or None), slice(max(0, dj), ny + min(0, dj) or None),
             slice(max(0, dk), nz + min(0, dk) or None))
        both = free[a] & free[b]
        worst = min(worst, float(segment_clearances(pts[a][both], pts[b][both], obstacles).min()))
    assert worst >= settings.clearance - 1e-12


# -- A* --------------------------------------------------------------------------------------


def reference_cost(passable: np.ndarray, penalty: np.ndarray, h: float, s: tuple, g: tuple) -> float:
    """Plain Dijkstra over a dict of 26-neighbours (independent of the planner's code)."""
    shape = passable.shape
    best = {s: 0.0}
    todo = [(0.0, s)]
    while todo:
        c, u = heapq.heappop(todo)
        if u == g:
            return c
        if c > best[u]:
            continue
        for du in NEIGHBOURS_3D:
            v = tuple(a + b for a, b in zip(u, du))
            if not all(0 <= v[m] < shape[m] for m in range(3)) or not passable[v]:
                continue
            nc = c + h * math.sqrt(sum(d * d for d in du)) * (1 + 0.5 * (penalty[u] + penalty[v]))
            if nc < best.get(v, math.inf):
                best[v] = nc
                heapq.heappush(todo, (nc, v))
    return math.inf


def cells_cost(cells: list, penalty: np.ndarray, h: float) -> float:
    total = 0.0
    for u, v in zip(cells[:-1], cells[1:]):
        step = np.subtract(v, u)
        assert np.max(np.abs(step)) == 1, "not a 26-neighbour step"
        total += h * math.sqrt(float(step @ step)) * (1 + 0.5 * (penalty[u] + penalty[v]))
    return total


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("seed", range(6))
def test_astar_optimal_on_random_grids(backend: str, seed: int) -> None:
    rng = np.random.default_rng(seed)
    shape = (9, 8, 7)
    h = 0.01
    grid = Grid3D(h * np.arange(shape[0]), h * np.arange(shape[1]), h * np.arange(shape[2]), h)
    passable = rng.random(shape) > 0.35
    penalty = rng.random(shape) * (seed % 3)  # 0: pure length; else a field-like cost
    s, g = (0, 0, 0), (8, 7, 6)
    passable[s] = passable[g] = True
    want = reference_cost(passable, penalty, h, s, g)
    if math.isinf(want):
        with pytest.raises(NoPathFound):
            astar_path_3d(grid, passable, penalty, s, g, backend=backend)
        return
    cells = astar_path_3d(grid, passable, penalty, s, g, backend=backend)
    assert cells[0] == s and cells[-1] == g
    assert all(passable[c] for c in cells)
    assert cells_cost(cells, penalty, h) == pytest.approx(want, rel=1e-9)


def test_astar_random_grids_some_solvable() -> None:
    """Guard for the test above: the seeds give both solvable and, with a denser wall,
    unsolvable queries."""
    rng = np.random.default_rng(0)
    passable = rng.random((9, 8, 7)) > 0.35
    passable[0, 0, 0] = passable[8, 7, 6] = True
    assert math.isfinite(reference_cost(passable, np.zeros(passable.shape), 0.01, (0, 0, 0), (8, 7, 6)))


def test_path_keeps_clearance_and_ends_exactly() -> None:
    obstacles = [sphere(0.15, 0.15, 0.15, 0.05), sphere(0.08, 0.2, 0.1, 0.03), sphere(0.22, 0.1, 0.2, 0.03)]
    start, goal = np.array([0.03, 0.03, 0.03]), np.array([0.27, 0.27, 0.27])
    for smoothing in (True, False):
        settings = dataclasses.replace(BOX, smoothing=smoothing)
        path = plan_path_3d(start, goal, obstacles, settings)
        check_path(path, start, goal)
        assert min_clearance(path, obstacles) >= settings.clearance - 1e-9
        assert np.all(np.linalg.norm(np.diff(path, axis=0), axis=1) <= H * math.sqrt(3) + 1e-12)
    # smoothing shortens the path toward the straight line's 0.4157 m
    taut = plan_path_3d(start, goal, obstacles, BOX)
    rough = plan_path_3d(start, goal, obstacles, dataclasses.replace(BOX, smoothing=False))
    assert path_length_3d(taut) < path_length_3d(rough)
    assert np.all(np.linalg.norm(np.diff(taut, axis=0), axis=1) <= H + 1e-12)


def test_backends_agree_on_a_scene() -> None:
    if not COMPILED:
        pytest.skip("numba not available")
    obstacles = [sphere(0.15, 0.15, 0.15, 0.05)]
    start, goal = np.array([0.03, 0.03, 0.03]), np.array([0.27, 0.27, 0.27])
    field = plan_field_3d(start, goal, obstacles, BOX)
    penalty = step_penalty_3d(field.grid, obstacles, BOX)
    args = (field.grid, field.passable, penalty, field.grid.cell_of(start), field.grid.cell_of(goal))
    a = astar_path_3d(*args, backend="numba")
    b = astar_path_3d(*args, backend="scipy")
    assert cells_cost(a, penalty, H) == pytest.approx(cells_cost(b, penalty, H), rel=1e-9)


def test_cylinder_blocks_in_xy_only() -> None:
    """A vertical cylinder between start and goal: the path goes around it, not over it
    (the z range is plenty and a sphere of the same radius would be flown over)."""
    cylinder = Obstacle((0.15, 0.15), 0.04)
    start, goal = np.array([0.05, 0.05, 0.15]), np.array([0.25, 0.25, 0.15])
    path = plan_path_3d(start, goal, [cylinder], BOX)
    check_path(path, start, goal)
    xy = np.linalg.norm(path[:, :2] - cylinder.center, axis=1) - cylinder.radius
    assert xy.min() >= BOX.clearance - 1e-9
    assert min_clearance(path, [cylinder]) >= BOX.clearance - 1e-9
    # a tall cylinder from the floor to the ceiling of the box: around, not over
    no_go = Obstacle((0.15, 0.15), 0.1)
    path = plan_path_3d(np.array([0.02, 0.15, 0.28]), np.array([0.28, 0.15, 0.28]), [no_go], BOX)
    assert np.all(np.linalg.norm(path[:, :2] - no_go.center, axis=1) >= 0.1 + BOX.clearance - 1e-9)
    assert np.ptp(path[:, 1]) > 0.1  # it went sideways


def test_no_path_goal_inside_shell_of_spheres() -> None:
    goal = np.array([0.15, 0.15, 0.15])
    n = 120
    k = np.arange(n) + 0.5
    polar, azimuth = np.arccos(1 - 2 * k / n), math.pi * (1 + 5**0.5) * k
    shell = goal + 0.08 * np.column_stack(
        [np.sin(polar) * np.cos(azimuth), np.sin(polar) * np.sin(azimuth), np.cos(polar)]
    )
    obstacles = [sphere(*c, 0.025) for c in shell]
    with pytest.raises(NoPathFound, match=r"disconnected free regions"):
        plan_path_3d(np.array([0.02, 0.02, 0.02]), goal, obstacles, BOX)


def test_no_path_wall_across_workspace() -> None:
    wall = [Obstacle((0.15, y), 0.03) for y in np.arange(0.0, 0.31, 0.04)]  # cylinders, full height
    with pytest.raises(NoPathFound, match=r"\(0\.0500, 0\.1500, 0\.1500\) m"):
        plan_path_3d(np.array([0.05, 0.15, 0.15]), np.array([0.25, 0.15, 0.15]), wall, BOX)


def test_endpoint_errors() -> None:
    obstacles = [sphere(0.15, 0.15, 0.15, 0.05)]
    ok = np.array([0.02, 0.02, 0.02])
    with pytest.raises(NoPathFound, match=r"the goal \(0\.1600, 0\.1500, 0\.1500\) m lies inside obstacle 0"):
        plan_path_3d(ok, np.array([0.16, 0.15, 0.15]), obstacles, BOX)
    with pytest.raises(NoPathFound, match=r"start .* outside the planner workspace"):
        plan_path_3d(np.array([0.5, 0.1, 0.1]), ok, obstacles, BOX)
    reach = dataclasses.replace(BOX, max_reach=0.3)
    with pytest.raises(NoPathFound, match="reach shell"):
        plan_path_3d(ok, np.array([0.28, 0.28, 0.28]), [], reach)
    inner = dataclasses.replace(BOX, min_reach=0.1)
    with pytest.raises(NoPathFound, match="reach shell"):
        plan_path_3d(np.array([0.2, 0.2, 0.2]), ok, [], inner)
    with pytest.raises(ValueError, match="3-vector"):
        plan_path_3d(np.array([0.1, 0.1]), ok, [], BOX)


def test_endpoint_near_obstacle_is_forgiven() -> None:
    obstacles = [sphere(0.15, 0.15, 0.15, 0.05)]
    start = np.array([0.15, 0.15, 0.204])  # 4 mm from the surface, inside the clearance
    goal = np.array([0.03, 0.03, 0.03])
    path = plan_path_3d(start, goal, obstacles, BOX)
    check_path(path, start, goal)
    assert min_clearance(path, obstacles) > 0


def test_reach_shell_respected() -> None:
    base = np.array([0.15, 0.15, 0.0])
    settings = dataclasses.replace(BOX, max_reach=0.28, min_reach=0.1)
    start, goal = np.array([0.02, 0.15, 0.05]), np.array([0.28, 0.15, 0.05])
    path = plan_path_3d(start, goal, [], settings, base=base)
    check_path(path, start, goal)
    r = np.linalg.norm(path - base, axis=1)
    assert r.min() >= 0.1 - 1e-9 and r.max() <= 0.28 + 1e-9


def test_waypoint_spacing() -> None:
    settings = dataclasses.replace(BOX, waypoint_spacing=0.025)
    start, goal = np.array([0.03, 0.03, 0.03]), np.array([0.27, 0.2, 0.1])
    path = plan_path_3d(start, goal, [sphere(0.15, 0.12, 0.07, 0.03)], settings)
    check_path(path, start, goal)
    steps = np.linalg.norm(np.diff(path, axis=0), axis=1)
    assert steps.max() <= 0.025 + 1e-12


# -- descent and "none" ----------------------------------------------------------------------


def test_descent_open_space_and_stall_in_a_cup() -> None:
    settings = dataclasses.replace(BOX, algorithm="descent")
    start, goal = np.array([0.03, 0.05, 0.2]), np.array([0.25, 0.22, 0.1])
    path = plan_path_3d(start, goal, [], settings)
    check_path(path, start, goal)
    a, b, c = sorted(np.abs(np.rint((goal - start) / H)), reverse=True)  # 22, 17, 10 cells
    grid_distance = H * (a + (math.sqrt(2) - 1) * b + (math.sqrt(3) - math.sqrt(2)) * c)
    assert path_length_3d(path) == pytest.approx(grid_distance, rel=1e-9)  # a shortest grid path
    # a cup of spheres open toward the start (+x), the goal behind its bottom (x = 0.12)
    bottom = [sphere(0.12, y, z, 0.015) for y in np.arange(0.09, 0.211, 0.02) for z in np.arange(0.09, 0.211, 0.02)]
    rim = [sphere(x, y, z, 0.015) for x in (0.14, 0.16) for y in np.arange(0.09, 0.211, 0.02)
           for z in np.arange(0.09, 0.211, 0.02) if min(y, z) < 0.1 or max(y, z) > 0.2]
    cup = bottom + rim
    start, goal = np.array([0.27, 0.15, 0.15]), np.array([0.03, 0.15, 0.15])
    with pytest.raises(PlannerStalled, match=r"stalled at \(0\.\d{4}, 0\.1500, 0\.1500\) m"):
        plan_path_3d(start, goal, cup, settings)
    path = plan_path_3d(start, goal, cup, BOX)  # A* goes around
    check_path(path, start, goal)
    assert min_clearance(path, cup) >= BOX.clearance - 1e-9


def test_none_is_the_straight_line() -> None:
    settings = dataclasses.replace(BOX, algorithm="none")
    start, goal = np.array([0.01, 0.02, 0.03]), np.array([0.29, 0.11, 0.2])
    # the obstacle is ignored: no check
    path = plan_path_3d(start, goal, [sphere(0.15, 0.07, 0.11, 0.05)], settings)
    check_path(path, start, goal)
    direction = (goal - start) / np.linalg.norm(goal - start)
    off = (path - start) - ((path - start) @ direction)[:, None] * direction
    assert np.abs(off).max() < 1e-12
    steps = np.linalg.norm(np.diff(path, axis=0), axis=1)
    assert steps.max() <= H + 1e-12 and np.allclose(steps, steps[0])
    for algorithm in ("none", "astar", "descent"):
        same = plan_path_3d(start, start, [], dataclasses.replace(BOX, algorithm=algorithm))
        assert np.array_equal(same, start[None, :])


def test_resample_and_subdivide() -> None:
    path = np.array([[0, 0, 0], [0.1, 0, 0], [0.1, 0.05, 0.02]], dtype=float)
    r = resample_path_3d(path, 0.01)
    assert np.array_equal(r[0], path[0]) and np.array_equal(r[-1], path[-1])
    steps = np.linalg.norm(np.diff(r, axis=0), axis=1)
    assert steps.max() <= 0.01 + 1e-12
    assert path_length_3d(path) - 0.01 < steps.sum() < path_length_3d(path)  # chords cut the corner
    s = subdivide_path_3d(path, 0.01)
    assert path_length_3d(s) == pytest.approx(path_length_3d(path), rel=1e-12)
    assert any(np.array_equal(p, path[1]) for p in s)


# -- property test ---------------------------------------------------------------------------


SCENE_H = 0.015
SCENE = PlannerSettings(
    resolution=SCENE_H, workspace=(0.0, 0.3, 0.0, 0.3, 0.0, 0.3), clearance=0.01, influence=0.03
)
lattice = st.tuples(*[st.integers(1, 19)] * 3)
spheres = st.lists(
    st.tuples(st.floats(0.03, 0.27), st.floats(0.03, 0.27), st.floats(0.03, 0.27), st.floats(0.01, 0.06)),
    min_size=1, max_size=6,
)


@given(start=lattice, goal=lattice, scene=spheres, algorithm=st.sampled_from(["astar", "astar", "descent"]))
@hyp_settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
def test_random_sphere_scenes(start, goal, scene, algorithm) -> None:  # type: ignore[no-untyped-def]
    """Endpoints on the lattice of cell centres (so the first and last steps do not cut the
    clearance), at least ``clearance + h`` from every surface; a found path keeps the
    clearance everywhere; an endpoint inside an obstacle fails with NoPathFound."""
    settings = dataclasses.replace(SCENE, algorithm=algorithm)
    obstacles = [sphere(x, y, z, r) for x, y, z, r in scene]
    start, goal = SCENE_H * np.array(start, float), SCENE_H * np.array(goal, float)
    assume(not np.array_equal(start, goal))
    clear = min(min_clearance(p[None, :], obstacles) for p in (start, goal))
    if clear <= 0:
        with pytest.raises(NoPathFound, match="inside obstacle"):
            plan_path_3d(start, goal, obstacles, settings)
        return
    assume(clear >= settings.clearance + SCENE_H)
    try:
        path = plan_path_3d(start, goal, obstacles, settings)
    except (NoPathFound, PlannerStalled) as error:
        event(type(error).__name__)
        return
    event(f"{algorithm}: path found")
    check_path(path, start, goal)
    assert min_clearance(path, obstacles) >= settings.clearance - 1e-9


@given(scene=spheres, point=st.tuples(*[st.floats(0.01, 0.29)] * 3))
@hyp_settings(max_examples=15, deadline=None)
def test_endpoint_inside_random_sphere_raises(scene, point) -> None:  # type: ignore[no-untyped-def]
    obstacles = [sphere(x, y, z, r) for x, y, z, r in scene]
    inside = obstacles[0].center + 0.5 * obstacles[0].radius * np.array([1.0, 0.0, 0.0])
    with pytest.raises(NoPathFound, match="inside obstacle"):
        plan_path_3d(np.array(point), inside, obstacles, SCENE)
    with pytest.raises(NoPathFound, match="inside obstacle"):
        plan_path_3d(inside, np.array(point), obstacles, SCENE)
