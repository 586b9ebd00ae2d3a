"""Budgets: the iteration and wall-time budgets of ``run``, the stall detector, and the
input limits that keep every stage bounded (planner grid, joint count). Nothing the tool
starts can run forever."""

from __future__ import annotations

import math
import re
import time

import pytest

from fps_qp.config import MAX_LINKS, config_from_dict
from fps_qp.errors import ConfigError
from fps_qp.methods.wln import WeightedLeastNorm
from fps_qp.runner import run

from .helpers import assert_one_line_error, check_result_files, cli, small_config, write_config

# A weak primary task against heavy damping: the arm creeps, then stops getting closer.
CREEPING = {"primary": 1e-3, "damping": 1e6}


def test_iteration_budget_through_the_cli(tmp_path) -> None:
    config = write_config(tmp_path, small_config(controller={"max_iterations": 7}))
    code, out, err = cli(["run", str(config), "--out", str(tmp_path / "o"), "--quiet"])
    assert code == 1 and err == ""
    doc = check_result_files(tmp_path / "o", config)
    assert doc["reason_code"] == "budget" and doc["iterations"] == 7
    assert "iteration budget of 7 exhausted" in doc["reason"]


@pytest.mark.parametrize("limit", [1, 2, 50])
def test_iteration_budget_is_exact(limit) -> None:
    result = run(config_from_dict(small_config(controller={"max_iterations": limit})))
    assert result.reason_code == "budget" and result.iterations == limit


def test_wall_time_budget_tiny() -> None:
    result = run(config_from_dict(small_config(controller={"max_wall_time_s": 1e-9})))
    assert result.reason_code == "budget" and "wall-time budget" in result.reason
    assert result.iterations <= 1


def test_wall_time_budget_stops_a_slow_method(monkeypatch, tmp_path) -> None:
    real = WeightedLeastNorm.step

    def slow(self, tick, tasks, limits):
        time.sleep(0.02)
        return real(self, tick, tasks, limits)

    monkeypatch.setattr(WeightedLeastNorm, "step", slow)
    config = config_from_dict(small_config(controller={"max_wall_time_s": 0.3, "max_iterations": 10**9,
                                                       "stall_iterations": 0}))
    start = time.perf_counter()
    result = run(config, out_dir=tmp_path)
    assert time.perf_counter() - start < 3.0
    assert result.reason_code == "budget" and "wall-time budget of 0.3 s" in result.reason
    assert 5 <= result.iterations <= 20
    # The budget covers planning and the loop together; the loop had what planning left.
    planning = float(re.search(r"planning took ([0-9.e+-]+) s", result.reason).group(1))
    assert result.wall_time_s + planning >= 0.3 - 1e-3
    check_result_files(tmp_path, config=config)


def test_stall_detector_stops_a_run_that_no_longer_gets_closer(tmp_path) -> None:
    config = config_from_dict(small_config(weights=CREEPING, controller={"stall_iterations": 40,
                                                                         "max_iterations": 100_000}))
    result = run(config, out_dir=tmp_path)
    assert result.reason_code == "budget" and "stalled: 40 iterations without getting closer" in result.reason
    assert result.iterations < 200
    check_result_files(tmp_path, config=config)


def test_stall_detector_off_leaves_the_iteration_budget() -> None:
    result = run(config_from_dict(small_config(weights=CREEPING, controller={"stall_iterations": 0,
                                                                             "max_iterations": 400})))
    assert result.reason_code == "budget" and "iteration budget of 400" in result.reason
    assert result.iterations == 400


def test_nothing_runs_forever_with_every_iteration_budget_off() -> None:
    # No stall detection and an enormous iteration budget: the default-style wall-time budget ends it.
    config = config_from_dict(small_config(weights=CREEPING, controller={
        "stall_iterations": 0, "max_iterations": 10**12, "max_wall_time_s": 0.5}))
    start = time.perf_counter()
    result = run(config)
    assert time.perf_counter() - start < 5.0
    assert result.reason_code == "budget" and "wall-time" in result.reason


def test_default_budgets_are_finite() -> None:
    c = config_from_dict(small_config()).controller.__class__()
    assert c.max_iterations < 10**7 and math.isfinite(c.max_wall_time_s) and c.stall_iterations > 0


def test_greedy_descent_stalls_instead_of_looping(tmp_path) -> None:
    cup = [{"center": [0.06, 0.17], "radius": 0.012}, {"center": [0.03, 0.175], "radius": 0.012},
           {"center": [0.0, 0.178], "radius": 0.012}, {"center": [-0.03, 0.175], "radius": 0.012}]
    config = write_config(tmp_path, {
        "robot": {"planar_chain": {"links": 5, "link_length": 0.067}},
        "scene": {"goal": [0.0, 0.20], "obstacles": cup}, "planner": {"algorithm": "descent"}})
    code, out, err = cli(["run", str(config), "--out", str(tmp_path / "o"), "--quiet"])
    assert code == 1 and err == ""
    assert check_result_files(tmp_path / "o", config)["reason_code"] == "planner_stalled"


def test_no_path_is_reported_not_searched_forever(tmp_path) -> None:
    ring = [{"center": [0.12 + 0.04 * math.cos(a), 0.18 + 0.04 * math.sin(a)], "radius": 0.015}
            for a in [k * math.pi / 4 for k in range(8)]]
    config = write_config(tmp_path, small_config(scene={"obstacles": ring}))
    code, out, err = cli(["run", str(config), "--out", str(tmp_path / "o"), "--quiet"])
    assert code == 1 and err == ""
    assert check_result_files(tmp_path / "o", config)["reason_code"] == "no_path"


def test_a_grid_too_large_is_refused_before_it_is_allocated() -> None:
    config = config_from_dict(small_config(planner={"resolution": 1e-6}))
    start = time.perf_counter()
    with pytest.raises(ConfigError, match="planner.resolution: the planner grid would have"):
        run(config)
    assert time.perf_counter() - start < 1.0


def test_a_chain_too_long_to_build_is_refused(tmp_path) -> None:
    config = write_config(tmp_path, small_config(robot={"planar_chain": {"links": 10**6, "link_length": 1e-6}}))
    code, out, err = cli(["run", str(config), "--out", str(tmp_path / "o"), "--quiet"])
    assert_one_line_error(code, err, f"robot.planar_chain.links: must be <= {MAX_LINKS}")
