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
import subprocess
import sys
import time

import numpy as np
import pytest

import fps_qp
from fps_qp import tracking
from fps_qp.compiled import COMPILED
from fps_qp.methods.wln import WeightedLeastNorm
from fps_qp.runner import loop_settings

from ..conftest import EXPERIMENTS, REPO
from .test_fast_tick import RUNS as FAST_TICK_RUNS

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


RUNS = {**FAST_TICK_RUNS,     # the whole runs the fast tick is held to, and three more
        "case_study_1": ("case_study_1", {}),
        "case_study_2 paper profile": ("case_study_2", {"controller.gain": 10.0}),
        "5 links no self-collision check": ("case_study_2", {"controller.self_collision": False})}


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
    _tick_by_tick(by_hand)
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


def _compare_after(change, ticks: int = 60, experiment: str = "case_study_2", overrides=(), target=None):
    """``change(controller)`` between two ``track`` calls, fused and tick by tick: what the
    second call gives."""
    def one(tick_by_tick: bool):
        config = fps_qp.load_config(EXPERIMENTS / f"{experiment}.yaml", list(overrides))
        controller = fps_qp.Controller.from_config(config)
        if tick_by_tick:
            _tick_by_tick(controller)
        if target is not None:
            controller.set_target(target)
        first = controller.track(controller.q0, 0.01, 5)
        change(controller)
        out = controller.track(first.q, 0.01, ticks)
        return (out.stop, out.fault, [bits(q) for q in out.qs], [bits(m) for m in out.measures], out.clearances,
                out.distance, _state(controller))

    fused, stepped = one(False), one(True)
    assert fused == stepped
    return fused


def _obstacles_moved(controller) -> None:
    import dataclasses

    pairs = controller.obstacle_pairs
    scene = pairs.scene
    moved = tuple(dataclasses.replace(o, center=np.asarray(o.center) + np.array([0.0, -0.02, 0.0][:len(o.center)]))
                  for o in scene.obstacles)
    pairs.scene = dataclasses.replace(scene, obstacles=moved)


def _radii_replaced(controller) -> None:
    controller.obstacle_pairs.radii = np.full(controller.robot.n, 0.03)


def _obstacle_added(controller) -> None:
    import dataclasses

    pairs = controller.obstacle_pairs
    scene = pairs.scene
    pairs.scene = dataclasses.replace(scene, obstacles=scene.obstacles + (scene.obstacles[0],))


def _obstacle_removed(controller) -> None:
    import dataclasses

    pairs = controller.obstacle_pairs
    pairs.scene = dataclasses.replace(pairs.scene, obstacles=pairs.scene.obstacles[1:])


@pytest.mark.parametrize("change", [_obstacles_moved, _radii_replaced, _obstacle_added, _obstacle_removed],
                         ids=["obstacles moved", "radii replaced", "an obstacle added", "an obstacle removed"])
def test_a_scene_changed_between_two_tracks_is_what_the_next_reads(change) -> None:
    """Found by the review: the kept fused ticks read the scene's and the radii's arrays of
    the call they were built in, and the evaluation at the start ``q`` (made before the
    change) laid its buffer out for the old obstacle count."""
    _compare_after(change)


def test_track_q_is_the_callers() -> None:
    """Found by the review: the evaluation the controller keeps at ``Track.q`` has its own
    copy, as ``step``'s has; writing to ``Track.q`` changes no later tick."""
    def one(tick_by_tick: bool):
        controller, _ = _straight_line_controller()
        if tick_by_tick:
            _tick_by_tick(controller)
        controller.set_target([0.05, 0.25])
        out = controller.track(controller.q0, 0.01, 30)
        q = out.q.copy()
        out.q[:] = 0.0
        step = controller.step(q, 0.01)
        return bits(step.q_next), bits(step.qdot)

    assert one(False) == one(True)


def test_hooks_of_ones_own_are_called_and_read() -> None:
    """Found by the review: ``on_reached`` (or ``on_new_target``) of one's own may change the
    weights while a path is followed; such a method declares nothing, so its ticks are
    ``step``'s, and its changes are read."""
    class Faster(WeightedLeastNorm):
        def on_reached(self, tick_index, target_index):
            self.primary.weight *= 1.3

    assert not Faster.hooks_change_only_weights
    path = np.array([[0.30, 0.05], [0.25, 0.12], [0.18, 0.18], [0.12, 0.22]])

    def one(tick_by_tick: bool):
        controller, _ = _straight_line_controller()
        controller.method = Faster(controller.method.profile)
        controller.method.primary = controller.target_task
        if tick_by_tick:
            _tick_by_tick(controller)
        controller.set_waypoint(path, 0)
        out = controller.track(controller.q0, 0.01, 3000, path=path)
        return out.stop, [bits(q) for q in out.qs], controller.target_task.weight

    fused, stepped = one(False), one(True)
    assert fused == stepped and fused[0] == "reached"
    assert fused[2] == pytest.approx(1e5 * 1.3 ** 4)      # each of the four rows reached


@needs_numba
def test_a_fused_step_of_ones_own_is_called() -> None:
    """Found by the review: a WLN subclass with its own ``fused_step`` has no fused track."""
    class Mine(WeightedLeastNorm):
        def fused_step(self, *args):
            calls.append(1)
            return super().fused_step(*args)

    calls = []
    controller, _ = _straight_line_controller()
    controller.method = Mine(controller.method.profile)
    controller.set_target([0.05, 0.25])
    out = controller.track(controller.q0, 0.01, 9)
    assert out.ticks == 9 and len(calls) == 9 and controller._tracking is None


@needs_numba
def test_warm_up_loads_the_tracks_kernel_and_runs_once_per_pieces() -> None:
    """``warm_up`` compiles or loads the fused track's kernel too (found by the review), and
    runs again only when a piece or ``dt`` is not the one it warmed."""
    from fps_qp.methods import fused_track as fused_module

    controller, _ = _straight_line_controller()
    calls = []
    real = controller.method.warm_up
    controller.method.warm_up = lambda *args: calls.append(1) or real(*args)
    controller.warm_up(controller.q0, 0.01)
    assert fused_module.fused_qp_advance_kernel.signatures
    # In a fresh interpreter (this one may have run the kernel already): loaded by warm_up.
    script = ("import fps_qp\nfrom fps_qp.methods import fused_track as fused\n"
              f"c = fps_qp.Controller.from_config(fps_qp.load_config({str(EXPERIMENTS / 'case_study_2.yaml')!r}))\n"
              "c.warm_up(c.q0, 0.01)\nprint(len(fused.fused_qp_advance_kernel.signatures))")
    fresh = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
    assert fresh.stdout.strip() == "1", fresh.stderr[-2000:]
    controller.warm_up(controller.q0, 0.01)
    controller.reset()
    controller.warm_up(controller.q0, 0.01)
    assert len(calls) == 1
    controller.warm_up(controller.q0, 0.02)
    controller.tasks = list(controller.tasks)[:-1]
    controller.warm_up(controller.q0, 0.02)
    assert len(calls) == 3


def test_a_space_method_swapped_between_two_tracks_is_called(monkeypatch) -> None:
    """The kept fused ticks call the task space's ``tip_error``, ``distance`` and
    ``measure_tip`` as the class has them at each call (a test may swap one between two)."""
    from fps_qp.task_space import TaskSpace

    real = TaskSpace.distance
    out = _compare_after(lambda controller: monkeypatch.setattr(TaskSpace, "distance",
                                                                lambda self, error, tolerance: 2.0 * real(self, error, tolerance)),
                         ticks=400, overrides=["scene.obstacles=[]"], target=[0.05, 0.25])
    assert out[0] == "reached"


@pytest.mark.parametrize("experiment, target", [("case_study_2", [0.05, 0.25]), ("panda_spheres", None)])
def test_a_track_without_measures_ticks_the_same(experiment: str, target) -> None:
    """``measures=False`` leaves the recorded tips out (a pose's costs a quaternion a tick)
    and nothing else: the same ticks and stop."""
    def one(measures: bool, overrides=()):
        config = fps_qp.load_config(EXPERIMENTS / f"{experiment}.yaml", list(overrides))
        controller = fps_qp.Controller.from_config(config)
        if target is not None:
            controller.set_target(target)
        out = controller.track(controller.q0, 0.01, 40, measures=measures)
        return out, [bits(q) for q in out.qs], out.stop

    for overrides in ([], ["controller.task=pose"] if experiment == "panda_spheres" else []):
        with_, a, stop_a = one(True, overrides)
        without, b, stop_b = one(False, overrides)
        assert a == b and stop_a == stop_b and len(a) > 10
        assert without.measures is None and len(with_.measures) == len(a)
