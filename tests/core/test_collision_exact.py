"""Exact link-obstacle distances (fps_qp.collision): the ObstaclePairs contract against
finite differences, closed forms, penetration and loading errors."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from fps_qp.collision import coal

from fps_qp.collision import (ExactDistances, chain_lock, check_same_joints, erd_package_dir,
                              load_collision_model)
from fps_qp.errors import UrdfError
from fps_qp.geometry import ObstaclePairs
from fps_qp.robot import Robot
from fps_qp.scene import Obstacle
from fps_qp.urdf import planar_chain_urdf

PKG = erd_package_dir()
pytestmark = pytest.mark.skipif(PKG is None, reason="example-robot-data is not installed")
ROBOTS = (PKG / "example-robot-data" / "robots") if PKG is not None else Path("/nonexistent")

ARMS = {
    "panda-meshes": ("panda_description/urdf/panda.urdf", "panda_hand_tcp"),
    "panda-primitives": ("panda_description/urdf/panda_collision.urdf", "panda_hand_tcp"),
    "ur5": ("ur_description/urdf/ur5_robot.urdf", "tool0"),
    "panda-hulls": ("panda_description/urdf/panda.urdf", "panda_hand_tcp"),   # convex_hulls=True
}

H = 1e-6          # finite-difference step [rad]
RTOL = 1e-3
ATOL = 2e-5       # FD noise: GJK tolerance (1e-11 m) / H, with margin


class Arm:
    """A Robot, its collision model and a way to build ExactDistances for any obstacles."""

    def __init__(self, key: str) -> None:
        rel, ee = ARMS[key]
        self.path = ROBOTS / rel
        self.robot = Robot.from_urdf(self.path, ee)
        full = pin.buildModelFromUrdf(str(self.path))
        to_lock, q_ref = chain_lock(full, ee)
        self.model, self.geom = load_collision_model(self.path, full, to_lock, q_ref, [PKG],
                                                     convex_hulls=key.endswith("hulls"))

    def exact(self, obstacles) -> ExactDistances:
        return ExactDistances(self.model, self.geom, obstacles)

    def random_q(self, rng: np.random.Generator, spread: float = 0.8) -> np.ndarray:
        lo, hi = self.robot.lower, self.robot.upper
        mid = 0.5 * (lo + hi)
        return mid + spread * 0.5 * (hi - lo) * rng.uniform(-1, 1, size=self.robot.n)


_ARMS: dict[str, Arm] = {}


def arm_of(key: str) -> Arm:
    if key not in _ARMS:
        _ARMS[key] = Arm(key)
    return _ARMS[key]


def place_near(arm: Arm, q: np.ndarray, rng: np.random.Generator, shape: str, gap: float,
               radius: float) -> Obstacle:
    """An obstacle whose surface is ``gap`` from the arm's outermost point in a random direction.

    A small probe far away in that direction finds the witness point ``w`` and normal ``n`` of
    the arm; the obstacle goes at ``w - n (radius + gap)``, on the probe's side.
    """
    state = arm.robot.state(q)
    centre = state.joint_points.mean(axis=0)
    u = rng.normal(size=3)
    if shape == "cylinder":
        u[2] = 0.0
    u /= np.linalg.norm(u)
    far = centre + 3.0 * u
    probe = Obstacle(far[:2], 0.01, "cylinder") if shape == "cylinder" else Obstacle(far, 0.01, "sphere")
    pairs = arm.exact([probe]).pairs(q)
    i = int(np.argmin(pairs.clearance))
    c = pairs.point[i] - pairs.normal[i] * (radius + gap)
    return Obstacle(c[:2], radius, "cylinder") if shape == "cylinder" else Obstacle(c, radius, "sphere")


def scenario(arm: Arm, seed: int) -> tuple[np.ndarray, list[Obstacle]]:
    """A configuration and 2 spheres + 1 cylinder 5-15 cm from the arm (no pair closer than 2 cm)."""
    rng = np.random.default_rng(seed)
    for _ in range(50):
        q = arm.random_q(rng)
        obstacles = [place_near(arm, q, rng, "sphere", rng.uniform(0.05, 0.15), rng.uniform(0.03, 0.08)),
                     place_near(arm, q, rng, "sphere", rng.uniform(0.05, 0.15), rng.uniform(0.03, 0.08)),
                     place_near(arm, q, rng, "cylinder", rng.uniform(0.05, 0.15), rng.uniform(0.03, 0.08))]
        if arm.exact(obstacles).pairs(q).clearance.min() > 0.02:
            return q, obstacles
    raise AssertionError("no scenario found")


def fd_check(arm: Arm, exact: ExactDistances, q: np.ndarray, qdot: np.ndarray,
             pairs: ObstaclePairs | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(finite-difference clearance rate, -rows @ qdot, mask of the pairs where FD is valid).

    ``pairs`` (default: ``exact.pairs(q)``) is what the rows are built from, so that a
    corrupted copy can be checked too. Pairs whose witness point jumps over the step (another
    feature becomes the closest) are masked out.
    """
    if pairs is None:
        pairs = exact.pairs(q)
    rows = pairs.rows(arm.robot.state(q))
    plus, minus = exact.pairs(q + H * qdot), exact.pairs(q - H * qdot)
    fd = (plus.clearance - minus.clearance) / (2 * H)
    smooth = np.linalg.norm(plus.point - minus.point, axis=1) < 1e3 * H
    return fd, -rows @ qdot, smooth


# -- loading ----------------------------------------------------------------------------------

def test_erd_package_dir_resolves_meshes() -> None:
    assert PKG is not None and (PKG / "example-robot-data" / "robots" / "panda_description").is_dir()


@pytest.mark.parametrize("key", list(ARMS))
def test_reduced_collision_model_has_the_robots_joints(key: str) -> None:
    arm = arm_of(key)
    check_same_joints(arm.model, arm.robot.model)          # raises on any difference
    assert arm.model.nq == arm.robot.n
    exact = arm.exact([Obstacle([1.0, 0.0, 0.5], 0.05, "sphere")])
    assert len(exact) == len(exact.objects) > 0
    assert set(exact.link) <= set(range(arm.robot.n))
    # Every geometry on a moving joint is paired, base geometry is not.
    moving = [g.name for g in arm.geom.geometryObjects if g.parentJoint > 0]
    assert sorted(exact.objects) == sorted(moving)
    assert not any(g.parentJoint == 0 and g.name in exact.objects for g in arm.geom.geometryObjects)
    assert np.all(np.diff(exact.link) >= 0)                   # link-major


def test_panda_finger_geometry_follows_the_last_link() -> None:
    arm = arm_of("panda-meshes")
    fingers = [g for g in arm.geom.geometryObjects if "finger" in g.name]
    assert fingers and all(g.parentJoint == arm.robot.n for g in fingers)   # locked onto joint 7


def test_check_same_joints_refuses_another_chain() -> None:
    with pytest.raises(UrdfError, match="differ"):
        check_same_joints(arm_of("ur5").model, arm_of("panda-meshes").robot.model)


def test_from_robot_matches_explicit_construction() -> None:
    arm = arm_of("panda-primitives")
    obstacles = [Obstacle([0.5, 0.1, 0.4], 0.05, "sphere"), Obstacle([0.2, -0.4], 0.04, "cylinder")]
    a = ExactDistances.from_robot(arm.robot, obstacles).pairs(np.zeros(7) + 0.3)
    b = arm.exact(obstacles).pairs(np.zeros(7) + 0.3)
    np.testing.assert_array_equal(a.link, b.link)
    np.testing.assert_allclose(a.clearance, b.clearance, atol=1e-12)


def test_urdf_without_collision_geometry_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "planar.urdf"
    path.write_text(planar_chain_urdf(3, 0.1))
    full = pin.buildModelFromUrdf(str(path))
    with pytest.raises(UrdfError, match="no <collision>"):
        load_collision_model(path, full, [], pin.neutral(full), [tmp_path])
    with pytest.raises(UrdfError, match="no <collision>"):
        ExactDistances.from_robot(Robot.from_urdf(path), [])


def test_missing_mesh_is_refused(tmp_path: Path) -> None:
    text = planar_chain_urdf(2, 0.1).replace(
        '<link name="link1">',
        '<link name="link1"><collision><geometry><mesh filename="package://nowhere/link1.stl"/>'
        '</geometry></collision>')
    path = tmp_path / "mesh.urdf"
    path.write_text(text)
    full = pin.buildModelFromUrdf(str(path))
    with pytest.raises(UrdfError, match="collision geometry"):
        load_collision_model(path, full, [], pin.neutral(full), [tmp_path])


# -- the contract: d(clearance)/dt = -rows @ qdot ----------------------------------------------------

@pytest.mark.parametrize("key", list(ARMS))
def test_rows_match_finite_differences(key: str) -> None:
    arm = arm_of(key)
    checked = 0
    for seed in range(4):
        q, obstacles = scenario(arm, seed)
        exact = arm.exact(obstacles)
        rng = np.random.default_rng(100 + seed)
        for _ in range(3):
            qdot = rng.normal(size=arm.robot.n)
            fd, rate, smooth = fd_check(arm, exact, q, qdot)
            bad = smooth & ~(np.abs(fd - rate) <= RTOL * np.abs(rate) + ATOL)
            assert not bad.any(), (f"{key}: {[exact.objects[i] for i in np.flatnonzero(bad)]} "
                                   f"fd {fd[bad]} vs rows {rate[bad]}")
            checked += int((smooth & (np.abs(rate) > 1e-2)).sum())
    assert checked >= 30      # the check is not vacuous


@pytest.mark.parametrize("corrupt", ["sign", "link"])
def test_finite_difference_check_catches_a_broken_contract(corrupt: str) -> None:
    arm = arm_of("panda-meshes")
    q, obstacles = scenario(arm, 7)
    exact = arm.exact(obstacles)
    pairs = exact.pairs(q)
    if corrupt == "sign":
        broken = replace(pairs, normal=-pairs.normal)
    else:   # link = parentJoint - 2: the rows lose the column of the link's own joint
        broken = replace(pairs, link=np.maximum(pairs.link - 1, 0))
    qdot = np.random.default_rng(3).normal(size=arm.robot.n)
    fd, rate, smooth = fd_check(arm, exact, q, qdot, pairs=broken)
    assert (smooth & ~(np.abs(fd - rate) <= RTOL * np.abs(rate) + ATOL)).sum() > 5


# -- values -------------------------------------------------------------------------------------

def sphere_geometries(arm: Arm, q: np.ndarray) -> list[tuple[str, np.ndarray, float]]:
    """(name, world centre, radius) of the robot's sphere geometries on moving joints, from
    the Robot's own Pinocchio model (not the collision module's data)."""
    model, data = arm.robot.model, arm.robot.model.createData()
    pin.forwardKinematics(model, data, q)
    out = []
    for g in arm.geom.geometryObjects:
        if g.parentJoint > 0 and isinstance(g.geometry, coal.Sphere):
            centre = (data.oMi[g.parentJoint] * g.placement).translation
            out.append((g.name, centre.copy(), float(g.geometry.radius)))
    return out


def test_sphere_geometry_distance_matches_closed_form() -> None:
    arm = arm_of("panda-primitives")
    rng = np.random.default_rng(11)
    obstacles = [Obstacle([0.45, 0.2, 0.6], 0.05, "sphere"), Obstacle([-0.3, 0.35], 0.07, "cylinder")]
    exact = arm.exact(obstacles)
    for _ in range(5):
        q = arm.random_q(rng)
        pairs = exact.pairs(q)
        spheres = sphere_geometries(arm, q)
        assert len(spheres) > 10
        for name, c1, r1 in spheres:
            for k, obs in enumerate(obstacles):
                (i,) = [i for i in range(len(exact)) if exact.objects[i] == name and exact.obstacle[i] == k]
                if obs.shape == "sphere":
                    offset = c1 - obs.center
                else:
                    offset = np.array([c1[0] - obs.center[0], c1[1] - obs.center[1], 0.0])
                dist = np.linalg.norm(offset)
                normal = offset / dist
                assert pairs.clearance[i] == pytest.approx(dist - r1 - obs.radius, abs=1e-9)
                np.testing.assert_allclose(pairs.normal[i], normal, atol=1e-6)
                np.testing.assert_allclose(pairs.point[i], c1 - r1 * normal, atol=1e-6)
                assert pairs.link[i] == [g.parentJoint for g in arm.geom.geometryObjects
                                         if g.name == name][0] - 1


def test_penetration_gives_negative_clearance() -> None:
    # Primitives: a sphere obstacle 1 cm from a sphere geometry's centre: exact depth.
    arm = arm_of("panda-primitives")
    q = arm.random_q(np.random.default_rng(5))
    name, c1, r1 = sphere_geometries(arm, q)[4]
    obstacle = Obstacle(c1 + np.array([0.01, 0.0, 0.0]), 0.03, "sphere")
    exact = arm.exact([obstacle])
    pairs = exact.pairs(q)
    (i,) = [i for i in range(len(exact)) if exact.objects[i] == name]
    assert pairs.clearance[i] == pytest.approx(0.01 - r1 - 0.03, abs=1e-9)
    np.testing.assert_allclose(pairs.normal[i], [-1.0, 0.0, 0.0], atol=1e-9)   # out of the obstacle
    # Meshes and the cylinder: an obstacle centred on the arm's surface overlaps it.
    for key in ("panda-meshes", "ur5"):
        arm = arm_of(key)
        rng = np.random.default_rng(9)
        q = arm.random_q(rng)
        for shape in ("sphere", "cylinder"):
            obstacle = place_near(arm, q, rng, shape, gap=-0.03, radius=0.03)   # centre on the surface
            pairs = arm.exact([obstacle]).pairs(q)
            assert pairs.clearance.min() < 0.0
            assert np.all(np.isfinite(pairs.clearance)) and np.allclose(np.linalg.norm(pairs.normal, axis=1), 1.0)


def test_cylinder_obstacle_is_vertical_and_tall() -> None:
    # Every sphere geometry, from the base to the hand: planar distance to the axis, normal in x-y.
    arm = arm_of("panda-primitives")
    q = np.array([0.0, 0.3, 0.0, -1.5, 0.0, 1.8, 0.0])
    obstacle = Obstacle([0.6, -0.2], 0.05, "cylinder")
    exact = arm.exact([obstacle])
    pairs = exact.pairs(q)
    heights = []
    for name, c1, r1 in sphere_geometries(arm, q):
        (i,) = [i for i in range(len(exact)) if exact.objects[i] == name]
        assert pairs.clearance[i] == pytest.approx(np.hypot(c1[0] - 0.6, c1[1] + 0.2) - r1 - 0.05, abs=1e-9)
        assert abs(pairs.normal[i, 2]) < 1e-9
        heights.append(c1[2])
    assert max(heights) - min(heights) > 0.5


def test_no_obstacles_gives_no_pairs() -> None:
    exact = arm_of("ur5").exact([])
    pairs = exact.pairs(np.zeros(6))
    assert len(pairs) == 0 and pairs.point.shape == (0, 3)
    assert pairs.rows(arm_of("ur5").robot.state(np.zeros(6))).shape == (0, 6)


def test_kinematics_done_uses_the_callers_data() -> None:
    arm = arm_of("panda-meshes")
    q = arm.random_q(np.random.default_rng(2))
    exact = arm.exact([Obstacle([0.5, 0.0, 0.5], 0.05, "sphere")])
    ref = exact.pairs(q)
    arm.robot.state(q)       # runs forward kinematics into robot.data
    again = exact.pairs(q, arm.robot.data, kinematics_done=True)
    np.testing.assert_allclose(again.clearance, ref.clearance, atol=1e-12)
    np.testing.assert_allclose(again.point, ref.point, atol=1e-12)


def mesh_centres(arm: Arm, exact: ExactDistances, q: np.ndarray) -> list[tuple[str, np.ndarray]]:
    """(name, world centre of the local bounding box) of the first link meshes or hulls."""
    exact.pairs(q)
    out = []
    for g in exact.robot_geometry[:5]:
        obj = exact.geometry_model.geometryObjects[g]
        obj.geometry.computeLocalAABB()
        box = obj.geometry.aabb_local
        out.append((obj.name, exact.geometry_data.oMg[g].act(0.5 * (box.min_ + box.max_))))
    return out


@pytest.mark.parametrize("key", ["panda-meshes", "panda-hulls"])
def test_small_sphere_inside_a_link(key: str) -> None:
    """coal's blind spot, pinned: a mesh is a triangle soup, so a sphere inside it that touches
    no triangle is reported outside (positive clearance); its convex hull sees it (negative)."""
    arm = arm_of(key)
    q = np.zeros(7)
    probe = arm.exact([Obstacle([9.0, 9.0, 9.0], 0.01, "sphere")])
    for name, centre in mesh_centres(arm, probe, q):
        exact = arm.exact([Obstacle(centre, 0.002, "sphere")])
        pairs = exact.pairs(q)
        (i,) = [i for i in range(len(exact)) if exact.objects[i] == name]
        if key == "panda-meshes":
            assert pairs.clearance[i] > 0.02
        else:
            assert pairs.clearance[i] < -0.02


def test_convex_hulls_are_conservative_and_close() -> None:
    meshes, hulls = arm_of("panda-meshes"), arm_of("panda-hulls")
    obstacles = [Obstacle([0.45, 0.2, 0.6], 0.05, "sphere"), Obstacle([-0.3, 0.35], 0.07, "cylinder")]
    a, b = meshes.exact(obstacles), hulls.exact(obstacles)
    assert a.objects == b.objects
    rng = np.random.default_rng(4)
    for _ in range(20):
        q = meshes.random_q(rng)
        ca, cb = a.pairs(q).clearance, b.pairs(q).clearance
        apart = ca > 0.0
        assert np.all(cb[apart] <= ca[apart] + 1e-7)
        assert np.all(ca[apart] - cb[apart] < 1e-3)
