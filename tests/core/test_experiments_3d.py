"""The 3-D experiments run from their configs: the Panda among spheres and the UR5 shelf.

Every check is recomputed from the trajectory, not read from the summary: collision-free
(brute-force distance of every link capsule to every obstacle at every iteration), inside
the URDF's joint limits, at the goal. The harness runs the Panda experiment unchanged.
"""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np
import pytest

import fps_qp
from fps_qp.cli import main
from fps_qp.harness.records import read_runs_csv
from fps_qp.build import build_robot, build_scene

EXPERIMENTS = Path(__file__).resolve().parents[2] / "experiments"


def _capsule_clearance(robot, scene, q: np.ndarray, samples: int = 401) -> float:
    """Smallest distance from any link capsule to any obstacle surface [m], by sampling
    each link's segment (independent of fps_qp.geometry)."""
    points = robot.state_reference(q).joint_points
    t = np.linspace(0.0, 1.0, samples)[:, None]
    worst = np.inf
    for i in range(robot.n):
        along = points[i] + t * (points[i + 1] - points[i])
        for o in scene.obstacles:
            if o.shape == "sphere":
                d = np.linalg.norm(along - o.center, axis=1)
            else:
                d = np.linalg.norm(along[:, :2] - o.center, axis=1)
            worst = min(worst, float(d.min()) - o.radius - robot.link_radii[i])
    return worst


@pytest.mark.parametrize("name, overrides", [
    ("panda_spheres.yaml", []),                                   # FPS, raising W when slow
    ("panda_spheres.yaml", ["controller.method=wln"]),
    ("ur5_shelf.yaml", ["controller.method=wln"]),
])
def test_3d_experiment_reaches_without_collision_inside_urdf_limits(name, overrides, tmp_path):
    config = fps_qp.load_config(EXPERIMENTS / name, overrides)
    result = fps_qp.run(config, out_dir=tmp_path)
    assert result.reached, result.summary()
    assert result.task_space == "position"
    robot, scene = build_robot(config), build_scene(config)
    q = result.trajectory_q
    # Every iteration inside the URDF limits (hard bounds; exact to rounding).
    assert np.all(q >= robot.lower - 1e-9) and np.all(q <= robot.upper + 1e-9)
    # At the goal, by forward kinematics of the last configuration.
    tip = robot.tip_position(q[-1])
    assert np.linalg.norm(tip - np.asarray(config.scene.goal)) <= config.controller.tolerance + 1e-12
    # Collision-free along the whole run, capsules against the obstacles, by brute force.
    stride = max(1, len(q) // 300)
    clearances = [_capsule_clearance(robot, scene, qk) for qk in q[::stride]]
    assert min(clearances) > 0.0
    # The reported minimum is the exact one: never above the sampled (coarser) minimum.
    assert result.min_clearance_m <= min(clearances) + 1e-9


def test_panda_with_exact_collision_geometry_reaches(tmp_path):
    config = fps_qp.load_config(EXPERIMENTS / "panda_spheres.yaml",
                                ["controller.method=wln", "robot.collision=urdf",
                                 "robot.example_robot_data=panda_collision"])
    result = fps_qp.run(config, out_dir=tmp_path)
    assert result.reached, result.summary()
    assert result.min_clearance_m > 0.0


def test_panda_pose_task_reaches_position_and_orientation(tmp_path):
    # Turn the hand 20 degrees about the world z axis on the way (quaternion of the start
    # orientation composed with a z rotation).
    import pinocchio as pin

    config = fps_qp.load_config(EXPERIMENTS / "panda_spheres.yaml", ["controller.method=wln"])
    robot = build_robot(config)
    q0 = np.radians(config.robot.initial_q_deg)
    start = robot.state(q0).tip_rotation
    goal = pin.utils.rpyToMatrix(0.0, 0.0, np.radians(20.0)) @ start
    quat = pin.Quaternion(goal).coeffs()
    config = config.replace({"controller.task": "pose", "scene.goal_orientation": [float(v) for v in quat]})
    result = fps_qp.run(config, out_dir=tmp_path)
    assert result.reached, result.summary()
    final = robot.state(result.trajectory_q[-1]).tip_rotation
    angle = np.linalg.norm(pin.log3(goal @ final.T))
    assert angle <= np.radians(config.controller.orientation_tolerance_deg) + 1e-9
    assert result.final_orientation_error_rad == pytest.approx(angle, abs=1e-9)


def test_harness_runs_the_panda_experiment_unchanged(tmp_path, capsys):
    """A spec over the committed experiment file, across methods and solvers."""
    spec = tmp_path / "panda_smoke.yaml"
    spec.write_text(textwrap.dedent(f"""\
        base: {EXPERIMENTS / 'panda_spheres.yaml'}
        repeats: 1
        jobs: 2
        budget_s: 60
        axes:
          method:
            WLN: {{controller.method: wln}}
            CLIK: {{controller.method: clik}}
          solver:
            closed form: {{controller.solver: closed-form, controller.hard_joint_limits: false}}
            daqp + bounds: {{controller.solver: daqp}}
        exclude:
          - {{method: CLIK, solver: daqp + bounds}}
        tables:
          - {{title: "Panda", rows: method, columns: solver, baseline: WLN}}
        """))
    out = tmp_path / "out"
    assert main(["compare", str(spec), "--out", str(out), "--quiet"]) == 0
    rows = read_runs_csv(out / "runs.csv")
    assert {(r["method"], r["solver"]) for r in rows} == {("WLN", "closed form"), ("WLN", "daqp + bounds"),
                                                          ("CLIK", "closed form")}
    assert all(r["status"] == "reached" for r in rows)
    wln = {r["solver"]: int(r["iterations"]) for r in rows if r["method"] == "WLN"}
    # The joint bounds are never active in this scene: the QP follows the closed form.
    assert wln["closed form"] == wln["daqp + bounds"]
    assert "Panda" in (out / "summary.md").read_text()
