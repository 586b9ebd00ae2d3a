"""Pinocchio kinematics: every Jacobian against finite differences."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from fps_qp.geometry import link_obstacle_pairs
from fps_qp.robot import Robot, bundled_urdf
from fps_qp.urdf import planar_chain_urdf

from ..conftest import random_configurations

EPS = 1e-6


def fd_tip_jacobian(robot: Robot, q: np.ndarray) -> np.ndarray:
    cols = []
    for k in range(robot.n):
        dq = np.zeros(robot.n)
        dq[k] = EPS
        cols.append((robot.tip_position(q + dq) - robot.tip_position(q - dq)) / (2 * EPS))
    return np.array(cols).T


@pytest.mark.parametrize("links", [1, 5, 20])
def test_tip_jacobian_matches_finite_differences(links: int) -> None:
    robot = Robot.planar_chain(links, 0.335 / links)
    for q in random_configurations(robot, 5, seed=links):
        J = robot.state(q).tip_jacobian
        np.testing.assert_allclose(J, fd_tip_jacobian(robot, q), atol=1e-8)


def test_tip_jacobian_matches_pinocchio_frame_jacobian(arm5: Robot) -> None:
    q = random_configurations(arm5, 1, seed=3)[0]
    J = arm5.state(q).tip_jacobian
    ref = pin.computeFrameJacobian(arm5.model, arm5.data, q, arm5.frame_id, pin.LOCAL_WORLD_ALIGNED)[:3]
    np.testing.assert_allclose(J, ref, atol=1e-12)


def _point_on_link(robot: Robot, q: np.ndarray, link: int, fraction: float) -> np.ndarray:
    pts = robot.state(q).joint_points
    return pts[link] + fraction * (pts[link + 1] - pts[link])


@pytest.mark.parametrize("links", [5, 20])
def test_link_point_jacobians_match_finite_differences(links: int) -> None:
    robot = Robot.planar_chain(links, 0.335 / links)
    rng = np.random.default_rng(7)
    for q in random_configurations(robot, 3, seed=11):
        state = robot.state(q)
        link_idx = rng.integers(0, links, size=6)
        frac = rng.uniform(0, 1, size=6)
        points = np.array([_point_on_link(robot, q, l, f) for l, f in zip(link_idx, frac)])
        J = state.point_jacobians(points, link_idx)
        for p in range(6):
            fd = np.zeros((3, links))
            for k in range(links):
                dq = np.zeros(links)
                dq[k] = EPS
                fd[:, k] = (_point_on_link(robot, q + dq, link_idx[p], frac[p])
                            - _point_on_link(robot, q - dq, link_idx[p], frac[p])) / (2 * EPS)
            np.testing.assert_allclose(J[p], fd, atol=1e-8)


def test_obstacle_rows_are_minus_the_clearance_gradient(arm5: Robot, scene) -> None:
    """Eq. (16): J_ci qdot is the rate at which the clearance decreases."""
    for q in random_configurations(arm5, 4, seed=5):
        state = arm5.state(q)
        pairs = link_obstacle_pairs(state, scene)
        rows = pairs.rows(state)
        fd = np.zeros_like(rows)
        for k in range(arm5.n):
            dq = np.zeros(arm5.n)
            dq[k] = EPS
            up = link_obstacle_pairs(arm5.state(q + dq), scene).clearance
            down = link_obstacle_pairs(arm5.state(q - dq), scene).clearance
            fd[:, k] = (up - down) / (2 * EPS)
        np.testing.assert_allclose(rows, -fd, atol=1e-6)


def test_closest_point_is_clamped_to_the_segment(arm5: Robot) -> None:
    from fps_qp.scene import Obstacle, Scene
    # An obstacle beyond the tip of the stretched arm: the closest point is the tip itself.
    scene = Scene(goal=np.zeros(2), obstacles=(Obstacle([0.5, 0.0], 0.01),))
    pairs = link_obstacle_pairs(arm5.state(np.zeros(5)), scene)
    np.testing.assert_allclose(pairs.point[-1], [0.335, 0, 0], atol=1e-12)
    np.testing.assert_allclose(pairs.clearance[-1], 0.5 - 0.335 - 0.01, atol=1e-12)
    # Unclamped Eq. (12)-(13) would put link 1's closest point at x = 0.5, off the link.
    np.testing.assert_allclose(pairs.point[0], [0.067, 0, 0], atol=1e-12)


def test_bundled_urdfs_match_the_generator() -> None:
    for name, links, length in [("planar_5link.urdf", 5, 0.067), ("planar_20link.urdf", 20, 0.01675)]:
        path = bundled_urdf(name)
        assert path is not None
        assert path.read_text() == planar_chain_urdf(links, length, 100.0)
        robot = Robot.from_urdf(path)
        assert robot.joint_names == [f"joint{i}" for i in range(1, links + 1)]
        np.testing.assert_allclose(robot.upper, np.radians(100.0))
        np.testing.assert_allclose(robot.reach, 0.335)


def test_missing_end_effector_frame_is_a_clear_error() -> None:
    from fps_qp.errors import UrdfError
    with pytest.raises(UrdfError, match="no frame named 'hand'"):
        Robot.from_urdf_string(planar_chain_urdf(3, 0.1), end_effector="hand")


def test_kinematics_do_not_mutate_the_model(arm5: Robot) -> None:
    nframes = arm5.model.nframes
    arm5.state(np.ones(5) * 0.1)
    arm5.state(np.ones(5) * 0.2).point_jacobians(np.zeros((2, 3)), np.array([0, 4]))
    assert arm5.model.nframes == nframes


def test_prismatic_joints_are_refused_clearly() -> None:
    from fps_qp.errors import UrdfError
    text = planar_chain_urdf(4, 0.1).replace('name="joint3" type="revolute"', 'name="joint3" type="prismatic"')
    with pytest.raises(UrdfError, match="joint3.*revolute"):
        Robot.from_urdf_string(text)
