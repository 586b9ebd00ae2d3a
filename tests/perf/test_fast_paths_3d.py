"""The 3-D fast paths (link capsules against spheres and vertical cylinders) against references.

``link_obstacle_pairs_3d`` (compiled kernel, or numpy on (n, k, 3) arrays) is compared with a
straightforward per-pair re-implementation of its formula, and ``ObstaclePairs.rows_of`` /
``rows`` with ``task_rows=(0, 1, 2)`` (compiled kernel, or numpy per component) with the
einsum of the normals and ``state.point_jacobians``, on random Panda configurations, once
with the compiled kernels and once without.
"""

from __future__ import annotations

import numpy as np
import pytest

from fps_qp.geometry import ObstaclePairs, link_obstacle_pairs, link_obstacle_pairs_3d
from fps_qp.robot import Robot
from fps_qp.scene import Obstacle, Scene

RTOL = 1e-14


@pytest.fixture(scope="module")
def panda() -> Robot:
    return Robot.from_example_robot_data("panda")


def random_scene(rng: np.random.Generator, k: int) -> Scene:
    """Spheres and vertical cylinders around the Panda's workspace."""
    obstacles = []
    for _ in range(k):
        if rng.random() < 0.6:
            obstacles.append(Obstacle(rng.uniform([-0.6, -0.6, 0.0], [0.6, 0.6, 1.0]), rng.uniform(0.02, 0.15), "sphere"))
        else:
            obstacles.append(Obstacle(rng.uniform(-0.6, 0.6, 2), rng.uniform(0.02, 0.15)))
    return Scene(goal=np.zeros(3), obstacles=tuple(obstacles), obstacle_influence=0.05)


def pairs_reference(state, scene: Scene, link_radii: np.ndarray | None) -> ObstaclePairs:
    """The formula of link_obstacle_pairs_3d, one (link, obstacle) pair at a time."""
    pts = state.joint_points
    n, k = pts.shape[0] - 1, len(scene.obstacles)
    link, obstacle, point, normal, clearance = [], [], [], [], []
    for i in range(n):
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


def rows_reference(pairs: ObstaclePairs, state, index: np.ndarray) -> np.ndarray:
    """``-n^T J(point)`` by einsum on ``state.point_jacobians`` (the original ``rows``)."""
    n = state.q.size
    if not index.size:
        return np.zeros((0, n))
    jac = state.point_jacobians(pairs.point[index], pairs.link[index])
    return -np.einsum("pi,pin->pn", pairs.normal[index], jac)


def assert_close(got: np.ndarray, ref: np.ndarray, name: str) -> None:
    scale = max(float(np.abs(ref).max()) if ref.size else 0.0, 1.0)
    np.testing.assert_allclose(got, ref, rtol=RTOL, atol=RTOL * scale, err_msg=name)


def configurations(robot: Robot, rng: np.random.Generator, count: int) -> list[np.ndarray]:
    return [rng.uniform(robot.lower, robot.upper) for _ in range(count)]


def test_pairs_3d_match_the_per_pair_formula(panda: Robot, kernel_path: str) -> None:
    rng = np.random.default_rng(30)
    for q in configurations(panda, rng, 150):
        state = panda.state(q)
        scene = random_scene(rng, int(rng.integers(0, 6)))
        choice = rng.integers(0, 3)
        radii = None if choice == 0 else (np.zeros(panda.n) if choice == 1 else rng.uniform(0.0, 0.1, panda.n))
        fast, ref = link_obstacle_pairs_3d(state, scene, radii), pairs_reference(state, scene, radii)
        np.testing.assert_array_equal(fast.link, ref.link)
        np.testing.assert_array_equal(fast.obstacle, ref.obstacle)
        for name in ("point", "normal", "clearance"):
            assert_close(getattr(fast, name), getattr(ref, name), name)
        # Cylinders: the normal stays in the plane.
        cyl = ~scene.spheres[fast.obstacle] if len(fast) else np.zeros(0, bool)
        assert np.all(fast.normal[cyl, 2] == 0.0)


def test_pairs_3d_numpy_and_compiled_agree(panda: Robot, monkeypatch) -> None:
    from fps_qp import geometry

    if not geometry.COMPILED:
        pytest.skip("numba not installed (or FPS_QP_NUMBA=0): no compiled kernels")
    rng = np.random.default_rng(31)
    for q in configurations(panda, rng, 100):
        state = panda.state(q)
        scene = random_scene(rng, int(rng.integers(1, 6)))
        radii = rng.uniform(0.0, 0.1, panda.n) if rng.random() < 0.7 else None
        compiled = link_obstacle_pairs_3d(state, scene, radii)
        with monkeypatch.context() as m:
            m.setattr(geometry, "COMPILED", False)
            plain = link_obstacle_pairs_3d(state, scene, radii)
        for name in ("link", "obstacle", "point", "normal", "clearance"):
            np.testing.assert_array_equal(getattr(compiled, name), getattr(plain, name), err_msg=name)


def test_pairs_3d_follow_a_changed_scene(panda: Robot, kernel_path: str) -> None:
    state = panda.state(np.zeros(panda.n))
    a = Scene(goal=np.zeros(3), obstacles=(Obstacle([0.3, 0.1, 0.5], 0.05, "sphere"),))
    b = Scene(goal=np.zeros(3), obstacles=(Obstacle([0.2, -0.1], 0.04), Obstacle([0.0, 0.3, 0.2], 0.02, "sphere")))
    radii = np.full(panda.n, 0.06)
    for scene in (a, b, a, b):
        assert_close(link_obstacle_pairs_3d(state, scene, radii).clearance,
                     pairs_reference(state, scene, radii).clearance, "clearance")


def test_rows_3d_match_point_jacobian_einsum(panda: Robot, kernel_path: str) -> None:
    rng = np.random.default_rng(32)
    for q in configurations(panda, rng, 150):
        state = panda.state(q)
        scene = random_scene(rng, int(rng.integers(1, 6)))
        pairs = link_obstacle_pairs(state, scene, rng.uniform(0.0, 0.1, panda.n))
        everything = np.arange(len(pairs))
        index = np.flatnonzero(rng.random(len(pairs)) < 0.5)
        assert_close(pairs.rows(state, (0, 1, 2)), rows_reference(pairs, state, everything), "rows")
        assert_close(pairs.rows_of(everything, state, (0, 1, 2)), rows_reference(pairs, state, everything), "all")
        assert_close(pairs.rows_of(index, state, (0, 1, 2)), rows_reference(pairs, state, index), "subset")
        assert_close(pairs.rows_of(index, state, [0, 1, 2]), pairs.select(index).rows(state, (0, 1, 2)), "select")


def test_rows_3d_numpy_and_compiled_agree(panda: Robot, monkeypatch) -> None:
    from fps_qp import geometry

    if not geometry.COMPILED:
        pytest.skip("numba not installed (or FPS_QP_NUMBA=0): no compiled kernels")
    rng = np.random.default_rng(33)
    for q in configurations(panda, rng, 100):
        state = panda.state(q)
        pairs = link_obstacle_pairs(state, random_scene(rng, int(rng.integers(1, 6))), np.full(panda.n, 0.06))
        index = np.flatnonzero(rng.random(len(pairs)) < 0.6)
        compiled = pairs.rows_of(index, state, (0, 1, 2))
        with monkeypatch.context() as m:
            m.setattr(geometry, "COMPILED", False)
            plain = pairs.rows_of(index, state, (0, 1, 2))
        assert_close(compiled, plain, "rows")


def test_rows_3d_edge_cases(panda: Robot, kernel_path: str) -> None:
    state = panda.state(np.zeros(panda.n))
    none = link_obstacle_pairs_3d(state, Scene(goal=np.zeros(3)), None)
    assert none.rows(state, (0, 1, 2)).shape == (0, panda.n)
    pairs = link_obstacle_pairs_3d(state, Scene(goal=np.zeros(3), obstacles=(Obstacle([0.3, 0.0, 0.4], 0.05, "sphere"),)),
                                   np.full(panda.n, 0.06))
    assert pairs.rows_of(np.zeros(0, dtype=int), state, (0, 1, 2)).shape == (0, panda.n)
    mask = np.zeros(len(pairs), dtype=bool)
    mask[[1, 4]] = True
    assert_close(pairs.rows_of(mask, state, (0, 1, 2)), rows_reference(pairs, state, np.flatnonzero(mask)), "mask")
    # A joint that does not move a link contributes a zero column.
    rows = pairs.rows(state, (0, 1, 2))
    assert np.all(rows[~state.support[pairs.link]] == 0.0)
