"""Shared helpers of the reliability tests: in-process CLI, config files, recomputation
of a run's reported figures from the files it wrote."""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from fps_qp.cli import main
from fps_qp.config import load_config
from fps_qp.geometry import link_obstacle_pairs
from fps_qp.build import build_robot, build_scene
from fps_qp.results import REASON_CODES

REPO = Path(__file__).resolve().parents[2]
EXPERIMENTS = REPO / "experiments"
CS2 = EXPERIMENTS / "case_study_2.yaml"


def cli(argv: list[str]) -> tuple[int, str, str]:
    """``fps-qp ARGV`` in-process: ``(exit code, stdout, stderr)``; SystemExit is an exit code."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(argv)
        except SystemExit as exc:  # argparse's own usage errors
            code = exc.code if isinstance(exc.code, int) else 2
    return code, out.getvalue(), err.getvalue()


def small_config(**sections: dict[str, Any]) -> dict[str, Any]:
    """A fast, valid config as plain data: 4 links, one obstacle, tight budgets."""
    data: dict[str, Any] = {
        "robot": {"planar_chain": {"links": 4, "link_length": 0.08, "joint_limit_deg": 100}},
        "scene": {"goal": [0.12, 0.18], "obstacles": [{"center": [0.25, 0.12], "radius": 0.015}],
                  "obstacle_influence": 0.02},
        "planner": {"resolution": 0.004},
        "controller": {"method": "wln", "max_iterations": 3000, "max_wall_time_s": 10.0,
                       "stall_iterations": 500},
    }
    for name, values in sections.items():
        data.setdefault(name, {}).update(values)
    return data


def write_config(directory: Path, data: Any, name: str = "config.yaml") -> Path:
    path = Path(directory) / name
    path.write_text(yaml.safe_dump(data, sort_keys=False) if not isinstance(data, str) else data)
    return path


def assert_one_line_error(code: int, stderr: str, *fragments: str) -> None:
    """Exit 2, exactly one ``fps-qp: error:`` line, no traceback, the fragments in it."""
    assert code == 2, stderr
    assert "Traceback" not in stderr
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("fps-qp: error: "), stderr
    for fragment in fragments:
        assert fragment in lines[0], (fragment, lines[0])


def read_trajectory(out: Path) -> tuple[list[str], np.ndarray]:
    with open(out / "trajectory.csv") as fh:
        rows = list(csv.reader(fh))
    return rows[0], np.array(rows[1:], dtype=float).reshape(len(rows) - 1, len(rows[0]))


def check_result_files(out: Path, config_path: Path | None = None, config=None) -> dict:
    """Recompute ``result.json``'s figures from ``trajectory.csv`` and the robot model.

    Checks iterations, final_error_m, max_joint_limit_excess_rad and min_clearance_m, and
    that status and reason_code agree. Returns the result document.
    """
    doc = json.loads((out / "result.json").read_text())
    config = config if config is not None else load_config(config_path)
    header, data = read_trajectory(out)
    n_joints = len(doc["joint_names"])
    assert header == ["iteration", "t", "waypoint", *doc["joint_names"], "ee_x", "ee_y"]
    q = data[:, 3:3 + n_joints]
    tip = data[:, 3 + n_joints:5 + n_joints]
    assert doc["iterations"] == data.shape[0] - 1
    assert doc["status"] in ("reached", "failed")
    if doc["status"] == "reached":
        assert doc["reason_code"] is None
    else:
        assert doc["reason_code"] in REASON_CODES and doc["reason"]
    goal = np.asarray(config.scene.goal)
    assert math.isclose(doc["final_error_m"], float(np.linalg.norm(tip[-1] - goal)), rel_tol=1e-9, abs_tol=1e-12)
    robot = build_robot(config)
    excess = np.maximum(np.maximum(q - robot.upper, robot.lower - q), 0.0).max()
    assert math.isclose(doc["max_joint_limit_excess_rad"], float(excess), rel_tol=1e-9, abs_tol=1e-15)
    scene = build_scene(config)
    if scene.obstacles:
        clearances = [float(link_obstacle_pairs(robot.state(qk), scene).clearance.min()) for qk in q]
        assert doc["min_clearance_m"] is not None
        assert math.isclose(doc["min_clearance_m"], min(clearances), rel_tol=1e-9, abs_tol=1e-12)
    else:
        assert doc["min_clearance_m"] is None
    # the tip columns are the forward kinematics of the joint columns
    np.testing.assert_allclose(robot.state(q[-1]).tip[:2], tip[-1], atol=1e-12)
    return doc


# A 5-link run whose tolerance is the one %s: 1e-300 makes it spin until its budget
# kills it (the process tests), 0.005 makes it reach at once.
SPINNING_BASE = """\
robot:
  planar_chain: {links: 5, link_length: 0.067, joint_limit_deg: 100}
  initial_q_deg: [30, 20, 20, 20, 10]
scene:
  goal: [0.05, 0.22]
  obstacles:
    - {center: [0.2, 0.2], radius: 0.012}
  obstacle_influence: 0.02
controller:
  method: wln
  gain: 10
  tolerance: %s
  stall_iterations: 0
  max_iterations: 100000000
planner:
  resolution: 0.004
"""


def children_of(pid: int) -> list[int]:
    """The live child processes of ``pid`` (Linux: read from /proc)."""
    found = []
    for entry in filter(str.isdigit, os.listdir("/proc")):
        try:
            text = Path(f"/proc/{entry}/stat").read_text()
        except OSError:
            continue
        fields = text[text.rindex(")") + 2:].split()
        if int(fields[1]) == pid and fields[0] not in ("Z", "X"):
            found.append(int(entry))
    return found


def forkserver_children() -> list[int]:
    """The live children of this process's multiprocessing forkserver, if it has one."""
    from multiprocessing import forkserver

    server = getattr(forkserver._forkserver, "_forkserver_pid", None)
    return [] if server is None else children_of(server)
