"""CLIK's commanded velocity ``xdot_d + K_P e``: clipped per part, and GGPM's at K_P = K, no feed-forward."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

import fps_qp
from fps_qp.methods.gradient_projection import ClosedLoopInverseKinematics
from fps_qp.methods.potential import SecondaryPotential
from fps_qp.task_space import TaskSpace

from ..conftest import EXPERIMENTS


_TICK = SimpleNamespace(state=None)


def _clik(kp: float, max_tip_speed: float) -> ClosedLoopInverseKinematics:
    potential = SecondaryPotential(-np.ones(5), np.ones(5), 1.0, 0.0, 1.0)
    return ClosedLoopInverseKinematics(potential, 1.0, 0.01, kp=kp, max_tip_speed=max_tip_speed)


def _task(space: TaskSpace, error: np.ndarray, feedforward: np.ndarray) -> SimpleNamespace:
    """What ``primary_velocity`` reads of an end-effector task."""
    return SimpleNamespace(space=space, feedforward=feedforward, error=lambda state: error)


def test_a_pose_clips_linear_and_angular_parts_separately():
    space = TaskSpace("pose", max_angular_speed=1.0)
    error = np.array([0.01, 0.0, 0.0, 1.0, 0.0, 0.0])        # 10 mm and 1 rad: 0.1 m/s, 10 rad/s at K_P = 10
    v = _clik(10.0, 0.5).primary_velocity(_task(space, error, np.zeros(6)), tick=_TICK)
    np.testing.assert_allclose(v[:3], [0.1, 0.0, 0.0], rtol=1e-15)   # under 0.5 m/s: not clipped
    np.testing.assert_allclose(v[3:], [1.0, 0.0, 0.0], rtol=1e-15)   # 10 rad/s clipped to 1 rad/s
    fast = _clik(10.0, 0.05).primary_velocity(_task(space, error, np.zeros(6)), tick=_TICK)
    np.testing.assert_allclose(np.linalg.norm(fast[:3]), 0.05, rtol=1e-15)


@pytest.mark.parametrize("max_tip_speed", [np.inf, 0.5, 0.02])
def test_a_planar_velocity_is_the_one_norm_clip_bit_for_bit(max_tip_speed):
    # The planar runs must not move: the clip equals the former single-norm clip exactly.
    rng = np.random.default_rng(3)
    clik = _clik(10.0, max_tip_speed)
    for _ in range(200):
        error, feedforward = rng.normal(scale=0.01, size=2), rng.normal(scale=0.05, size=2)
        v = clik.primary_velocity(_task(TaskSpace("planar"), error, feedforward), tick=_TICK)
        old = feedforward + 10.0 * error
        speed = float(np.linalg.norm(old))
        old = old if speed <= max_tip_speed else old * (max_tip_speed / speed)
        np.testing.assert_array_equal(v, old)


def test_clik_on_the_common_step_rule_runs_as_ggpm():
    # K_P = K and no feed-forward: CLIK's v is the common commanded velocity, so its run is
    # GGPM's, iteration for iteration.
    overrides = ["controller.solver=closed-form", "controller.hard_joint_limits=false", "controller.gain=1.0",
                 "gradient.kp=1.0", "controller.path_speed=0", "controller.max_iterations=3000"]
    runs = {m: fps_qp.run(fps_qp.load_config(EXPERIMENTS / "case_study_2.yaml", [*overrides, f"controller.method={m}"]))
            for m in ("ggpm", "clik")}
    assert runs["ggpm"].status == runs["clik"].status
    assert runs["ggpm"].iterations == runs["clik"].iterations
    np.testing.assert_array_equal(runs["ggpm"].trajectory_q, runs["clik"].trajectory_q)
