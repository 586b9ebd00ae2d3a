"""The two cell scenes reach, and an independent whole-arm check (the URDF's collision
meshes through coal, obstacles built from the config's numbers) finds every iteration
collision-free, links and hand included, against the obstacles and against each other."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import fps_qp
from fps_qp.build import build_controller

from ..conftest import EXPERIMENTS
from .whole_arm import check_run


@pytest.mark.parametrize("name", ["panda_table", "ur5_shelf_pose"])
def test_scene_reaches_collision_free(tmp_path, name):
    config = fps_qp.load_config(EXPERIMENTS / f"{name}.yaml")
    assert config.controller.task == "pose" and config.controller.self_collision_avoidance
    result = fps_qp.run(config, out_dir=tmp_path)
    assert result.status == "reached", result.reason
    check = check_run(config, tmp_path)
    assert check.obstacle.size == result.iterations + 1
    assert check.obstacle.min() > 0, check.worst_obstacle
    assert check.self.min() > 0, check.worst_self


@pytest.mark.parametrize("name, overrides", [
    # The Panda's 6 cm capsules do not enclose its link 5 and hand meshes (the mesh check
    # finds them 10.6 mm into sphere 1 on the capsule model): its exact geometry is used.
    ("panda_spheres", ["controller.task=pose", "robot.collision=urdf"]),
    ("ur5_shelf", ["controller.task=pose"]),
])
def test_the_3d_experiments_with_a_pose_task_reach_collision_free(tmp_path, name, overrides):
    config = fps_qp.load_config(EXPERIMENTS / f"{name}.yaml", overrides)
    result = fps_qp.run(config, out_dir=tmp_path)
    assert result.status == "reached", result.reason
    check = check_run(config, tmp_path)
    assert check.obstacle.min() > 0, check.worst_obstacle
    assert check.self.min() > 0, check.worst_self


def test_ur5_pose_goal_turns_at_least_45_degrees():
    config = fps_qp.load_config(EXPERIMENTS / "ur5_shelf_pose.yaml")
    controller = build_controller(config)
    start = controller.evaluate(controller.q0).state.tip_rotation
    x, y, z, w = config.scene.goal_orientation
    goal = pin.Quaternion(w, x, y, z).toRotationMatrix()
    assert np.degrees(np.linalg.norm(pin.log3(start.T @ goal))) >= 45


def test_panda_table_has_boxes_and_a_floor():
    shapes = [o.shape for o in fps_qp.load_config(EXPERIMENTS / "panda_table.yaml").scene.obstacles]
    assert shapes.count("box") >= 2 and "halfspace" in shapes
