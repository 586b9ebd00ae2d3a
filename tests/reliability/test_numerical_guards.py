"""Numerical guards: a singular or ill-conditioned H, a backend that raises, returns nothing
or returns garbage, and NaN/inf anywhere stop the run with a reason, never with a raw
exception. Hard joint bounds hold at every iteration whatever the weights, and obstacle
dampers keep the clearance above the safety distance (less a first-order epsilon)."""

from __future__ import annotations

import math
import tempfile
import warnings
from pathlib import Path

import numpy as np
import pytest
import qpsolvers
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import fps_qp
from fps_qp.config import config_from_dict
from fps_qp.geometry import link_obstacle_pairs
from fps_qp.methods.wln import WeightedLeastNorm
from fps_qp.build import build_robot, build_scene
from fps_qp.runner import run

from .helpers import CS2, check_result_files, cli, read_trajectory, small_config, write_config

DAMPER_EPSILON_M = 1e-4
"""The velocity damper is a first-order condition: the clearance may end up below the safety
distance by the curvature the linearisation misses. 0.1 mm bounds it with a wide margin
(seen: a few micrometres at the default dt = 0.01 s and max_tip_speed = 0.5 m/s)."""

ZERO_WEIGHTS = {"primary": 0.0, "obstacle": 0.0, "joint_limit": 0.0, "damping": 0.0}


def _cs2(*overrides: str) -> fps_qp.Config:
    return fps_qp.load_config(CS2, ["controller.max_iterations=2000", "controller.stall_iterations=300", *overrides])


# -- singular and ill-conditioned H --------------------------------------------------------

def test_all_weights_zero_closed_form_is_a_singular_h() -> None:
    result = run(config_from_dict(small_config(weights=ZERO_WEIGHTS)))
    assert result.reason_code == "solver_failed", result.summary()
    assert "singular" in result.reason and "weights.damping" in result.reason


def test_all_weights_zero_through_the_cli_exits_1_with_its_reason(tmp_path) -> None:
    config = write_config(tmp_path, small_config(weights=ZERO_WEIGHTS))
    code, out, err = cli(["run", str(config), "--out", str(tmp_path / "o"), "--quiet"])
    assert code == 1 and err == "" and "solver_failed" in out
    doc = check_result_files(tmp_path / "o", config)
    assert doc["reason_code"] == "solver_failed"


@pytest.mark.parametrize("solver", qpsolvers.available_solvers)
def test_all_weights_zero_with_a_qp_backend_stops_with_a_reason(solver) -> None:
    result = run(config_from_dict(small_config(weights=ZERO_WEIGHTS, controller={
        "solver": solver, "hard_joint_limits": True, "max_iterations": 400, "stall_iterations": 100})))
    assert result.status == "failed" and result.reason_code in ("solver_failed", "budget", "non_finite"), \
        result.summary()


@pytest.mark.parametrize("method", ["ggpm", "clik"])
def test_undamped_pseudo_inverse_at_the_singular_stretched_start(method) -> None:
    # gradient.damping = 0: J J^T of the stretched arm is singular (LinAlgError inside the method).
    result = run(_cs2(f"controller.method={method}", "controller.solver=closed-form",
                      "controller.hard_joint_limits=false", "gradient.damping=0"))
    assert result.reason_code == "solver_failed", result.summary()
    assert "LinAlgError" in result.reason


@pytest.mark.parametrize("overrides", [
    ("weights.damping=1e-300", "weights.joint_limit=0", "weights.obstacle=0"),
    ("weights.primary=1e300",),
    ("weights.primary=1e300", "controller.solver=closed-form", "controller.hard_joint_limits=false"),
    ("weights.damping=1e300", "weights.primary=1e-300"),
    ("controller.dt=1e300", "controller.solver=closed-form", "controller.hard_joint_limits=false"),
    ("controller.gain=1e300", "controller.max_tip_speed=1e300", "controller.solver=closed-form",
     "controller.hard_joint_limits=false"),
])
def test_ill_conditioned_or_overflowing_problems_stop_with_a_reason(overrides, tmp_path) -> None:
    result = run(_cs2(*overrides), out_dir=tmp_path)
    assert result.status in ("reached", "failed")
    if result.status == "failed":
        assert result.reason_code in fps_qp.results.REASON_CODES and result.reason
    assert np.all(np.isfinite(result.trajectory_q))
    check_result_files(tmp_path, config=_cs2(*overrides))


# -- a backend that misbehaves -------------------------------------------------------------

def _qp_config():
    return config_from_dict(small_config(controller={"solver": "proxqp", "hard_joint_limits": True}))


@pytest.mark.parametrize("behaviour, code, fragment", [
    (lambda *a, **k: (_ for _ in ()).throw(RuntimeError("backend exploded")), "solver_failed", "RuntimeError: backend exploded"),
    (lambda *a, **k: (_ for _ in ()).throw(MemoryError()), "solver_failed", "MemoryError"),
    (lambda *a, **k: None, "solver_failed", "returned no solution"),
    (lambda P, q, *a, **k: np.full(q.shape, np.nan), "non_finite", "not finite"),
    (lambda P, q, *a, **k: np.full(q.shape, np.inf), "non_finite", "not finite"),
    (lambda P, q, *a, **k: np.zeros(q.size + 1), "solver_failed", "shape"),
])
def test_a_backend_that_raises_or_returns_garbage(monkeypatch, behaviour, code, fragment) -> None:
    monkeypatch.setattr(qpsolvers, "solve_qp", behaviour)
    result = run(_qp_config())
    assert result.reason_code == code and fragment in result.reason, result.summary()
    assert result.iterations == 0


def test_a_backend_that_fails_midway_keeps_the_trajectory_so_far(monkeypatch, tmp_path) -> None:
    real = qpsolvers.solve_qp
    calls = {"n": 0}

    def flaky(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] > 25:
            raise ValueError("numerical trouble")
        return real(*args, **kwargs)

    monkeypatch.setattr(qpsolvers, "solve_qp", flaky)
    config = _qp_config()
    result = run(config, out_dir=tmp_path)
    assert result.reason_code == "solver_failed" and "at iteration 26" in result.reason
    assert result.iterations == 25
    check_result_files(tmp_path, config=config)


@pytest.mark.parametrize("error", [np.linalg.LinAlgError("Singular matrix"), ZeroDivisionError("division by zero"),
                                   FloatingPointError("overflow"), OverflowError("math range error")])
def test_a_method_raising_a_numerical_error_fails_the_run(monkeypatch, error) -> None:
    def boom(self, tick, tasks, limits):
        raise error

    monkeypatch.setattr(WeightedLeastNorm, "step", boom)
    result = run(config_from_dict(small_config()))
    assert result.reason_code == "solver_failed" and type(error).__name__ in result.reason


def test_a_method_raising_a_numerical_error_through_the_cli(monkeypatch, tmp_path) -> None:
    monkeypatch.setattr(WeightedLeastNorm, "step", lambda self, tick, tasks, limits: np.linalg.solve(np.zeros((2, 2)), np.ones(2)))
    config = write_config(tmp_path, small_config())
    code, out, err = cli(["run", str(config), "--out", str(tmp_path / "o"), "--quiet"])
    assert code == 1 and "Traceback" not in err and "solver_failed" in out


def test_result_json_holds_only_finite_numbers_or_null(monkeypatch, tmp_path) -> None:
    monkeypatch.setattr(qpsolvers, "solve_qp", lambda P, q, *a, **k: np.full(q.shape, np.nan))
    run(_qp_config(), out_dir=tmp_path)
    text = (tmp_path / "result.json").read_text()
    assert "NaN" not in text and "Infinity" not in text


# -- hard joint bounds: a property over weights, arms and goals ------------------------------

weight = st.one_of(st.just(0.0), st.floats(1e-3, 1e9))


@st.composite
def bounded_scenarios(draw):
    n = draw(st.integers(2, 12))
    limit = draw(st.floats(20.0, 170.0))
    reach = 0.3
    angle = draw(st.floats(-math.pi, math.pi))
    radius = draw(st.floats(0.1, 0.95)) * reach
    q0 = draw(st.lists(st.floats(-limit, limit), min_size=n, max_size=n))
    return small_config(
        robot={"planar_chain": {"links": n, "link_length": reach / n, "joint_limit_deg": limit},
               "initial_q_deg": q0},
        scene={"goal": [radius * math.cos(angle), radius * math.sin(angle)], "obstacles": []},
        # a strong primary task and a weak or absent joint-limit task push the joints to their bounds
        weights={"primary": draw(st.floats(1e2, 1e9)), "obstacle": draw(weight), "joint_limit": draw(weight),
                 "damping": draw(st.floats(1e-3, 1e3))},
        controller={"method": draw(st.sampled_from(["wln", "fps"])), "solver": draw(st.sampled_from(["daqp", "quadprog"])),
                    "hard_joint_limits": True,
                    "max_joint_speed": draw(st.one_of(st.none(), st.floats(0.5, 20.0))),
                    "self_collision": False, "max_iterations": 300, "stall_iterations": 100,
                    "max_wall_time_s": 5.0},
        planner={"resolution": 0.006})


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(bounded_scenarios())
def test_hard_joint_bounds_hold_at_every_iteration(data) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        config = config_from_dict(data)
        result = run(config, out_dir=tmp)
        assert result.max_joint_limit_excess_rad <= 1e-9, result.summary()
        header, rows = read_trajectory(Path(tmp))
        robot = build_robot(config)
        q = rows[:, 3:3 + robot.n]
        assert np.all(q <= robot.upper + 1e-9) and np.all(q >= robot.lower - 1e-9)
        check_result_files(Path(tmp), config=config)


BOUND_SLIP = {
    "robot": {"planar_chain": {"links": 5, "link_length": 0.06, "joint_limit_deg": 27.0},
              "initial_q_deg": [0.0, 0.0, 0.0, 0.0, 27.0]},
    "scene": {"goal": [0.15, 0.0], "obstacles": []}, "planner": {"resolution": 0.006},
    "controller": {"method": "fps", "solver": "daqp", "hard_joint_limits": True, "self_collision": False,
                   "max_iterations": 300, "stall_iterations": 100},
    "weights": {"primary": 100.0, "obstacle": 0.0, "joint_limit": 1389.0, "damping": 0.001953125}}


def test_daqp_default_profile_keeps_the_bounds_to_1e_9() -> None:
    result = run(config_from_dict(BOUND_SLIP))
    assert result.max_joint_limit_excess_rad <= 1e-9, result.max_joint_limit_excess_rad


# -- obstacle dampers ------------------------------------------------------------------------

@st.composite
def damper_scenarios(draw):
    n = draw(st.integers(2, 8))
    goal_angle = draw(st.floats(0.5, 2.5))
    goal_radius = draw(st.floats(0.12, 0.28))
    obstacles = [{"center": [r * math.cos(a), r * math.sin(a)], "radius": draw(st.floats(0.005, 0.02))}
                 # off the stretched start (angle >= 0.4 rad at >= 8 cm: >= 3 cm from the x axis)
                 for a, r in draw(st.lists(st.tuples(st.floats(0.4, goal_angle + 0.4), st.floats(0.08, 0.3)),
                                           min_size=1, max_size=3))]
    safety = draw(st.one_of(st.just(0.0), st.floats(0.0, 0.01)))
    return small_config(
        robot={"planar_chain": {"links": n, "link_length": 0.32 / n, "joint_limit_deg": 170}},
        # the obstacle task off, so that only the damper keeps the links away
        scene={"goal": [goal_radius * math.cos(goal_angle), goal_radius * math.sin(goal_angle)],
               "obstacles": obstacles, "obstacle_influence": 0.0},
        weights={"obstacle": 0.0},
        controller={"solver": "daqp", "hard_joint_limits": True, "obstacle_dampers": True,
                    "safety_distance": safety, "damper_gain": draw(st.floats(0.05, 1.0)),
                    "damper_influence": safety + draw(st.floats(0.01, 0.04)),
                    "max_iterations": 800, "stall_iterations": 200, "max_wall_time_s": 5.0},
        planner={"resolution": 0.005})


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(damper_scenarios())
def test_obstacle_dampers_keep_the_safety_distance(data) -> None:
    config = config_from_dict(data)
    result = run(config)
    robot, scene = build_robot(config), build_scene(config)
    clearance = np.array([link_obstacle_pairs(robot.state(q), scene).clearance.min() for q in result.trajectory_q])
    if clearance[0] < config.controller.safety_distance:
        return    # starts inside the safety distance: see the infeasible case below
    assert clearance.min() >= config.controller.safety_distance - DAMPER_EPSILON_M, result.summary()
    if config.controller.safety_distance >= DAMPER_EPSILON_M:
        assert result.reason_code != "collision", result.summary()
    # With d_s below the epsilon the clearance converges to d_s from above and the
    # second-order residue can graze the surface: a "collision" of a few micrometres.


def _squeezed(solver: str) -> dict:
    # Link 1 between two obstacles, each 3 mm from it, with a 5 mm safety distance: the two
    # damper rows ask q1 to move both ways, an infeasible QP at the first iteration.
    return small_config(scene={"obstacles": [{"center": [0.04, 0.013], "radius": 0.01},
                                             {"center": [0.04, -0.013], "radius": 0.01}]},
                        controller={"solver": solver, "obstacle_dampers": True, "safety_distance": 0.005,
                                    "damper_influence": 0.02})


@pytest.mark.parametrize("solver", qpsolvers.available_solvers)
def test_an_infeasible_damper_qp_fails_with_solver_failed(solver, tmp_path) -> None:
    config = config_from_dict(_squeezed(solver))
    with warnings.catch_warnings():
        # provoked on purpose: some backends (OSQP through qpsolvers) warn as they report
        # the infeasible QP that this test builds
        warnings.filterwarnings("ignore", message=r".*(primal|dual)? ?infeasible", category=UserWarning)
        result = run(config, out_dir=tmp_path)
    assert result.reason_code == "solver_failed", result.summary()
    check_result_files(tmp_path, config=config)


def test_a_pair_inside_the_safety_distance_recovers_or_fails_cleanly() -> None:
    data = _squeezed("daqp")
    data["scene"]["obstacles"] = data["scene"]["obstacles"][:1]     # one side only: feasible
    result = run(config_from_dict(data))
    assert result.reached or result.reason_code in ("solver_failed", "budget"), result.summary()
    assert result.min_clearance_m > 0
