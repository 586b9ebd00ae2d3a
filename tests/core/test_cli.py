"""The `fps-qp run` contract: files, columns, exit codes, one-line errors."""

from __future__ import annotations

import csv
import json
import math
import subprocess
import sys

import numpy as np
import pytest

from fps_qp.cli import main

from ..conftest import EXPERIMENTS

CS2 = str(EXPERIMENTS / "case_study_2.yaml")


def test_run_writes_the_contract_files(tmp_path, capsys) -> None:
    out = tmp_path / "cs2"
    code = main(["run", CS2, "--out", str(out), "--quiet"])
    assert code == 0
    assert capsys.readouterr().out.startswith("reached: fps/daqp")
    result = json.loads((out / "result.json").read_text())
    for key in ["schema_version", "status", "reason", "reason_code", "method", "solver", "joint_names", "iterations",
                "waypoints", "waypoints_reached", "wall_time_s", "final_error_m", "min_clearance_m",
                "max_joint_limit_excess_rad", "config"]:
        assert key in result
    assert result["schema_version"] == 1 and result["status"] == "reached" and result["reason_code"] is None
    assert result["joint_names"] == [f"joint{i}" for i in range(1, 6)]
    with open(out / "trajectory.csv") as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["iteration", "t", "waypoint", *result["joint_names"], "ee_x", "ee_y"]
    data = np.array(rows[1:], dtype=float)
    assert data.shape[0] == result["iterations"] + 1
    np.testing.assert_array_equal(data[:, 0], np.arange(data.shape[0]))
    np.testing.assert_allclose(data[:, 1], data[:, 0] * result["config"]["controller"]["dt"], rtol=1e-15)
    np.testing.assert_array_equal(data[0, 3:8], 0.0)                 # row 0: the initial configuration
    assert math.isclose(data[0, 8], 0.335) and data[0, 9] == 0.0
    # Full precision: the tip columns equal the forward kinematics of the joint columns.
    from fps_qp.robot import Robot
    arm = Robot.planar_chain(5, 0.067)
    np.testing.assert_allclose(arm.tip_position(data[-1, 3:8])[:2], data[-1, 8:10], atol=1e-14)
    final_error = np.linalg.norm(data[-1, 8:10] - np.array([0.002, 0.14]))
    assert math.isclose(final_error, result["final_error_m"], rel_tol=1e-12)
    waypoints = data[:, 2]
    assert np.all(np.diff(waypoints) >= 0) and waypoints.max() <= result["waypoints"] - 1
    with open(out / "path.csv") as fh:
        path_rows = list(csv.reader(fh))
    assert path_rows[0] == ["x", "y"]
    path = np.array(path_rows[1:], dtype=float)
    assert path.shape[0] == result["waypoints"]
    np.testing.assert_array_equal(path[0], [0.335, 0.0])
    np.testing.assert_array_equal(path[-1], [0.002, 0.140])


def test_failed_run_exits_1_and_still_writes_its_result(tmp_path) -> None:
    out = tmp_path / "far"
    code = main(["run", CS2, "--out", str(out), "--quiet", "--set", "scene.goal=[0.5, 0.0]"])
    assert code == 1
    result = json.loads((out / "result.json").read_text())
    assert result["status"] == "failed" and result["reason_code"] == "goal_unreachable" and result["reason"]
    assert (out / "trajectory.csv").read_text().count("\n") == 2   # header + the initial row
    assert (out / "path.csv").read_text() == "x,y\n"


@pytest.mark.parametrize("args, message", [
    (["--set", "controller.solver=nosuch"], "controller.solver: unknown or uninstalled QP solver 'nosuch'"),
    (["--set", "controller.tolerance=-1"], "controller.tolerance: must be > 0"),
    (["--set", "controler.method=wln"], "did you mean 'controller'"),
    (["--set", "robot.initial_q_deg=[0, 0]"], "robot.initial_q_deg: needs one value per joint (5)"),
    (["--set", "robot.initial_q_deg=[0, 0, 0, 0, 120]"], "outside its limits"),
    (["--set", "robot.urdf=missing.urdf"], "URDF file not found"),
    (["--set", "controller.method=newton"], "controller.method: must be one of clik, fps, ggpm, wln"),
])
def test_bad_input_exits_2_with_one_line_and_writes_nothing(tmp_path, capsys, args, message) -> None:
    out = tmp_path / "never"
    code = main(["run", CS2, "--out", str(out), "--quiet", *args])
    err = capsys.readouterr().err
    assert code == 2
    assert message in err and err.count("\n") == 1 and err.startswith("fps-qp: error: ")
    assert not out.exists()


def test_yaml_syntax_error_names_the_line(tmp_path, capsys) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("robot:\n  planar_chain: {links: 5\nscene: {}\n")
    assert main(["run", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "bad.yaml" in err and "line" in err


def test_a_config_written_from_the_contract_alone_runs(tmp_path) -> None:
    # The contract's own example, with a planar chain and relative output: nothing else.
    cfg = tmp_path / "mine.yaml"
    cfg.write_text("""
robot:
  planar_chain: {links: 6, link_length: 0.05, joint_limit_deg: 120}
scene:
  goal: [0.05, 0.20]
  obstacles:
    - {center: [0.20, 0.12], radius: 0.015}
  obstacle_influence: 0.02
controller:
  method: wln
  solver: osqp
  tolerance: 0.005
  max_iterations: 20000
""")
    import os
    from ..conftest import REPO
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO / "src"), os.environ.get("PYTHONPATH", "")]))
    proc = subprocess.run([sys.executable, "-m", "fps_qp.cli", "run", str(cfg), "--quiet"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=300, env=env)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    result = json.loads((tmp_path / "runs" / "mine" / "result.json").read_text())
    assert result["solver"] == "osqp" and result["joint_names"][-1] == "joint6"


def test_urdf_command_writes_a_loadable_chain(tmp_path) -> None:
    out = tmp_path / "arm.urdf"
    assert main(["urdf", "--links", "7", "--link-length", "0.04", "--limit-deg", "90", "-o", str(out)]) == 0
    from fps_qp.robot import Robot
    arm = Robot.from_urdf(out)
    assert arm.n == 7 and math.isclose(arm.reach, 0.28) and math.isclose(arm.upper[0], math.radians(90))
    assert main(["urdf", "--links", "0", "--link-length", "0.04"]) == 2


def test_a_new_run_leaves_nothing_of_an_earlier_one_and_keeps_what_fps_qp_did_not_write(tmp_path) -> None:
    from fps_qp.results import record_files

    out = tmp_path / "same"
    assert main(["run", CS2, "--out", str(out), "--quiet"]) == 0              # fps: writes fps_weights.csv
    (out / "tip_error.png").write_bytes(b"stale figure")                      # as `--plots` would, recorded
    record_files(out, ["tip_error.png"])
    (out / "joint_angles.png").write_bytes(b"the user's")                     # not fps-qp's: it stays
    assert main(["run", CS2, "--out", str(out), "--quiet", "--set", "controller.method=wln"]) == 0
    assert not (out / "fps_weights.csv").exists() and not (out / "tip_error.png").exists()
    assert (out / "joint_angles.png").read_bytes() == b"the user's"
    assert json.loads((out / "result.json").read_text())["method"] == "wln"
