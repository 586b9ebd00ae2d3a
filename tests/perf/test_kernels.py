"""The kinematics and geometry kernels against independent references, compiled and interpreted.

Each kernel of :mod:`fps_qp.robot` and :mod:`fps_qp.geometry` runs twice (the ``kernel_path``
fixture): compiled by numba, and as its own Python source (the path without numba). The
references are Pinocchio's placements (:meth:`Robot.state_reference`) and the numpy
restatements of :mod:`tests.reference`; where the arithmetic is the same operation for
operation the comparison is bit for bit. A last group checks where numba caches the kernels.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import fps_qp
from fps_qp import compiled, geometry, kinematics
from fps_qp.geometry import ObstaclePairs, first_self_collision, link_obstacle_pairs
from fps_qp.robot import Robot, bundled_urdf
from fps_qp.scene import Obstacle, Scene

from ..reference import first_self_collision_reference, link_obstacle_pairs_reference, rows_reference
from .conftest import interpret_kernels

_ROBOTS: dict[int, Robot] = {}


def chain(n: int) -> Robot:
    if n not in _ROBOTS:
        _ROBOTS[n] = Robot.planar_chain(n, 0.335 / n, 179.0)
    return _ROBOTS[n]


@pytest.fixture(scope="module")
def panda() -> Robot:
    return Robot.from_example_robot_data("panda")


def cylinders(rng: np.random.Generator, k: int) -> Scene:
    return Scene(goal=np.zeros(2), obstacles=tuple(Obstacle(rng.uniform(-0.3, 0.3, 2), rng.uniform(0.005, 0.05))
                                                   for _ in range(k)), obstacle_influence=0.04)


def mixed(rng: np.random.Generator, k: int, low=(-0.6, -0.6, -0.2), high=(0.6, 0.6, 1.0)) -> Scene:
    """Spheres and vertical cylinders."""
    obstacles = []
    for _ in range(k):
        if rng.random() < 0.6:
            obstacles.append(Obstacle(rng.uniform(low, high), rng.uniform(0.02, 0.15), "sphere"))
        else:
            obstacles.append(Obstacle(rng.uniform(low[:2], high[:2]), rng.uniform(0.02, 0.15)))
    return Scene(goal=np.zeros(3), obstacles=tuple(obstacles), obstacle_influence=0.05)


def assert_pairs_equal(got: ObstaclePairs, ref: ObstaclePairs) -> None:
    for name in ("link", "obstacle", "point", "normal", "clearance"):
        np.testing.assert_array_equal(getattr(got, name), getattr(ref, name), err_msg=name)


def assert_close(got: np.ndarray, ref: np.ndarray, rtol: float = 1e-13, err_msg: str = "") -> None:
    scale = max(float(np.abs(ref).max()) if ref.size else 0.0, 1.0)
    np.testing.assert_allclose(got, ref, rtol=rtol, atol=rtol * scale, err_msg=err_msg)


NON_PLANAR_URDF = """<robot name="twisted">
  <link name="base"/><link name="l1"/><link name="l2"/><link name="l3"/><link name="tip_link"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><origin xyz="0 0 0.1"/>
    <axis xyz="0 0 1"/><limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0.1 0 0"/>
    <axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
  <joint name="j3" type="revolute"><parent link="l2"/><child link="l3"/><origin xyz="0.1 0 0"/>
    <axis xyz="0 0 1"/><limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
  <joint name="tip" type="fixed"><parent link="l3"/><child link="tip_link"/><origin xyz="0.1 0 0"/></joint>
</robot>"""

RAISED_URDF = """<robot name="raised">
  <link name="base"/><link name="l1"/><link name="l2"/><link name="tip_link"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><origin xyz="0.01 0.02 0.3"/>
    <axis xyz="0 0 1"/><limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0.1 0.01 0.05"/>
    <axis xyz="0 0 1"/><limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
  <joint name="tip" type="fixed"><parent link="l2"/><child link="tip_link"/><origin xyz="0.1 0 0.02"/></joint>
</robot>"""


# -- kinematic state -----------------------------------------------------------------------------

@pytest.mark.parametrize("links", [1, 2, 3, 5, 20, 50])
def test_state_matches_pinocchio_placements(links: int, kernel_path: str) -> None:
    robot = chain(links)
    assert robot._parallel_axis is not None
    rng = np.random.default_rng(links)
    for _ in range(30):
        q = rng.uniform(robot.lower, robot.upper)
        fast, ref = robot.state(q), robot.state_reference(q)
        for name in ("q", "joint_points", "tip", "tip_jacobian", "jacobian_world", "support"):
            np.testing.assert_allclose(getattr(fast, name), getattr(ref, name), rtol=0, atol=1e-14, err_msg=name)


@pytest.mark.parametrize("urdf", ["planar_5link.urdf", "planar_20link.urdf", RAISED_URDF])
def test_state_of_other_parallel_axis_arms_matches_reference(urdf: str, kernel_path: str) -> None:
    robot = Robot.from_urdf(bundled_urdf(urdf)) if urdf.endswith(".urdf") else Robot.from_urdf_string(urdf)
    assert robot._parallel_axis is not None
    rng = np.random.default_rng(7)
    for _ in range(20):
        q = rng.uniform(robot.lower, robot.upper)
        fast, ref = robot.state(q), robot.state_reference(q)
        np.testing.assert_allclose(fast.joint_points, ref.joint_points, rtol=0, atol=1e-14)
        np.testing.assert_allclose(fast.tip_jacobian, ref.tip_jacobian, rtol=0, atol=1e-14)


def test_non_parallel_axes_use_the_reference_path() -> None:
    robot = Robot.from_urdf_string(NON_PLANAR_URDF)
    assert robot._parallel_axis is None
    q = np.array([0.3, -0.7, 1.1])
    np.testing.assert_array_equal(robot.state(q).joint_points, robot.state_reference(q).joint_points)


@pytest.mark.parametrize("arm", ["panda", "ur5"])
def test_state_of_3d_arms_is_the_reference_bit_for_bit(arm: str, kernel_path: str) -> None:
    """The kernel's tip Jacobian is the numpy shift's sums in the same order, and the
    origins are Pinocchio's placements: every array equal, not just close."""
    robot = Robot.from_example_robot_data(arm)
    assert robot._parallel_axis is None
    rng = np.random.default_rng(3)
    lo, hi = np.maximum(robot.lower, -np.pi), np.minimum(robot.upper, np.pi)
    for _ in range(25):
        q = rng.uniform(lo, hi)
        fast, ref = robot.state(q), robot.state_reference(q)
        for name in ("q", "joint_points", "tip", "tip_jacobian", "jacobian_world", "tip_rotation"):
            np.testing.assert_array_equal(getattr(fast, name), getattr(ref, name), err_msg=name)


def test_state_does_not_alias_the_callers_q() -> None:
    robot = chain(5)
    q = np.full(5, 0.1)
    state = robot.state(q)
    q[:] = 9.0
    assert np.all(state.q == 0.1)


# -- link-obstacle pairs -------------------------------------------------------------------------

def test_planar_pairs_match_the_reference_bit_for_bit(kernel_path: str) -> None:
    rng = np.random.default_rng(0)
    for _ in range(300):
        robot = chain(int(rng.integers(1, 21)))
        scene = cylinders(rng, int(rng.integers(0, 7)))
        state = robot.state(rng.uniform(robot.lower, robot.upper))
        pairs = link_obstacle_pairs(state, scene)
        assert_pairs_equal(pairs, link_obstacle_pairs_reference(state, scene))
        # A cylinder's distance is measured in the plane: the normal has no z.
        assert np.all(pairs.normal[:, 2] == 0.0)


def test_3d_pairs_match_the_reference_bit_for_bit(panda: Robot, kernel_path: str) -> None:
    rng = np.random.default_rng(30)
    for _ in range(150):
        state = panda.state(rng.uniform(panda.lower, panda.upper))
        scene = mixed(rng, int(rng.integers(0, 6)))
        choice = rng.integers(0, 3)
        radii = None if choice == 0 else (np.zeros(panda.n) if choice == 1 else rng.uniform(0.0, 0.1, panda.n))
        pairs = link_obstacle_pairs(state, scene, radii)
        assert_pairs_equal(pairs, link_obstacle_pairs_reference(state, scene, radii))
        cylinder = ~scene.spheres[pairs.obstacle] if len(pairs) else np.zeros(0, bool)
        assert np.all(pairs.normal[cylinder, 2] == 0.0)


def pairs_one_at_a_time(state, scene: Scene, link_radii: np.ndarray | None) -> ObstaclePairs:
    """The formula of the pairs, one (link, obstacle) pair at a time with np.dot."""
    pts = state.joint_points
    link, obstacle, point, normal, clearance = [], [], [], [], []
    for i in range(pts.shape[0] - 1):
        s, d = pts[i], pts[i + 1] - pts[i]
        for j, o in enumerate(scene.obstacles):
            w = np.array([1.0, 1.0, 1.0 if o.is_sphere else 0.0])
            c = np.zeros(3)
            c[:o.center.size] = o.center
            t = min(max(np.dot(w * (c - s), d) / max(np.dot(w * d, d), 1e-300), 0.0), 1.0)
            p = s + t * d
            off = w * (p - c)
            dist = float(np.sqrt(np.dot(off, off)))
            link.append(i)
            obstacle.append(j)
            point.append(p)
            normal.append(off / max(dist, 1e-300))
            clearance.append(dist - o.radius - (0.0 if link_radii is None else link_radii[i]))
    return ObstaclePairs(np.array(link, dtype=int), np.array(obstacle, dtype=int), np.array(point).reshape(-1, 3),
                         np.array(normal).reshape(-1, 3), np.array(clearance))


def test_3d_pairs_match_the_per_pair_formula(panda: Robot, kernel_path: str) -> None:
    rng = np.random.default_rng(31)
    for _ in range(100):
        state = panda.state(rng.uniform(panda.lower, panda.upper))
        scene = mixed(rng, int(rng.integers(0, 6)))
        radii = None if rng.random() < 0.3 else rng.uniform(0.0, 0.1, panda.n)
        got, ref = link_obstacle_pairs(state, scene, radii), pairs_one_at_a_time(state, scene, radii)
        np.testing.assert_array_equal(got.link, ref.link)
        np.testing.assert_array_equal(got.obstacle, ref.obstacle)
        for name in ("point", "normal", "clearance"):
            assert_close(getattr(got, name), getattr(ref, name), rtol=1e-14, err_msg=name)


def test_pairs_are_the_closest_points_by_brute_force(kernel_path: str) -> None:
    """Independent of the formula: sample each link densely and measure every obstacle."""
    rng = np.random.default_rng(1)
    fractions = np.linspace(0.0, 1.0, 2001)
    raised = Robot.from_urdf_string(RAISED_URDF)
    for robot, make_scene in [(chain(5), cylinders), (raised, mixed), (chain(8), mixed)]:
        for _ in range(20):
            state = robot.state(rng.uniform(robot.lower, robot.upper))
            scene = make_scene(rng, 4)
            radii = rng.uniform(0.0, 0.02, robot.n)
            pairs = link_obstacle_pairs(state, scene, radii)
            starts, ends = state.link_starts, state.link_ends
            for p in range(len(pairs)):
                i, obstacle = pairs.link[p], scene.obstacles[pairs.obstacle[p]]
                samples = starts[i] + fractions[:, None] * (ends[i] - starts[i])
                brute = obstacle.clearance(samples).min() - radii[i]
                at_point = obstacle.clearance(pairs.point[p][None, :])[0] - radii[i]
                assert abs(at_point - pairs.clearance[p]) < 1e-12
                assert pairs.clearance[p] <= brute + 1e-12
                # The distance changes at most as fast as the point moves: half a sample step.
                assert brute - pairs.clearance[p] <= 0.5 * np.linalg.norm(ends[i] - starts[i]) / 2000 + 1e-12


def test_pairs_follow_a_changed_scene(panda: Robot, kernel_path: str) -> None:
    planar = chain(5).state(np.zeros(5))
    a = Scene(goal=np.zeros(2), obstacles=(Obstacle([0.1, 0.05], 0.01),))
    b = Scene(goal=np.zeros(3), obstacles=(Obstacle([0.2, -0.05], 0.02), Obstacle([0.0, 0.3, 0.1], 0.01, "sphere")))
    state = panda.state(np.zeros(panda.n))
    radii = np.full(panda.n, 0.06)
    for scene in (a, b, a, b):
        assert_pairs_equal(link_obstacle_pairs(planar, scene), link_obstacle_pairs_reference(planar, scene))
        assert_pairs_equal(link_obstacle_pairs(state, scene, radii), link_obstacle_pairs_reference(state, scene, radii))


def test_no_obstacles_no_pairs(panda: Robot) -> None:
    state = panda.state(np.zeros(panda.n))
    pairs = link_obstacle_pairs(state, Scene(goal=np.zeros(3)), None)
    assert len(pairs) == 0 and pairs.point.shape == (0, 3)
    assert pairs.rows(state).shape == (0, panda.n)


# -- obstacle rows -------------------------------------------------------------------------------

def test_rows_match_the_point_jacobian_einsum(panda: Robot, kernel_path: str) -> None:
    rng = np.random.default_rng(32)
    cases = [(chain(int(rng.integers(1, 21))), cylinders) for _ in range(60)] + [(panda, mixed)] * 60
    for robot, make_scene in cases:
        state = robot.state(rng.uniform(robot.lower, robot.upper))
        pairs = link_obstacle_pairs(state, make_scene(rng, int(rng.integers(1, 6))), rng.uniform(0.0, 0.1, robot.n))
        index = np.flatnonzero(rng.random(len(pairs)) < 0.5)
        assert_close(pairs.rows(state), rows_reference(pairs, state), err_msg="rows")
        assert_close(pairs.rows_of(index, state), rows_reference(pairs, state, index), err_msg="subset")
        mask = np.zeros(len(pairs), dtype=bool)
        mask[index] = True
        np.testing.assert_array_equal(pairs.rows_of(mask, state), pairs.select(mask).rows(state))
        np.testing.assert_array_equal(pairs.rows_of(index[::-1], state), pairs.rows(state)[index[::-1]])
        # A joint that does not move a link contributes a zero column.
        assert np.all(pairs.rows(state)[~state.support[pairs.link]] == 0.0)
    assert pairs.rows_of(np.zeros(0, dtype=int), state).shape == (0, panda.n)


def test_planar_rows_are_the_two_row_formula_bit_for_bit(kernel_path: str) -> None:
    """A planar arm among cylinders: the z terms add exact zeros to -(nx jx + ny jy)."""
    rng = np.random.default_rng(5)
    for _ in range(100):
        robot = chain(int(rng.integers(1, 21)))
        state = robot.state(rng.uniform(robot.lower, robot.upper))
        pairs = link_obstacle_pairs(state, cylinders(rng, int(rng.integers(1, 6))))
        jac = state.point_jacobians(pairs.point, pairs.link)
        planar = -(pairs.normal[:, 0:1] * jac[:, 0] + pairs.normal[:, 1:2] * jac[:, 1])
        np.testing.assert_array_equal(pairs.rows(state), planar)


# -- self-collision ------------------------------------------------------------------------------

def folded_configurations(n: int, rng: np.random.Generator, count: int) -> list[np.ndarray]:
    """Configurations at multiples of 90 and 180 degrees: links that touch or overlap exactly."""
    steps = np.radians([0.0, 90.0, -90.0, 178.0, -178.0, 179.0])
    return [rng.choice(steps, n) for _ in range(count)]


@pytest.mark.parametrize("links", [3, 4, 5, 8, 20])
def test_self_collision_of_planar_chains_matches_every_pair_distance(links: int, kernel_path: str) -> None:
    robot = chain(links)
    rng = np.random.default_rng(links)
    hits = 0
    for q in [rng.uniform(robot.lower, robot.upper) for _ in range(200)] + folded_configurations(links, rng, 200):
        points = robot.state(q).joint_points
        got = first_self_collision(points[:-1], points[1:])
        assert got == first_self_collision_reference(points[:-1], points[1:], geometry.SELF_CONTACT_DISTANCE)
        hits += got is not None
    assert hits > 0   # the comparison saw self-collisions, not only clear configurations


def test_self_collision_in_3d_matches_every_pair_distance(kernel_path: str) -> None:
    rng = np.random.default_rng(3)
    for _ in range(500):
        n = int(rng.integers(1, 12))
        pts = np.cumsum(rng.normal(0, 0.1, (n + 1, 3)), axis=0)
        if rng.random() < 0.3:
            pts[:, 2] = 0.0
        if rng.random() < 0.3:   # snap to a grid: exact touches and collinear overlaps
            pts = np.round(pts * 10) / 10
        contact = float(rng.choice([geometry.SELF_CONTACT_DISTANCE, 0.02]))
        assert first_self_collision(pts[:-1], pts[1:], contact) == \
            first_self_collision_reference(pts[:-1], pts[1:], contact)


# -- compiled and interpreted are the same code ---------------------------------------------------

@pytest.mark.skipif(not compiled.COMPILED, reason="numba not installed (or FPS_QP_NUMBA=0): nothing compiled")
def test_compiled_kernels_give_their_python_source_bit_for_bit(panda: Robot, monkeypatch) -> None:
    rng = np.random.default_rng(40)
    cases = []
    for _ in range(40):
        for robot, scene in [(chain(int(rng.integers(1, 21))), cylinders(rng, 4)), (panda, mixed(rng, 4))]:
            q = rng.uniform(robot.lower, robot.upper)
            cases.append((robot, q, scene, rng.uniform(0.0, 0.05, robot.n)))

    def evaluate():
        out = []
        for robot, q, scene, radii in cases:
            state = robot.state(q)
            pairs = link_obstacle_pairs(state, scene, radii)
            pts = state.joint_points
            out.append((state.joint_points, state.tip_jacobian, pairs.point, pairs.normal, pairs.clearance,
                        pairs.rows(state), first_self_collision(pts[:-1], pts[1:], 0.05)))
        return out

    fast = evaluate()
    with monkeypatch.context() as m:
        interpret_kernels(m, geometry, kinematics)
        assert not hasattr(geometry.rows_kernel, "py_func")
        slow = evaluate()
    for a, b in zip(fast, slow):
        for x, y in zip(a[:-1], b[:-1]):
            np.testing.assert_array_equal(x, y)
        assert a[-1] == b[-1]


# -- where the compiled kernels are cached -------------------------------------------------------

_CACHE_SCRIPT = textwrap.dedent("""
    import sys
    import numpy as np
    sys.path.insert(0, sys.argv[1])
    from fps_qp.geometry import first_self_collision
    import outside
    pts = np.cumsum(np.ones((6, 3)), axis=0)
    first_self_collision(pts[:-1], pts[1:])
    outside.twice(np.ones(3))
""")


def _run_cache_script(tmp_path: Path, **env: str) -> None:
    (tmp_path / "outside").mkdir()
    (tmp_path / "outside" / "__init__.py").write_text(
        "import numba\n\n@numba.njit(cache=True)\ndef twice(x):\n    return 2 * x\n")
    environ = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "FPS_QP_NUMBA", "XDG_CACHE_HOME")}
    environ.update(env)
    subprocess.run([sys.executable, "-c", _CACHE_SCRIPT, str(tmp_path)], env=environ, check=True, timeout=600)


def _numba_files(root: Path) -> set[Path]:
    return {p for pattern in ("*.nbi", "*.nbc") for p in root.rglob(pattern)}


@pytest.mark.skipif(not compiled.COMPILED, reason="numba not installed (or FPS_QP_NUMBA=0): nothing compiled")
def test_kernels_are_cached_in_the_user_cache_not_the_source_tree(tmp_path: Path) -> None:
    package = Path(fps_qp.__file__).resolve().parent
    before = _numba_files(package)
    _run_cache_script(tmp_path, XDG_CACHE_HOME=str(tmp_path / "cache"))
    assert _numba_files(package) == before   # nothing written next to fps-qp's source
    cached = {p.name for p in _numba_files(tmp_path / "cache" / "fps-qp" / "numba")}
    assert any(name.startswith("geometry._self_collision_kernel") and name.endswith(".nbi") for name in cached)
    assert any(name.startswith("geometry._segment_distance") for name in cached)   # called from a kernel
    # A function of another package is cached where numba always put it, beside its source.
    assert any(p.name.startswith("__init__.twice") for p in _numba_files(tmp_path / "outside" / "__pycache__"))
    assert not any(name.startswith("__init__.twice") for name in cached)


@pytest.mark.skipif(not compiled.COMPILED, reason="numba not installed (or FPS_QP_NUMBA=0): nothing compiled")
def test_numba_cache_dir_overrides_the_user_cache(tmp_path: Path) -> None:
    package = Path(fps_qp.__file__).resolve().parent
    before = _numba_files(package)
    _run_cache_script(tmp_path, XDG_CACHE_HOME=str(tmp_path / "cache"), NUMBA_CACHE_DIR=str(tmp_path / "numba"))
    assert _numba_files(package) == before
    assert not (tmp_path / "cache" / "fps-qp").exists()
    assert any(p.name.startswith("geometry._self_collision_kernel") for p in _numba_files(tmp_path / "numba"))


def test_cache_dir_follows_xdg(monkeypatch, tmp_path: Path) -> None:
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert compiled.cache_dir() == tmp_path / "fps-qp" / "numba"
    monkeypatch.delenv("XDG_CACHE_HOME")
    assert compiled.cache_dir() == Path.home() / ".cache" / "fps-qp" / "numba"


def test_pinocchio_arrays_are_read_through_live_views() -> None:
    """The bulk path is the one taken (one strided view of every joint placement), and its
    fallbacks (placements one by one; no views at all) give the same state bit for bit."""
    robot = Robot.from_example_robot_data("panda")
    assert robot._views is not None and robot._views[3] is not None
    assert robot._views[3].shape == (robot.n, 3) and not robot._views[3].flags.writeable
    q = np.linspace(-0.5, 0.5, robot.n)
    bulk = robot.state(q)
    views = robot._views
    try:
        robot._views = views[:3] + (None,)
        one_by_one = robot.state(q)
        robot._views = None
        reference_path = robot.state(q)
    finally:
        robot._views = views
    for name in ("joint_points", "tip", "tip_jacobian", "jacobian_world", "tip_rotation"):
        np.testing.assert_array_equal(getattr(one_by_one, name), getattr(bulk, name), err_msg=name)
        np.testing.assert_array_equal(getattr(reference_path, name), getattr(bulk, name), err_msg=name)
    assert bulk.jacobian_world.flags.f_contiguous   # Pinocchio's layout, as before


def test_a_copied_robot_reads_its_own_pinocchio_data() -> None:
    import copy
    import pickle

    robot = Robot.from_example_robot_data("ur5")
    q = np.linspace(-1.0, 1.0, robot.n)
    for twin in (copy.deepcopy(robot), pickle.loads(pickle.dumps(robot))):
        assert twin._views[0].__array_interface__["data"][0] != robot._views[0].__array_interface__["data"][0]
        np.testing.assert_array_equal(twin.state(q).joint_points, robot.state_reference(q).joint_points)
        np.testing.assert_array_equal(twin.state(q).tip_jacobian, robot.state_reference(q).tip_jacobian)
