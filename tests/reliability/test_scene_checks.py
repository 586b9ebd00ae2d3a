"""Scene checks before the loop: a goal out of reach or inside an obstacle, a start inside
an obstacle or crossing one, or folded onto itself, is refused with its reason and code
(exit 1, result.json written, no iteration run). An initial angle outside its limit is a
range error of the config (exit 2, nothing written)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from fps_qp.config import config_from_dict
from fps_qp.runner import run
from fps_qp.urdf import planar_chain_urdf

from .helpers import assert_one_line_error, check_result_files, cli, small_config, write_config

# 4 links of 0.08 m: reach 0.32 m, the arm stretched along +x at the start.


def _run_cli(tmp_path, data):
    config = write_config(tmp_path, data)
    out = tmp_path / "out"
    code, stdout, stderr = cli(["run", str(config), "--out", str(out), "--quiet"])
    return code, stdout, stderr, config, out


def _assert_refused(tmp_path, data, code_expected: str, *fragments: str) -> dict:
    code, stdout, stderr, config, out = _run_cli(tmp_path, data)
    assert code == 1, stderr
    assert stderr == "" and "Traceback" not in stdout
    assert stdout.startswith("failed: ") and f"({code_expected}: " in stdout
    doc = check_result_files(out, config)
    assert doc["status"] == "failed" and doc["reason_code"] == code_expected
    assert doc["iterations"] == 0 and doc["waypoints"] == 0
    for fragment in fragments:
        assert fragment in doc["reason"], doc["reason"]
    assert (out / "path.csv").read_text() == "x,y\n"
    return doc


@pytest.mark.parametrize("goal", [[0.33, 0.0], [0.0, -0.5], [10.0, 10.0]])
def test_goal_beyond_the_reach(tmp_path, goal) -> None:
    _assert_refused(tmp_path, small_config(scene={"goal": goal, "obstacles": []}), "goal_unreachable",
                    "outside the reachable annulus [0.0000, 0.3200] m")


def test_goal_exactly_at_full_reach_is_not_refused(tmp_path) -> None:
    # The stretched start already sits on it: reached with no iteration.
    result = run(config_from_dict(small_config(scene={"goal": [0.32, 0.0], "obstacles": []})))
    assert result.reached, result.summary()


def _unequal_arm(tmp_path, lengths: list[float]) -> str:
    """A planar URDF whose link i is lengths[i] long (the generator makes equal links)."""
    text = planar_chain_urdf(len(lengths), 1.0)
    for i, length in enumerate(lengths[:-1], start=2):
        text = text.replace(f'<child link="link{i}"/>\n    <origin xyz="1.0 0 0"',
                            f'<child link="link{i}"/>\n    <origin xyz="{length!r} 0 0"')
    text = text.replace('xyz="1.0 0 0"', f'xyz="{lengths[-1]!r} 0 0"')
    (tmp_path / "arm.urdf").write_text(text)
    return "arm.urdf"


def test_goal_inside_the_inner_radius_of_an_unequal_arm(tmp_path) -> None:
    urdf = _unequal_arm(tmp_path, [0.3, 0.1, 0.05])      # inner radius 0.3 - 0.15 = 0.15 m
    doc = _assert_refused(tmp_path, {"robot": {"urdf": urdf}, "scene": {"goal": [0.05, 0.05], "obstacles": []}},
                          "goal_unreachable", "[0.1500, 0.4500] m")
    assert doc["config"]["robot"]["urdf"].endswith("arm.urdf")


def test_an_unequal_arm_reaches_a_goal_inside_its_annulus(tmp_path) -> None:
    urdf = _unequal_arm(tmp_path, [0.3, 0.1, 0.05])
    code, stdout, stderr, config, out = _run_cli(tmp_path, {
        "robot": {"urdf": urdf}, "scene": {"goal": [0.3, 0.2], "obstacles": []},
        "controller": {"method": "wln", "max_iterations": 3000, "max_wall_time_s": 10}})
    assert code in (0, 1) and stderr == ""
    doc = check_result_files(out, config)
    assert doc["reason_code"] != "goal_unreachable"


@pytest.mark.parametrize("center, radius", [([0.12, 0.18], 0.02), ([0.125, 0.18], 0.006)])
def test_goal_inside_an_obstacle(tmp_path, center, radius) -> None:
    obstacles = [{"center": [0.3, -0.2], "radius": 0.01}, {"center": center, "radius": radius}]
    _assert_refused(tmp_path, small_config(scene={"obstacles": obstacles}), "goal_in_obstacle",
                    "inside obstacle 2")


def test_start_tip_inside_an_obstacle(tmp_path) -> None:
    _assert_refused(tmp_path, small_config(scene={"obstacles": [{"center": [0.32, 0.005], "radius": 0.01}]}),
                    "start_in_collision", "link 4 penetrates obstacle 1")


def test_initial_arm_crossing_an_obstacle(tmp_path) -> None:
    # The obstacle sits across link 2 of the stretched arm; both of the link's ends are outside it.
    _assert_refused(tmp_path, small_config(scene={"obstacles": [{"center": [0.12, 0.003], "radius": 0.01}]}),
                    "start_in_collision", "link 2 penetrates obstacle 1")


def test_initial_arm_crossing_itself(tmp_path) -> None:
    # Link 3 comes back down across link 1: a folded start (every angle within the 170 deg limits).
    data = small_config(robot={"planar_chain": {"links": 4, "link_length": 0.08, "joint_limit_deg": 170},
                               "initial_q_deg": [0, 135, 135, 135]}, scene={"obstacles": []})
    _assert_refused(tmp_path, data, "start_in_collision", "links 1 and 3 cross")


def test_initial_self_crossing_is_ignored_when_self_collision_is_off(tmp_path) -> None:
    data = small_config(robot={"planar_chain": {"links": 4, "link_length": 0.08, "joint_limit_deg": 170},
                               "initial_q_deg": [0, 135, 135, 135]}, scene={"obstacles": []},
                        controller={"self_collision": False, "max_iterations": 50})
    code, stdout, stderr, config, out = _run_cli(tmp_path, data)
    doc = json.loads((out / "result.json").read_text())
    assert doc["reason_code"] != "start_in_collision"


def test_the_first_failing_check_wins_goal_before_start(tmp_path) -> None:
    # Goal unreachable and start in collision: the goal is reported (checked first).
    data = small_config(scene={"goal": [1.0, 0.0], "obstacles": [{"center": [0.32, 0.0], "radius": 0.01}]})
    doc = _assert_refused(tmp_path, data, "goal_unreachable")
    assert doc["min_clearance_m"] < 0       # the start's clearance is still reported


def test_initial_angle_outside_its_limit_is_a_config_error(tmp_path) -> None:
    data = small_config(robot={"initial_q_deg": [0, 0, 101, 0]})
    code, stdout, stderr, config, out = _run_cli(tmp_path, data)
    assert_one_line_error(code, stderr, "robot.initial_q_deg: joint3 = 101 deg is outside its limits [-100, 100] deg")
    assert not out.exists()


def test_refusals_through_the_python_api_do_not_raise() -> None:
    result = run(config_from_dict(small_config(scene={"goal": [0.0, 0.0], "obstacles": [
        {"center": [0.0, 0.0], "radius": 0.05}]})))
    assert result.status == "failed" and result.reason_code == "goal_in_obstacle"
    assert result.trajectory_q.shape == (1, 4) and np.all(result.trajectory_q == 0)
