"""The volume the end-effector carries along a pose path, and the path planned again
where it does not fit."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

import fps_qp
from fps_qp.build import build_controller
from fps_qp.loop import run_loop
from fps_qp.planning.carried import CARRIED_MARGIN, CarriedVolume, carried_clearance, plan_pose_path
from fps_qp.robot import Robot
from fps_qp.runner import loop_settings
from fps_qp.scene import Obstacle

from ..conftest import EXPERIMENTS


def _pose(state) -> np.ndarray:
    q = pin.Quaternion(state.tip_rotation)
    return np.concatenate([state.tip, [q.x, q.y, q.z, q.w]])


@pytest.fixture(scope="module")
def panda() -> Robot:
    robot = Robot.from_example_robot_data("panda")
    robot.link_radii = np.full(robot.n, 0.06)
    return robot


def test_last_capsule_follows_the_last_link(panda):
    """Placed at the end-effector's pose, the carried capsule is the last link's: a sphere
    at a known distance from the last link's segment measures that distance minus the radii."""
    carried = CarriedVolume.last_capsule(panda)
    rng = np.random.default_rng(0)
    for _ in range(5):
        state = panda.state(rng.uniform(panda.lower, panda.upper))
        a, b = state.joint_points[-2], state.tip
        side = np.cross(b - a, [0.3, 0.5, 0.8])
        center = 0.5 * (a + b) + 0.2 * side / np.linalg.norm(side)
        measured = carried_clearance(carried, [Obstacle(center, 0.03, "sphere")], _pose(state)[None])[0]
        assert measured == pytest.approx(0.2 - 0.03 - 0.06, abs=1e-6)


def test_urdf_geometry_rides_with_the_hand(panda):
    """The hand's collision geometry placed from the end-effector pose is where Pinocchio
    puts it at that configuration."""
    from fps_qp.collision import load_collision_model
    from fps_qp.robot import chain_lock

    full = pin.buildModelFromUrdf(str(panda.urdf_path))
    lock, q_ref = chain_lock(full, panda.end_effector, panda.locked_q)
    model, geom = load_collision_model(panda.urdf_path, full, lock, q_ref)
    carried = CarriedVolume.from_geometry(panda, geom)
    assert len(carried.shapes) >= 2                       # the hand and the fingers
    q = np.random.default_rng(1).uniform(panda.lower, panda.upper)
    data, gdata = model.createData(), pin.GeometryData(geom)
    pin.framesForwardKinematics(model, data, q)
    pin.updateGeometryPlacements(model, data, geom, gdata)
    tip = data.oMf[model.getFrameId(panda.end_effector)]
    on_joint = [g for g in range(geom.ngeoms) if geom.geometryObjects[g].parentJoint == model.njoints - 1]
    for g, placement in zip(on_joint, carried.placements):
        np.testing.assert_allclose((tip * placement).homogeneous, gdata.oMg[g].homogeneous, atol=1e-12)


def test_replanned_pose_path_fits_the_hand_and_reaches():
    """panda_spheres.yaml with a pose task: the tip-only plan brings the hand within 2 mm
    of the first sphere; planned again for the hand, its capsule keeps the margin at every
    waypoint and the loop reaches."""
    config = fps_qp.load_config(EXPERIMENTS / "panda_spheres.yaml").replace({"controller.task": "pose"})
    controller = build_controller(config)
    here = controller.evaluate(controller.q0)
    start = controller.space.measure(here.state)
    goal = np.concatenate([config.scene.goal, start[3:]])
    planner = dataclasses.replace(config.planner, max_reach=controller.robot.reach)
    carried = CarriedVolume.for_robot(controller.robot)
    obstacles = controller.scene.obstacles
    base = here.state.joint_points[0]
    tip_only = plan_pose_path(start, goal, obstacles, planner, carried, base, replans=0)
    assert carried_clearance(carried, obstacles, tip_only[1:-1]).min() < CARRIED_MARGIN
    path = plan_pose_path(start, goal, obstacles, planner, carried, base)
    assert carried_clearance(carried, obstacles, path[1:-1]).min() >= CARRIED_MARGIN
    outcome = run_loop(controller, path, loop_settings(config))
    assert outcome.reason_code is None, outcome.reason
