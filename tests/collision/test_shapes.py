"""Obstacles of every shape: point distances against coal, link pairs against a reference
and finite differences, config validation, the planner's clearance, and damped runs."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

import fps_qp
from fps_qp.config import config_from_dict
from fps_qp.errors import ConfigError
from fps_qp.planning import plan_path
from fps_qp.planning.field import surface_distance
from fps_qp.planning.grid import Grid
from fps_qp.planning.settings import PlannerSettings
from fps_qp.robot import Robot
from fps_qp.scene import Obstacle
from fps_qp.shapes import ShapeDistances, _coal_point_distances, segment_clearance, signed_distance

CUBE_OBJ = """v -0.5 -0.5 -0.5
v 0.5 -0.5 -0.5
v 0.5 0.5 -0.5
v -0.5 0.5 -0.5
v -0.5 -0.5 0.5
v 0.5 -0.5 0.5
v 0.5 0.5 0.5
v -0.5 0.5 0.5
f 1 3 2
f 1 4 3
f 5 6 7
f 5 7 8
f 1 2 6
f 1 6 5
f 2 3 7
f 2 7 6
f 3 4 8
f 3 8 7
f 4 1 5
f 4 5 8
"""


@pytest.fixture(scope="module")
def cube_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("mesh") / "cube.obj"
    path.write_text(CUBE_OBJ)
    return str(path)


def _shapes(cube_file: str) -> dict[str, Obstacle]:
    """One obstacle of each exact shape, turned off the world axes, near the Panda's reach."""
    turn = np.array([0.2, -0.1, 0.3, 0.9])
    return {
        "box": Obstacle([0.45, 0.1, 0.4], 0.0, "box", size=[0.12, 0.08, 0.2], orientation=turn),
        "capsule": Obstacle([0.4, -0.2, 0.5], 0.04, "capsule", length=0.2, axis=[1, 1, 0.3]),
        "cylinder": Obstacle([0.3, 0.3, 0.4], 0.05, "cylinder", length=0.15, axis=[0.2, 1, 0]),
        "halfspace": Obstacle([0.0, 0.0, 0.1], 0.0, "halfspace", normal=[0.1, 0, 1]),
        "hull": Obstacle([0.5, -0.1, 0.2], 0.0, "mesh", file=cube_file, scale=0.1, orientation=turn, convex=True),
    }


SHAPE_NAMES = ["box", "capsule", "cylinder", "halfspace", "hull"]


@pytest.mark.parametrize("name", SHAPE_NAMES)
def test_point_distance_matches_coal(name, cube_file):
    """The closed forms against coal's signed distance of a point, outside and inside."""
    obstacle = _shapes(cube_file)[name]
    rng = np.random.default_rng(1)
    points = obstacle.center + rng.normal(scale=0.12, size=(300, 3))
    ours = signed_distance(obstacle, points)
    coal_distance = _coal_point_distances(obstacle, points)
    assert (ours < 0).any() and (ours > 0).any()
    np.testing.assert_allclose(ours, coal_distance, atol=1e-7)


def test_mesh_and_its_hull_match_the_box(cube_file):
    """A 10 cm cube read from a file is the 10 cm box: the hull everywhere, the mesh outside."""
    box = Obstacle([0.2, 0.1, 0.3], 0.0, "box", size=[0.1, 0.1, 0.1])
    hull = Obstacle([0.2, 0.1, 0.3], 0.0, "mesh", file=cube_file, scale=0.1, convex=True)
    mesh = Obstacle([0.2, 0.1, 0.3], 0.0, "mesh", file=cube_file, scale=0.1)
    points = box.center + np.random.default_rng(2).uniform(-0.2, 0.2, size=(200, 3))
    np.testing.assert_allclose(hull.clearance(points), box.clearance(points), atol=1e-7)
    outside = box.clearance(points) > 1e-3
    np.testing.assert_allclose(mesh.clearance(points)[outside], box.clearance(points)[outside], atol=1e-7)


def _capsule_reference(obstacle: Obstacle, a: np.ndarray, b: np.ndarray, radius: float) -> float:
    """Capsule-shape distance as the least signed distance along the segment minus the
    radius: the signed distance of a convex set is convex along a line (golden section)."""
    lo, hi, ratio = 0.0, 1.0, (np.sqrt(5) - 1) / 2
    f = lambda s: float(obstacle.clearance((a + s * (b - a))[None, :])[0])   # noqa: E731
    for _ in range(90):
        m1, m2 = hi - ratio * (hi - lo), lo + ratio * (hi - lo)
        if f(m1) < f(m2):
            hi = m2
        else:
            lo = m1
    return min(f(0.0), f(1.0), f(0.5 * (lo + hi))) - radius


@pytest.fixture(scope="module")
def panda() -> Robot:
    robot = Robot.from_example_robot_data("panda")
    robot.link_radii = np.full(robot.n, 0.04)
    return robot


@pytest.mark.parametrize("name", SHAPE_NAMES)
def test_link_pairs_match_reference_and_finite_differences(name, cube_file, panda):
    """Each pair's clearance against the reference (where positive), its witness point on the
    link, and ``-rows @ dq`` against central differences of the clearance."""
    obstacle = _shapes(cube_file)[name]
    distances = ShapeDistances([(3, obstacle)], panda.link_radii)
    rng = np.random.default_rng(5)
    checked = 0
    for _ in range(6):
        q = rng.uniform(panda.lower, panda.upper)
        state = panda.state(q)
        pairs = distances.pairs(state)
        assert pairs.obstacle.tolist() == [3] * panda.n
        points = state.joint_points
        for p in range(len(pairs)):
            i = pairs.link[p]
            if pairs.clearance[p] > 1e-4:
                ref = _capsule_reference(obstacle, points[i], points[i + 1], panda.link_radii[i])
                assert pairs.clearance[p] == pytest.approx(ref, abs=1e-7)
        rows = pairs.rows(state)
        h = 1e-6
        for k in range(panda.n):
            dq = np.zeros(panda.n)
            dq[k] = h
            plus, minus = distances.pairs(panda.state(q + dq)), distances.pairs(panda.state(q - dq))
            fd = (plus.clearance - minus.clearance) / (2 * h)
            smooth = np.abs(plus.clearance - 2 * pairs.clearance + minus.clearance) < 1e-8
            np.testing.assert_allclose(-rows[smooth, k], fd[smooth], atol=2e-5)
            checked += int(smooth.sum())
    assert checked > 150


def _base_config(obstacles: list[dict], **controller) -> dict:
    return {"robot": {"example_robot_data": "panda", "initial_q_deg": [0, -45, 0, -135, 0, 90, 45], "link_radii": [0.04]},
            "scene": {"goal": [0.45, 0.35, 0.30], "obstacles": obstacles, "obstacle_influence": 0.05},
            "planner": {"resolution": 0.02, "clearance": 0.06, "influence": 0.1},
            "controller": {"method": "wln", "solver": "daqp", "hard_joint_limits": True, **controller}}


@pytest.mark.parametrize("entry, key, words", [
    ({"shape": "box", "center": [0.4, 0, 0.3]}, "scene.obstacles[0].size", "a box needs size"),
    ({"shape": "box", "center": [0.4, 0], "size": [0.1, 0.1, 0.1]}, "scene.obstacles[0].center", "3 values"),
    ({"shape": "capsule", "center": [0.4, 0, 0.3], "radius": 0.05}, "scene.obstacles[0].length", "needs length"),
    ({"shape": "halfspace", "center": [0, 0, 0], "normal": [0, 0, 0]}, "scene.obstacles[0].normal", "zero vector"),
    ({"shape": "sphere", "center": [0.4, 0, 0.3], "radius": 0.05, "size": [1, 1, 1]}, "scene.obstacles[0].size",
     "takes no size"),
    ({"shape": "cylinder", "center": [0.4, 0], "radius": 0.05, "axis": [1, 0, 0]}, "scene.obstacles[0].axis",
     "vertical cylinder takes no axis"),
    ({"shape": "mesh", "center": [0.4, 0, 0.3], "file": "no_such.stl"}, "scene.obstacles[0].file", "not found"),
    ({"shape": "box", "center": [0.4, 0, 0.3], "size": [0.1, -1, 0.1]}, "scene.obstacles[0].size[1]", "> 0"),
])
def test_obstacle_entries_are_checked(entry, key, words):
    with pytest.raises(ConfigError) as err:
        config_from_dict(_base_config([entry]))
    assert err.value.key == key and words in str(err.value) and "\n" not in str(err.value)


def test_planar_task_refuses_the_new_shapes():
    from fps_qp.build import build_task_space, build_robot

    config = config_from_dict({"robot": {"planar_chain": {}}, "scene": {"goal": [0.0, 0.14], "obstacles": [
        {"shape": "cylinder", "center": [0.1, 0.1, 0], "radius": 0.01, "length": 0.1}]}})
    with pytest.raises(ConfigError, match="planar task takes vertical cylinders only"):
        build_task_space(config, build_robot(config))


@pytest.mark.parametrize("name", SHAPE_NAMES)
def test_planner_grid_and_path_keep_the_clearance(name, cube_file):
    """The grid's surface distance is the shape's own; a planned path keeps the planner's
    clearance from it on every segment."""
    obstacle = _shapes(cube_file)[name]
    grid = Grid(axes=(np.arange(-0.1, 0.7, 0.02), np.arange(-0.5, 0.5, 0.02), np.arange(0.0, 0.8, 0.02)), resolution=0.02)
    cells = np.stack(np.meshgrid(*grid.axes, indexing="ij"), axis=-1).reshape(-1, 3)
    np.testing.assert_allclose(surface_distance(grid, obstacle).reshape(-1), obstacle.clearance(cells))
    start, goal = obstacle.center + np.array([-0.25, -0.25, 0.25]), obstacle.center + np.array([0.25, 0.25, 0.25])
    if name == "halfspace":
        start, goal = np.array([0.3, -0.2, 0.2]), np.array([0.3, 0.3, 0.15])
    clearance = 0.03
    path = plan_path(start, goal, [obstacle], PlannerSettings(resolution=0.02, clearance=clearance, influence=0.06))
    for a, b in zip(path[:-1], path[1:]):
        assert segment_clearance(obstacle, a, b[None, :])[0] >= clearance - 1e-6


SHAPE_ENTRIES = {
    "box": lambda x, y, z, s: {"shape": "box", "center": [x, y, z], "size": [s, s, 2 * s]},
    "capsule": lambda x, y, z, s: {"shape": "capsule", "center": [x, y, z], "radius": s / 2, "length": 2 * s,
                                   "axis": [1, 0, 1]},
    "cylinder": lambda x, y, z, s: {"shape": "cylinder", "center": [x, y, z], "radius": s / 2, "length": 2 * s,
                                    "axis": [0, 1, 0]},
    "halfspace": lambda x, y, z, s: {"shape": "halfspace", "center": [0, 0, z - 0.2], "normal": [0, 0, 1]},
}

#: First-order tolerance of the dampers [m]: the clearance may undershoot the safety
#: distance by what the linearisation misses over one step. For a flat-sided shape that is
#: more than the curvature of a sphere: a link nearly parallel to a box face has its witness
#: point jump from one end to the other, and the damper bounds only the current one (seen:
#: 0.53 mm below a 10 mm safety distance for the hand at a box edge, one step, then recovered).
#: The miss grows with the step: at K = 10 1/s up to 0.53 mm was seen; at the default rule
#: (K = 0.5/dt, the tip pushed at the 0.5 m/s clip against a box it cannot pass) 1.0 mm,
#: against 0.39 mm at K = 10 in the same scene (box at (0.5, 0.25, 0.375), s = 0.0605).
DAMPER_TOLERANCE = {10.0: 1e-3, None: 1.5e-3}


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(shape=st.sampled_from(sorted(SHAPE_ENTRIES)), x=st.floats(0.35, 0.5), y=st.floats(0.1, 0.3),
       z=st.floats(0.3, 0.45), s=st.floats(0.04, 0.1), form=st.sampled_from(["step", "neo"]),
       gain=st.sampled_from([10.0, None]))
@example(shape="box", x=0.5, y=0.25, z=0.375, s=0.060546875, form="step", gain=None)
def test_dampers_keep_clearance_of_every_shape(tmp_path, shape, x, y, z, s, form, gain):
    """The straight line to the goal through a shape near the arm's sweep: with dampers the
    clearance stays >= safety distance (to first order) at every iteration, or the run ends
    cleanly with solver_failed (or stalls on the obstacle: budget)."""
    entry = SHAPE_ENTRIES[shape](x, y, z, s)
    # no soft obstacle task: the dampers alone keep the links off the shape
    config = config_from_dict({**_base_config([entry], obstacle_dampers=True, damper_form=form, safety_distance=0.01,
                                              damper_influence=0.05, max_iterations=500, gain=gain),
                               "weights": {"obstacle": 0.0}})
    config = config.replace({"planner.algorithm": "none"})
    try:
        result = fps_qp.run(config)
    except ConfigError as err:   # the start or the goal inside the shape
        assert "obstacle" in str(err) or "goal" in str(err)
        return
    if result.reason_code in ("start_in_collision", "goal_in_obstacle", "goal_unreachable"):
        return
    assert result.reason_code in (None, "solver_failed", "budget"), result.reason
    if result.min_clearance_m is not None and result.iterations:
        assert result.min_clearance_m >= 0.01 - DAMPER_TOLERANCE[gain]


@pytest.mark.parametrize("shape, where", [("box", (0.45, 0.2, 0.35, 0.07)), ("capsule", (0.45, 0.2, 0.35, 0.07)),
                                          ("cylinder", (0.45, 0.2, 0.35, 0.07)), ("halfspace", (0.4, 0.2, 0.465, 0.07))])
def test_dampers_are_what_keeps_the_links_off(shape, where):
    """Without the dampers (and without the soft obstacle task) the arm hits the shape on
    the straight line; with them it keeps the safety distance."""
    reasons, clearances = [], []
    for dampers in (False, True):
        config = config_from_dict({**_base_config([SHAPE_ENTRIES[shape](*where)], obstacle_dampers=dampers,
                                                  safety_distance=0.01, damper_influence=0.05, max_iterations=500),
                                   "weights": {"obstacle": 0.0}}).replace({"planner.algorithm": "none"})
        result = fps_qp.run(config)
        reasons.append(result.reason_code)
        clearances.append(result.min_clearance_m)
    assert reasons[0] == "collision"
    assert reasons[1] != "collision" and clearances[1] >= 0.01 - DAMPER_TOLERANCE[None]   # the default rule


def test_urdf_geometry_against_the_new_shapes(cube_file):
    """``robot.collision: urdf`` takes every shape: coal's distance of the Panda's primitives
    to each, rows against central differences."""
    from fps_qp.collision import ExactDistances

    robot = Robot.from_example_robot_data("panda_collision")
    shapes = list(_shapes(cube_file).values())
    exact = ExactDistances.from_robot(robot, shapes)
    q = np.radians([10, -30, 20, -120, 10, 100, 30])
    state = robot.state(q)
    pairs = exact.pairs(q)
    assert set(pairs.obstacle.tolist()) == set(range(len(shapes))) and np.all(np.isfinite(pairs.clearance))
    rows = pairs.rows(state)
    h = 1e-6
    for k in range(robot.n):
        dq = np.zeros(robot.n)
        dq[k] = h
        plus, minus = exact.pairs(q + dq).clearance, exact.pairs(q - dq).clearance
        smooth = np.abs(plus - 2 * pairs.clearance + minus) < 1e-8
        np.testing.assert_allclose(-rows[smooth, k], ((plus - minus) / (2 * h))[smooth], atol=2e-5)


def test_figures_draw_every_shape(cube_file):
    """The 3-D figure (and its top and side views) draws the new shapes as solids and the
    half-space as a plane cut to the view."""
    import matplotlib

    matplotlib.use("Agg")
    from fps_qp.plots.arm import arm_figure_3d

    robot = Robot.from_example_robot_data("panda")
    frames = [robot.state(np.radians(q)).joint_points for q in ([0, -45, 0, -135, 0, 90, 45], [0, 0, 0, -90, 0, 90, 45])]
    figure = arm_figure_3d(frames, list(_shapes(cube_file).values()), goal=np.array([0.45, 0.35, 0.3]))
    gids = {artist.get_gid() for ax in figure.axes for artist in [*ax.collections, *ax.patches]}
    assert {"obstacle-solid", "obstacle-plane"} <= gids
