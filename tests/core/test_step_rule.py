"""The default step rule: ``K = STEP_FRACTION / dt`` of each tick (issue 12, item 2)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import fps_qp
from fps_qp.build import build_controller
from fps_qp.config import config_from_dict
from fps_qp.tasks import EndEffectorTask
from fps_qp.tasks.primary import STEP_FRACTION, commanded

EXPERIMENTS = Path(__file__).resolve().parents[2] / "experiments"


@pytest.mark.parametrize("dt", [0.002, 0.01, 1 / 30])
def test_the_default_gain_closes_a_fraction_of_the_error_per_tick(arm5, dt: float) -> None:
    rng = np.random.default_rng(12)
    task = EndEffectorTask(1e5, max_tip_speed=np.inf)
    clipped = EndEffectorTask(1e5, max_tip_speed=0.05)
    for _ in range(40):
        state = arm5.state(rng.uniform(arm5.lower, arm5.upper))
        target = state.tip[:2] + rng.normal(0, 0.05, 2)
        task.set_target(target)
        clipped.set_target(target)
        error = task.error(state)
        xdot = task.commanded_velocity(state, dt)
        assert np.array_equal(xdot, commanded(error, STEP_FRACTION / dt, np.inf))
        np.testing.assert_allclose(xdot * dt, STEP_FRACTION * error, rtol=1e-12)
        slow = clipped.commanded_velocity(state, dt)          # the tip-speed clip still guards
        assert np.linalg.norm(slow) <= 0.05 * (1 + 1e-12)
    pinned = EndEffectorTask(1e5, gain=10.0)
    pinned.set_target(target)
    assert np.array_equal(pinned.commanded_velocity(state, dt), commanded(pinned.error(state), 10.0, 0.5))


def test_a_config_without_a_gain_builds_the_default_rule() -> None:
    config = config_from_dict({"robot": {"planar_chain": {"links": 5}}, "scene": {"goal": [0.1, 0.15]}})
    assert config.controller.gain is None
    assert build_controller(config).target_task.gain is None
    assert build_controller(config.replace(["controller.gain=10"])).target_task.gain == 10.0


def test_the_default_rule_follows_a_path_in_fewer_iterations_keeping_clearance_and_limits() -> None:
    """Case study 2 (five obstacles, hard joint bounds) at the default rule against K = 10 1/s:
    at least three times fewer iterations, the clearance within 2 mm of it, no joint past its
    limit."""
    base = fps_qp.load_config(EXPERIMENTS / "case_study_2.yaml", {"controller.method": "wln"})
    default = fps_qp.run(base.replace({"controller.gain": None}))
    before = fps_qp.run(base)
    assert base.controller.gain == 10.0
    assert default.status == before.status == "reached", (default.reason, before.reason)
    assert 3 * default.iterations <= before.iterations, (default.iterations, before.iterations)
    assert default.min_clearance_m >= before.min_clearance_m - 0.002
    assert default.max_joint_limit_excess_rad == 0.0
    assert default.final_error_m <= base.controller.tolerance


def test_the_loop_gives_the_feedforward_to_whoever_reads_it() -> None:
    """The loop works out the path's feed-forward only for a method or task that reads it:
    CLIK, and a task of one's own (found by the review: a method flag alone starved a user's
    task under WLN)."""
    from fps_qp.tasks import Task
    from fps_qp.tasks.base import Objective

    class Recording(Task):           # a task of one's own, reading the primary's feed-forward
        name = "recording"

        def __init__(self, primary) -> None:
            super().__init__(0.0)
            self.primary, self.seen = primary, []

        def compute_qp_objective(self, tick) -> Objective:
            self.seen.append(self.primary.feedforward.copy())
            return Objective(np.zeros((tick.n, tick.n)), np.zeros(tick.n))

    config = fps_qp.load_config(EXPERIMENTS / "case_study_2.yaml", {"controller.method": "wln"})
    built = build_controller(config)
    assert not built.reads_feedforward
    assert build_controller(config.replace({"controller.method": "clik", "controller.solver": "closed-form",
                                            "controller.hard_joint_limits": False})).reads_feedforward
    recording = Recording(built.target_task)
    controller = fps_qp.Controller(built.robot, built.scene, [*built.tasks, recording], built.limits, built.method,
                                   q0=built.q0, tolerance=built.tolerance)
    assert controller.reads_feedforward
    result = fps_qp.run(config, controller=controller)
    assert result.status == "reached"
    speeds = [float(np.linalg.norm(v)) for v in recording.seen]
    assert max(speeds) == pytest.approx(config.controller.path_speed) and min(speeds) >= 0.0
