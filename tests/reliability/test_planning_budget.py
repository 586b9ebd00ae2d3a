"""Weak spot of issue 13: planning has a time budget, ``controller.max_wall_time_s``.

A scene whose planning takes far longer than the budget (many obstacles, a fine grid)
fails with reason ``budget`` soon after the budget, writes its result (status ``failed``)
and exits 1, under both planners; a deadline that does not pass changes no path.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import pytest

import fps_qp
from fps_qp.config import config_from_dict
from fps_qp.planning import Deadline, PlannerSettings, PlanningTimeout, plan_path
from fps_qp.scene import Obstacle

from .helpers import check_result_files, cli, small_config, write_config


def _crowded(count: int, seed: int = 0) -> list[dict]:
    """``count`` small obstacles behind the base, away from the arm, its start and its goal."""
    rng = np.random.default_rng(seed)
    centres = rng.uniform(-0.3, -0.05, (count, 2))
    return [{"center": [float(x), float(y)], "radius": 0.0005} for x, y in centres]


def _slow_config(budget: float, algorithm: str, obstacles: int, resolution: float) -> dict:
    data = small_config(controller={"max_wall_time_s": budget},
                        planner={"algorithm": algorithm, "resolution": resolution})
    data["scene"]["obstacles"] = data["scene"]["obstacles"] + _crowded(obstacles)
    return data


# (planner, obstacles, grid resolution [m], budget [s]): unbudgeted, each plans for many times its budget
SLOW = [("astar", 900, 0.002, 0.3), ("descent", 900, 0.002, 0.3), ("astar", 40, 0.0004, 0.5),
        ("descent", 200, 0.001, 0.2)]


@pytest.mark.parametrize("algorithm, obstacles, resolution, budget", SLOW)
def test_planning_past_the_budget_fails_with_budget(algorithm: str, obstacles: int, resolution: float,
                                                    budget: float, tmp_path: Path) -> None:
    path = write_config(tmp_path, _slow_config(budget, algorithm, obstacles, resolution))
    out = tmp_path / "out"
    start = time.perf_counter()
    code, stdout, stderr = cli(["run", str(path), "--out", str(out), "--quiet"])
    elapsed = time.perf_counter() - start
    assert code == 1 and "Traceback" not in stderr, stderr
    doc = json.loads((out / "result.json").read_text())
    assert doc["status"] == "failed" and doc["reason_code"] == "budget"
    assert "planning ran out of its wall-time budget" in doc["reason"]
    assert "controller.max_wall_time_s" in doc["reason"] and "\n" not in doc["reason"]
    check_result_files(out, path)
    assert elapsed < budget + 4.0   # building the robot and the checks come on top of the budget


def test_the_api_run_fails_with_budget_too() -> None:
    config = config_from_dict(_slow_config(0.2, "astar", 900, 0.002))
    start = time.perf_counter()
    result = fps_qp.run(config)
    assert time.perf_counter() - start < 3.0
    assert (result.status, result.reason_code) == ("failed", "budget")


@pytest.mark.parametrize("algorithm", ["astar", "descent"])
def test_a_passed_deadline_stops_the_planner(algorithm: str) -> None:
    obstacles = [Obstacle(np.array([0.2, 0.1]), 0.02)]
    settings = PlannerSettings(algorithm=algorithm, resolution=0.004, max_reach=0.32)
    with pytest.raises(PlanningTimeout) as err:
        plan_path(np.array([0.32, 0.0]), np.array([0.1, 0.2]), obstacles, settings,
                  deadline=Deadline.after(-1.0))
    assert err.value.reason_code == "budget"


@pytest.mark.parametrize("algorithm", ["astar", "descent", "none"])
def test_a_deadline_that_does_not_pass_changes_no_path(algorithm: str) -> None:
    obstacles = [Obstacle(np.array(c), 0.012) for c in ([0.26, 0.13], [0.10, 0.16], [0.17, 0.085])]
    settings = PlannerSettings(algorithm=algorithm, resolution=0.004, max_reach=0.335)
    start, goal = np.array([0.335, 0.0]), np.array([0.002, 0.14])
    free = plan_path(start, goal, obstacles, settings)
    timed = plan_path(start, goal, obstacles, settings, deadline=Deadline.after(600.0))
    np.testing.assert_array_equal(free, timed)
