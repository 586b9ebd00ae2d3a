"""``Controller.track`` (``tracking.py``) ticks as ``Controller.step`` does, bit for bit.

Whole runs through the fused ticks against the same runs tick by tick (a ``step`` set on
the controller instance makes ``track`` call it each tick): the trajectory, the recorded
tips and waypoints, the clearance, the faults, FPS's weight changes and the controller and
method state after. Then the ticks the fused path hands to the controller (a singular
start, a solver failure), the stops (ticks, stall, deadline, the end of a path), the
constraints of one call kept when the next runs, and the pieces that take ``step`` tick by
tick.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

import fps_qp
from fps_qp import tracking
from fps_qp.compiled import COMPILED
from fps_qp.methods.wln import WeightedLeastNorm
from fps_qp.runner import loop_settings

from ..conftest import EXPERIMENTS, REPO

needs_numba = pytest.mark.skipif(not COMPILED, reason="numba not installed (or FPS_QP_NUMBA=0): no fused ticks")


def bits(a) -> tuple:
    a = np.ascontiguousarray(a, dtype=np.float64)
    return a.shape, a.view(np.int64).tobytes()


def _tick_by_tick(controller) -> None:
    """Make ``track`` take every tick through ``Controller.step`` (its own fast tick)."""
    step = controller.step
    controller.step = lambda q, dt: step(q, dt)


def _constraints(method) -> tuple:
    c = method.last_constraints
    if c is None:
        return (None,)
    return tuple(None if v is None else bits(v) for v in (c.lb, c.ub, c.G, c.h)) + (tuple(c.row_owner),)


def _state(controller) -> tuple:
    method = controller.method
    scheduler = getattr(method, "scheduler", None)
    fps = None if scheduler is None else (scheduler.counter, scheduler.scale, scheduler.streak, len(scheduler.history))
    return (controller.ticks, controller.targets_reached, controller._reached, tuple(controller._closest), fps,
            _constraints(method), tuple(task.weight for task in controller.tasks))


def _outcome(result, controller) -> tuple:
    return (result.status, result.reason, result.iterations, bits(result.trajectory_q), bits(result.trajectory_tip),
            tuple(np.asarray(result.trajectory_waypoint)), repr(result.min_clearance_m),
            None if result.fps_weight_changes is None else [tuple(c) for c in result.fps_weight_changes],
            list(result.iterations_per_waypoint), result.waypoints_reached, result.final_error_m, _state(controller))


RUNS = {
    "case_study_2": ("case_study_2", {}),
    "case_study_1": ("case_study_1", {}),
    "case_study_1 wln": ("case_study_1", {"controller.method": "wln"}),
    "case_study_2 paper profile": ("case_study_2", {"controller.gain": 10.0}),
    "panda_spheres": ("panda_spheres", {}),
    "panda dampers": ("panda_spheres", {"controller.obstacle_dampers": True, "controller.damper_influence": 0.12}),
    "ur5_shelf": ("ur5_shelf", {}),
    "panda into a sphere": ("panda_spheres", {"planner.algorithm": "none", "weights.obstacle": 0.0}),
    "5 links through an obstacle": ("case_study_2", {"planner.algorithm": "none", "weights.obstacle": 0.0}),
    "5 links closed form": ("case_study_2", {"controller.solver": "closed-form", "controller.hard_joint_limits": False}),
    "5 links no self-collision check": ("case_study_2", {"controller.self_collision": False}),
}


def _run(config, tick_by_tick: bool):
    controller = fps_qp.Controller.from_config(config)
    if tick_by_tick:
        _tick_by_tick(controller)
    result = fps_qp.run(config, controller=controller)
    return controller, result


@pytest.mark.parametrize("name", list(RUNS))
def test_a_run_through_track_is_the_run_tick_by_tick(name: str) -> None:
    experiment, overrides = RUNS[name]
    config = fps_qp.load_config(EXPERIMENTS / f"{experiment}.yaml", overrides)
    fused_controller, fused = _run(config, False)
    stepped_controller, stepped = _run(config, True)
    assert _outcome(fused, fused_controller) == _outcome(stepped, stepped_controller)
    assert (fused_controller._tracking is not None) == COMPILED    # the fused ticks ran
    assert stepped_controller._tracking is None
    if "into" in name or "through" in name:
        assert fused.reason_code == "collision", fused.reason
    else:
        assert fused.status == "reached" and fused.iterations > 100, fused.reason
    # What the controller holds afterwards is the same: a next tick from the last q.
    q = np.asarray(fused.trajectory_q)[-1]
    a, b = fused_controller.step(q, config.controller.dt), stepped_controller.step(q, config.controller.dt)
    assert (bits(a.qdot), bits(a.q_next), a.distance, a.fault, a.active) == \
        (bits(b.qdot), bits(b.q_next), b.distance, b.fault, b.active)


def _stretched(overrides=()):
    """The stretched 5-link arm, its target back along it: the first ticks need the escape."""
    config = fps_qp.load_config(EXPERIMENTS / "case_study_2.yaml", [
        f"robot.urdf={REPO / 'urdf' / 'planar_5link.urdf'}", "robot.initial_q_deg=[0, 0, 0, 0, 0]",
        "scene.obstacles=[]", "controller.method=wln", *overrides])
    controller = fps_qp.Controller.from_config(config)
    controller.set_target([0.2, 0.0])
    return controller


@needs_numba
@pytest.mark.parametrize("solver", ["closed-form", "daqp"])
def test_a_tick_the_kernels_hand_over_is_the_controllers(solver: str, monkeypatch) -> None:
    """A singular start: the fused kernel says it cannot decide, the controller takes the
    tick (the escape) without telling the method twice; the rest is fused again."""
    overrides = [f"controller.solver={solver}"] + (["controller.hard_joint_limits=false"] if solver != "daqp" else [])
    handed = []
    stepped = tracking._Fused._stepped
    monkeypatch.setattr(tracking._Fused, "_stepped", lambda self, out: handed.append(1) or stepped(self, out))
    fused = _stretched(overrides)
    a = fused.track(fused.q0, 0.01, 500)
    by_step = _stretched(overrides)
    _tick_by_tick(by_step)
    b = by_step.track(by_step.q0, 0.01, 500)
    assert len(handed) >= 1 and fused.singular.escapes >= 1
    assert [bits(q) for q in a.qs] == [bits(q) for q in b.qs] and a.reached and a.ticks > 10
    assert [bits(m) for m in a.measures] == [bits(m) for m in b.measures]
    assert (a.stop, a.distance) == (b.stop, b.distance)
    assert _state(fused) == _state(by_step)


@needs_numba
def test_a_solver_failure_is_the_steps_fault() -> None:
    """Joint bounds no velocity can keep (each joint's lower bound above its upper): DAQP
    finds no solution; the fault, its words and the state are those of the tick by tick run."""
    def failing(tick_by_tick: bool):
        controller, _ = _straight_line_controller()
        position = controller.limits[0]
        position.lower[:] = 0.6      # the fused solve reads the limit's own arrays
        position.upper[:] = 0.5
        if tick_by_tick:
            _tick_by_tick(controller)
        controller.set_target([0.05, 0.25])
        out = controller.track(controller.q0, 0.01, 10)
        return out.stop, out.fault, out.ticks, _state(controller)

    a, b = failing(False), failing(True)
    assert a == b
    assert a[:3] == ("fault", ("solver_failed", "at iteration 1: QP solver 'daqp' found no solution: DAQP exit flag -1 "
                                                "(infeasible or not converged); joint5 lower and joint5 upper cannot "
                                                "both hold"), 0), a


def _straight_line_controller():
    """Case study 2's arm with FPS on daqp and the joint box, no obstacles."""
    config = fps_qp.load_config(EXPERIMENTS / "case_study_2.yaml", ["scene.obstacles=[]"])
    return fps_qp.Controller.from_config(config), config


@pytest.mark.parametrize("tick_by_tick", [False, True])
def test_the_stops_of_a_track(tick_by_tick: bool) -> None:
    """``max_ticks``, ``stall_ticks``, a passed deadline and a reached target stop the ticks
    where the offline loop's rules say, with the ticks that ``step`` gives."""
    controller, config = _straight_line_controller()
    if tick_by_tick:
        _tick_by_tick(controller)
    q0 = controller.q0
    controller.set_target([0.05, 0.25])
    before = controller.ticks
    assert controller.track(q0, 0.01, 10, deadline=time.perf_counter()).stop == "deadline"
    assert controller.ticks == before
    out = controller.track(q0, 0.01, 7)
    assert (out.stop, out.ticks, controller.ticks) == ("ticks", 7, 7)
    expected, q = [], q0
    check, _ = _straight_line_controller()
    check.set_target([0.05, 0.25])
    for _ in range(7):
        step = check.step(q, 0.01)
        expected.append(bits(step.q_next))
        q = step.q_next
    assert [bits(q) for q in out.qs] == expected and bits(out.q) == expected[-1]
    assert out.distance == check.distance(q)
    # Out of reach (1 m from a 0.335 m arm): closer by less than 1 um for 30 ticks, stalled.
    controller.set_target([1.0, 0.0])
    far = controller.track(out.q, 0.01, 5000, stall_ticks=30)
    assert far.stop == "stalled" and 30 < far.ticks < 5000
    closest = controller._closest
    assert closest[2] - closest[1] == 31 and closest[2] == far.ticks
    # A reachable target: the ticks end within tolerance, the method told once.
    controller.set_target([0.10, 0.20])
    near = controller.track(far.q, 0.01, 5000)
    assert near.reached and near.distance <= controller.tolerance and near.reached_at == [near.ticks]
    assert controller.targets_reached == 1
    assert controller.track(near.q, 0.01, 5000).reached and controller.targets_reached == 1


@pytest.mark.parametrize("tick_by_tick", [False, True])
def test_a_path_is_followed_row_by_row(tick_by_tick: bool) -> None:
    """With a path, each row is the target from the tick after the last is reached; the
    waypoints reached and when are those of setting each row by hand."""
    controller, config = _straight_line_controller()
    if tick_by_tick:
        _tick_by_tick(controller)
    path = np.array([[0.30, 0.05], [0.25, 0.12], [0.18, 0.18], [0.12, 0.22]])
    controller.set_waypoint(path, 1)
    out = controller.track(controller.q0, 0.01, 5000, path=path, waypoint=1)
    by_hand, _ = _straight_line_controller()
    q, reached_at, qs = by_hand.q0, [], []
    for wp in range(1, len(path)):
        by_hand.set_waypoint(path, wp)
        part = by_hand.track(q, 0.01, 5000)
        assert part.reached
        qs += part.qs
        reached_at.append(len(qs))
        q = part.q
    assert out.reached and out.waypoint == len(path) and out.reached_at == reached_at
    assert [bits(x) for x in out.qs] == [bits(x) for x in qs]
    assert controller.targets_reached == by_hand.targets_reached == 3
    with pytest.raises(ValueError, match="waypoint"):
        controller.track(out.q, 0.01, 10, path=path, waypoint=len(path))


@needs_numba
def test_the_constraints_of_one_track_survive_the_next() -> None:
    """The fused ticks reuse their buffers within a call; what one call left in
    ``method.last_constraints`` is not written over by the next."""
    controller, _ = _straight_line_controller()
    controller.set_target([0.05, 0.25])
    out = controller.track(controller.q0, 0.01, 20)
    kept = controller.method.last_constraints
    values = _constraints(controller.method)
    controller.track(out.q, 0.01, 20)
    assert controller.method.last_constraints is not kept
    assert tuple(None if v is None else bits(v) for v in (kept.lb, kept.ub, kept.G, kept.h)) == values[:4]
    assert controller._tracking is not None


def test_a_before_solve_of_ones_own_is_called_every_tick() -> None:
    """A method whose ``before_solve`` is its own may change anything between ticks: the
    ticks are ``step``'s one by one (it has no fused track), and it sees every solve."""
    class Counting(WeightedLeastNorm):
        def before_solve(self, tick_index, target_index):
            calls.append(tick_index)

    calls = []
    controller, _ = _straight_line_controller()
    controller.method = Counting(controller.method.profile)
    controller.set_target([0.05, 0.25])
    assert not Counting.hooks_change_only_weights
    out = controller.track(controller.q0, 0.01, 12)
    assert calls == list(range(12)) and out.ticks == 12
    assert controller._tracking is None
