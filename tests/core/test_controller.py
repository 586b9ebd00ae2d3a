"""fps_qp.Controller, the per-tick API: its contract, and moving targets on a planar arm and the Panda."""

from __future__ import annotations

import numpy as np
import pytest

import fps_qp
from fps_qp.errors import NoSolutionFound
from fps_qp.methods.wln import WeightedLeastNorm

from ..conftest import EXPERIMENTS

DT = 0.01


def case_study_2(*overrides: str) -> fps_qp.Controller:
    return fps_qp.Controller.from_config(fps_qp.load_config(EXPERIMENTS / "case_study_2.yaml", list(overrides)))


def sampled_clearance(controller: fps_qp.Controller, q: np.ndarray, samples: int = 200) -> float:
    """Smallest distance from any link point to any obstacle surface, by brute-force sampling
    of the segments (independent of the pair kernels)."""
    points = controller.robot.state(q).joint_points
    t = np.linspace(0.0, 1.0, samples)[:, None]
    radii = controller.robot.link_radii
    worst = np.inf
    for i in range(points.shape[0] - 1):
        along = points[i] + t * (points[i + 1] - points[i])
        clear = controller.scene.point_clearance(along[:, :controller.scene.centers.shape[1]])
        worst = min(worst, float(clear.min()) - radii[i])
    return worst


def follow(controller: fps_qp.Controller, targets, max_ticks: int = 3000) -> list[np.ndarray]:
    """Tick each target in turn until reached; every configuration is checked on the way.
    Returns the configuration at which each target was reached."""
    q = controller.q0
    robot = controller.robot
    reached_at = []
    for target in targets:
        controller.set_target(target)
        for _ in range(max_ticks):
            step = controller.step(q, DT)
            assert step.fault is None, step.fault
            if step.reached:
                break
            q = step.q_next
            assert np.all(q >= robot.lower - 1e-9) and np.all(q <= robot.upper + 1e-9)
            assert sampled_clearance(controller, q) > 0.0
        else:
            pytest.fail(f"target {target} not reached in {max_ticks} ticks (error {step.error_m:.4f} m)")
        assert step.error_m <= controller.tolerance
        tip = controller.space.measure(controller.robot.state(q))[:len(target)]
        np.testing.assert_allclose(np.linalg.norm(tip - target), step.error_m, rtol=1e-12)
        reached_at.append(q)
    return reached_at


def test_the_contract_before_any_target() -> None:
    ctrl = case_study_2()
    np.testing.assert_array_equal(ctrl.q0, np.zeros(5))
    assert ctrl.joint_names == ["joint1", "joint2", "joint3", "joint4", "joint5"]
    step = ctrl.step(ctrl.q0, DT)
    # The target before any set_target is scene.goal.
    tip = ctrl.robot.state(ctrl.q0).tip[:2]
    assert step.error_m == pytest.approx(np.linalg.norm(np.array([0.002, 0.140]) - tip), rel=1e-12)
    assert step.qdot.shape == (5,) and step.q_next.shape == (5,)
    np.testing.assert_allclose(step.q_next, ctrl.q0 + step.qdot * DT, rtol=0, atol=1e-15)
    assert step.fault is None and step.reached is False and step.orientation_error_rad is None
    assert isinstance(step.active, tuple)
    # min_clearance_m is measured at q_next.
    assert step.min_clearance_m == pytest.approx(ctrl.evaluate(step.q_next).min_clearance_m, rel=0, abs=0)


def test_set_target_checks_its_input() -> None:
    ctrl = case_study_2()
    with pytest.raises(ValueError, match="needs 2 values"):
        ctrl.set_target([0.1, 0.2, 0.3])
    with pytest.raises(ValueError, match="pose task"):
        ctrl.set_target([0.1, 0.2], orientation=[0, 0, 0, 1])
    with pytest.raises(ValueError, match="finite"):
        ctrl.set_target([0.1, float("nan")])
    with pytest.raises(ValueError, match="velocity"):
        ctrl.set_target([0.1, 0.2], velocity=[1.0])


def test_three_targets_on_the_planar_arm_among_obstacles() -> None:
    ctrl = case_study_2()
    follow(ctrl, [np.array([0.28, -0.12]), np.array([0.32, 0.06]), np.array([0.30, -0.02])])


def test_three_targets_on_the_panda_among_spheres() -> None:
    ctrl = fps_qp.Controller.from_config(fps_qp.load_config(EXPERIMENTS / "panda_spheres.yaml",
                                                            ["controller.obstacle_dampers=true"]))
    tip0 = ctrl.robot.state(ctrl.q0).tip
    follow(ctrl, [tip0 + [0.05, -0.15, -0.05], tip0 + [-0.05, -0.1, 0.1], tip0 + [0.1, 0.0, -0.15]])


def test_a_pose_target_turns_the_hand() -> None:
    ctrl = fps_qp.Controller.from_config(fps_qp.load_config(EXPERIMENTS / "panda_spheres.yaml",
                                                            ["controller.task=pose"]))
    here = ctrl.space.measure(ctrl.robot.state(ctrl.q0))
    turn = fps_qp.task_space.rotation_of(here[3:]) @ fps_qp.task_space.rotation_of([0, 0, np.sin(0.15), np.cos(0.15)])
    ctrl.set_target(here[:3] + [0.0, -0.05, 0.0], fps_qp.task_space.quaternion_of(turn))
    q = ctrl.q0
    for _ in range(2000):
        step = ctrl.step(q, DT)
        assert step.fault is None
        if step.reached:
            break
        q = step.q_next
    assert step.reached and step.orientation_error_rad is not None
    assert step.orientation_error_rad <= np.radians(2.0) + 1e-12 and step.error_m <= ctrl.tolerance


def test_a_target_is_reached_once_and_holding_costs_fps_nothing() -> None:
    ctrl = case_study_2("controller.method=fps")
    ctrl.set_target([0.30, -0.02])
    q = ctrl.q0
    while not (step := ctrl.step(q, DT)).reached:
        q = step.q_next
    assert step.moved and step.error_m <= ctrl.tolerance    # the reaching tick still servoes
    q = step.q_next
    counter, history = ctrl.method.scheduler.counter, len(ctrl.method.scheduler.history)
    for _ in range(20):
        hold = ctrl.step(q, DT)
        assert not hold.reached and hold.fault is None and hold.error_m <= ctrl.tolerance
        q = hold.q_next
    # Holding servoes on the target without counting FPS iterations (nor "fast" events).
    assert ctrl.method.scheduler.counter == counter and len(ctrl.method.scheduler.history) == history


def test_each_set_target_starts_a_new_fps_count() -> None:
    ctrl = case_study_2("controller.method=fps")
    ctrl.set_target([0.28, -0.12])
    q = ctrl.q0
    for _ in range(10):
        q = ctrl.step(q, DT).q_next
    assert ctrl.method.scheduler.counter == 10
    ctrl.set_target([0.32, 0.06])          # before the first one was reached
    assert ctrl.method.scheduler.counter == 0
    ctrl.step(q, DT)
    assert ctrl.method.scheduler.counter == 1


def test_bad_ticks_are_refused_or_reported() -> None:
    ctrl = case_study_2()
    for dt in (0.0, -0.01, float("nan"), float("inf"), "0.01"):
        with pytest.raises(ValueError, match="dt"):
            ctrl.step(ctrl.q0, dt)
    with pytest.raises(ValueError, match="needs 5 joint values"):
        ctrl.step(np.zeros(4), DT)
    step = ctrl.step([0.0, np.nan, 0.0, 0.0, 0.0], DT)     # a measurement gone bad: a fault
    assert step.fault[0] == "non_finite" and "measured configuration" in step.fault[1] and not step.moved
    assert ctrl.ticks == 0
    with pytest.raises(ValueError, match="q0"):
        fps_qp.Controller(ctrl.robot, ctrl.scene, ctrl.tasks, ctrl.limits, ctrl.method, q0=np.zeros(3))


def test_a_reused_controller_starts_each_run_afresh() -> None:
    config = fps_qp.load_config(EXPERIMENTS / "case_study_2.yaml")
    ctrl = fps_qp.Controller.from_config(config)
    first = fps_qp.run(config, controller=ctrl)
    second = fps_qp.run(config, controller=ctrl)
    assert first.reached and second.reached
    np.testing.assert_array_equal(first.trajectory_q, second.trajectory_q)
    assert first.fps_weight_changes == second.fps_weight_changes


def test_dt_may_vary_and_kinematics_are_reused(monkeypatch) -> None:
    ctrl = case_study_2("controller.obstacle_dampers=true")
    calls = []
    real = type(ctrl.robot).state
    monkeypatch.setattr(type(ctrl.robot), "state", lambda self, q: calls.append(1) or real(self, q))
    q = ctrl.q0
    for dt in (0.004, 0.02, 0.011):
        step = ctrl.step(q, dt)
        np.testing.assert_allclose(step.q_next - q, step.qdot * dt, rtol=0, atol=1e-15)
        # The joint box is one step of this dt: q_next stays inside the limits for any dt.
        assert np.all(step.q_next <= ctrl.robot.upper + 1e-12) and np.all(step.q_next >= ctrl.robot.lower - 1e-12)
        q = step.q_next
    # One evaluation for q0, then one per tick at q_next (reused by the next tick).
    assert len(calls) == 4


def test_the_damper_rate_is_per_second_and_never_past_the_margin() -> None:
    from fps_qp.limits import ObstacleDamper
    from fps_qp.tasks import Tick

    ctrl = case_study_2()
    here = ctrl.evaluate(np.radians([10, 30, 20, 10, 0]))
    damper = ObstacleDamper(0.5, 0.002, 0.2, dt_ref=0.01)
    margin = here.pairs.select(here.pairs.clearance < 0.2).clearance - 0.002
    for dt in (0.001, 0.01, 0.02, 0.1):
        h = damper.compute_qp_inequalities(Tick(here.state, here.pairs, dt)).h
        # 50 1/s whatever dt is, held to the whole margin in one step for a long tick.
        np.testing.assert_allclose(h, np.minimum(50.0, 1.0 / dt) * margin, rtol=1e-12)


def test_faults_are_returned_not_raised(monkeypatch) -> None:
    ctrl = case_study_2()

    def fail(self, tick, tasks, limits):
        raise NoSolutionFound("daqp", "infeasible")

    monkeypatch.setattr(WeightedLeastNorm, "step", fail)
    step = ctrl.step(ctrl.q0, DT)
    assert step.fault is not None and step.fault[0] == "solver_failed" and "daqp" in step.fault[1]
    assert not step.moved
    np.testing.assert_array_equal(step.q_next, ctrl.q0)
    monkeypatch.undo()
    # Straight through an obstacle with the obstacle task off: a collision fault, at q_next.
    ctrl = case_study_2("weights.obstacle=0")
    ctrl.set_target([0.17, 0.085])            # the centre of obstacle 5
    q = ctrl.q0
    for _ in range(500):
        step = ctrl.step(q, DT)
        if step.fault:
            break
        q = step.q_next
    assert step.fault[0] == "collision" and "penetrates obstacle" in step.fault[1]
    assert step.moved and step.min_clearance_m < 0


def test_active_names_the_bounds_and_dampers_that_hold() -> None:
    config = fps_qp.config_from_dict({
        "robot": {"planar_chain": {"links": 5, "link_length": 0.067, "joint_limit_deg": 30.0}},
        "scene": {"goal": [0.0, 0.3]},
        "controller": {"method": "wln", "solver": "daqp", "hard_joint_limits": True, "max_joint_speed": 0.5,
                       "gain": 50.0}})
    ctrl = fps_qp.Controller.from_config(config)
    q = ctrl.q0
    names: set[str] = set()
    for _ in range(300):
        step = ctrl.step(q, DT)
        assert step.fault is None
        for name in step.active:
            joint, kind = name.split()
            i = ctrl.joint_names.index(joint)
            bound = {"upper": (ctrl.robot.upper[i] - q[i]) / DT, "lower": (ctrl.robot.lower[i] - q[i]) / DT,
                     "velocity": np.sign(step.qdot[i]) * 0.5}[kind]
            assert step.qdot[i] == pytest.approx(min(max(bound, -0.5), 0.5), abs=1e-6), name
        names.update(step.active)
        q = step.q_next
    assert any(n.endswith(" velocity") for n in names) and any(n.endswith(" upper") for n in names), names


def test_active_names_a_damper() -> None:
    config = fps_qp.config_from_dict({
        "robot": {"planar_chain": {"links": 5, "link_length": 0.067}},
        "scene": {"goal": [0.30, 0.15], "obstacles": [{"center": [0.17, 0.025], "radius": 0.01}]},
        "controller": {"method": "wln", "solver": "daqp", "obstacle_dampers": True, "safety_distance": 0.008,
                       "gain": 20.0}, "weights": {"obstacle": 0.0, "damping": 1.0}})
    ctrl = fps_qp.Controller.from_config(config)
    q = ctrl.q0
    seen = set()
    for _ in range(50):
        step = ctrl.step(q, DT)
        assert step.fault is None
        seen.update(n for n in step.active if n.startswith("damper"))
        q = step.q_next
    assert seen and all(n.startswith("damper link") and n.endswith("obstacle1") for n in seen), seen


def test_the_closed_form_has_no_active_constraints_and_refuses_limits() -> None:
    ctrl = case_study_2("controller.solver=closed-form", "controller.hard_joint_limits=false")
    assert ctrl.step(ctrl.q0, DT).active == ()
    with pytest.raises(ValueError, match="cannot honour hard limits"):
        fps_qp.Controller(ctrl.robot, ctrl.scene, ctrl.tasks, [fps_qp.limits.JointPositionLimit(ctrl.robot.lower,
                                                                                                  ctrl.robot.upper)],
                          ctrl.method)


def test_the_example_control_loop_runs() -> None:
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "examples/control_loop.py", "--seconds", "1", "--rate", "100"],
                         cwd=EXPERIMENTS.parent, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith("100 ticks at 100 Hz: median tracking error")
