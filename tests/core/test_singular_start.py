"""The stretched start (``fps_qp.singular``): a target on the arm's own line, closer to the
base, gives ``J^T e = 0`` and ``qdot = 0`` for every first-order method; the controller
detects the saddle and leaves it along the direction of most negative curvature. Every
sampled goal from the stretched 5- and 20-link arms is reached by FPS, WLN, GGPM and CLIK,
with and without obstacles beside the arm, and the case studies never trigger an escape."""

from __future__ import annotations

import numpy as np
import pytest

import fps_qp
from fps_qp.methods.potential import tip_jacobian_derivatives
from fps_qp.methods.wln import WeightedLeastNorm
from fps_qp.singular import SINGULAR_COSINE, error_hessian, singular_cosine

from ..conftest import EXPERIMENTS, REPO

CASE_STUDY_2 = EXPERIMENTS / "case_study_2.yaml"
CLOSED_FORM = {"controller.solver": "closed-form", "controller.hard_joint_limits": False}
#: FPS and WLN as the case studies run them (daqp, hard joint bounds); GGPM and CLIK in closed form.
METHODS = {"fps": {}, "wln": {}, "ggpm": CLOSED_FORM, "clik": CLOSED_FORM}
#: Beside the arm, off its line: the escape must bend the arm away from it.
OBSTACLES = {5: [((0.17, 0.04), 0.012)], 20: [((0.17, 0.05), 0.012)]}


def stretched(links: int, *overrides: str) -> fps_qp.Config:
    """Case study 2's settings on the ``links``-link arm, stretched along +x, no obstacles."""
    return fps_qp.load_config(CASE_STUDY_2, [f"robot.urdf={REPO / 'urdf' / f'planar_{links}link.urdf'}",
                                             f"robot.initial_q_deg={[0] * links}", "scene.obstacles=[]",
                                             "controller.stall_iterations=1000", *overrides])


def sampled_goals(links: int) -> list[list[float]]:
    """Goals on the x axis closer to the base (the first path segment runs back along the
    arm), a few millimetres off it (the arm first turns onto the line, then stalls), and the
    tips of random in-limit configurations that do not cross themselves."""
    goals = [[x, 0.0] for x in (0.05, 0.12, 0.2, 0.3)] + [[0.2, 0.001], [0.28, -0.0005], [0.12, 0.005]]
    controller = fps_qp.Controller.from_config(stretched(links))
    robot, rng = controller.robot, np.random.default_rng(links)
    while len(goals) < 11:
        q = rng.uniform(robot.lower, robot.upper)
        if controller.fault_at(q) is None:
            goals.append([float(v) for v in controller.evaluate(q).state.tip[:2]])
    return goals


def run_every_method(config: fps_qp.Config) -> dict[str, tuple[fps_qp.RunResult, int]]:
    """``method -> (result, escapes)``."""
    out = {}
    for method, overrides in METHODS.items():
        cfg = config.replace({"controller.method": method, **overrides})
        controller = fps_qp.Controller.from_config(cfg)
        out[method] = fps_qp.run(cfg, controller=controller), controller.singular.escapes
    return out


# -- the saddle and its resolution at one tick -------------------------------------------------

@pytest.mark.parametrize("links", [5, 20])
def test_a_radial_error_at_the_stretched_arm_gives_no_method_step_and_the_controller_escapes(links: int) -> None:
    controller = fps_qp.Controller.from_config(stretched(links, "controller.method=wln", *[
        f"{k}={v}" for k, v in CLOSED_FORM.items()]))
    controller.set_target([0.2, 0.0])
    tick = fps_qp.tasks.Tick(controller.evaluate(controller.q0).state, controller.evaluate(controller.q0).pairs, 0.01)
    task = controller.target_task
    J, error = task.jacobian(tick.state), task.error(tick.state)
    assert singular_cosine(np.ascontiguousarray(J), task.axes, error) == 0.0
    np.testing.assert_array_equal(WeightedLeastNorm().step(tick, controller.tasks, []), 0.0)   # the stall
    step = controller.step(controller.q0, 0.01)
    assert controller.singular.escapes == 1 and np.linalg.norm(step.qdot) > 0
    # Along the direction of most negative curvature of 1/2 |e|^2, from the analytic Hessian.
    dJ = tip_jacobian_derivatives(tick.state, (0, 1))
    eigenvalues, vectors = np.linalg.eigh(J.T @ J - np.einsum("kmj,m->kj", dJ, error))
    assert eigenvalues[0] < 0
    cosine = abs(vectors[:, 0] @ step.qdot) / np.linalg.norm(step.qdot)
    assert cosine > 1 - 1e-9, cosine
    assert controller.distance(step.q_next) < controller.distance(controller.q0)   # second order closer
    after = controller.target_task
    cosine = singular_cosine(np.ascontiguousarray(after.jacobian(step.next_state)), after.axes,
                             after.error(step.next_state))
    assert cosine > 10 * SINGULAR_COSINE            # out of the singular subspace: the method takes over


def test_the_error_hessian_matches_the_analytic_second_derivatives(arm20) -> None:
    # Hess f = J^T J - sum_r e_r d2x_r/dq2 for the planar position task, from the analytic dJ/dq.
    controller = fps_qp.Controller.from_config(stretched(20))
    rng = np.random.default_rng(3)
    for q in (np.zeros(20), rng.uniform(0.5 * arm20.lower, 0.5 * arm20.upper)):
        controller.set_target(controller.evaluate(q).state.tip[:2] + rng.normal(0, 0.02, 2))
        state = controller.robot.state(q)
        J, error = state.tip_jacobian[:2], controller.target_task.error(state)
        dJ = tip_jacobian_derivatives(state, (0, 1))                    # (k, m, j)
        expected = J.T @ J - np.einsum("kmj,m->kj", dJ, error)
        np.testing.assert_allclose(error_hessian(controller, q), expected, rtol=0, atol=1e-8)


def test_a_target_beyond_the_reach_straight_ahead_is_a_minimum_and_gets_no_escape() -> None:
    controller = fps_qp.Controller.from_config(stretched(5))
    controller.set_target([0.40, 0.0])
    step = controller.step(controller.q0, 0.01)
    assert controller.singular.escapes == 0 and step.fault is None
    np.testing.assert_allclose(step.qdot, 0.0, atol=1e-12)


# -- every goal reaches --------------------------------------------------------------------------

@pytest.mark.parametrize("links", [5, 20])
def test_every_goal_from_the_stretched_start_is_reached_by_every_method(links: int) -> None:
    escaped = 0
    for goal in sampled_goals(links):
        for method, (result, escapes) in run_every_method(stretched(links, f"scene.goal={goal}")).items():
            assert result.status == "reached", (links, goal, method, result.summary())
            escaped += escapes
    assert escaped >= 4 * 4          # the on-axis goals needed the escape, for every method


@pytest.mark.parametrize("links", [5, 20])
def test_goals_along_the_arm_with_obstacles_beside_it_are_reached_clear_of_them(links: int) -> None:
    obstacles = [{"center": list(center), "radius": radius} for center, radius in OBSTACLES[links]]
    start = fps_qp.Controller.from_config(stretched(links, f"scene.obstacles={obstacles}"))
    start_clearance = start.evaluate(start.q0).min_clearance_m
    for x in (0.08, 0.16, 0.24):
        config = stretched(links, f"scene.obstacles={obstacles}", f"scene.goal={[x, 0.0]}")
        for method, (result, escapes) in run_every_method(config).items():
            assert result.status == "reached" and escapes >= 1, (links, x, method, result.summary())
            # The escape bent the arm away from the obstacles, not into them.
            assert result.min_clearance_m >= start_clearance - 1e-3, (links, x, method, result.min_clearance_m)


def test_a_stretched_ur5_reaches_down_its_own_axis() -> None:
    # The same saddle in 3-D: the UR5 upright and stretched, a goal 25 cm back down the arm
    # along the singular direction of its position Jacobian.
    config = fps_qp.load_config(EXPERIMENTS / "ur5_shelf.yaml", ["scene.obstacles=[]", "robot.initial_q_deg=[0,-90,0,-90,0,0]",
                                                                  "controller.stall_iterations=1000"])
    start = fps_qp.Controller.from_config(config)
    state = start.evaluate(start.q0).state
    u, sigma, _ = np.linalg.svd(state.tip_jacobian)
    assert sigma[-1] < 1e-9 * sigma[0]                       # singular
    goal = state.tip - 0.25 * u[:, -1] * np.sign(u[2, -1])    # toward the base
    for method, (result, escapes) in run_every_method(config.replace({"scene.goal": goal.tolist()})).items():
        assert result.status == "reached" and escapes >= 1, (method, result.summary())


def test_the_case_studies_never_escape() -> None:
    # The detection is inactive where the arm is not stuck: nothing changes, bit for bit.
    for name in ("case_study_1.yaml", "case_study_2.yaml"):
        for method, overrides in METHODS.items():
            config = fps_qp.load_config(EXPERIMENTS / name, [f"controller.method={method}",
                                                             *[f"{k}={v}" for k, v in overrides.items()]])
            controller = fps_qp.Controller.from_config(config)
            assert fps_qp.run(config, controller=controller).status == "reached"
            assert controller.singular.escapes == 0, (name, method)


def test_the_escape_side_ignores_a_rounding_level_method_step() -> None:
    """Goals 1e-13 m either side of the arm's axis give a method step of ~1e-12 rad/s that
    leans either way: the escape picks the same side (the clearer one) for both."""
    steps = []
    for y in (1e-13, -1e-13):
        config = fps_qp.load_config(EXPERIMENTS / "case_study_2.yaml", [
            f"scene.goal=[0.15, {y}]", "scene.obstacles=[{center: [0.2, 0.03], radius: 0.01}]",
            "scene.obstacle_influence=0.05"])
        controller = fps_qp.Controller.from_config(config)
        controller.set_target(np.array([0.15, y]))
        steps.append(controller.step(controller.q0, 0.01))
        assert controller.singular.escapes == 1
    np.testing.assert_allclose(steps[0].q_next, steps[1].q_next, atol=1e-9)


def test_the_escape_keeps_the_branch_the_method_leans_to() -> None:
    """A WLN control of Tables 1-4 (5 links, K = 1, W at FPS's floor): the escape fires near
    the stretched arm where WLN's own small step leans to one elbow branch. Stepping to the
    other branch made this run fold into itself 34,000 iterations later; kept, it reaches."""
    config = fps_qp.load_config(EXPERIMENTS / "case_study_2.yaml", [
        "controller.method=wln", "weights.primary=5000", "controller.solver=closed-form",
        "controller.hard_joint_limits=false", "controller.gain=1", "weights.obstacle=2e6",
        "scene.obstacle_influence=0.01"])
    controller = fps_qp.Controller.from_config(config)
    result = fps_qp.run(config, controller=controller)
    assert controller.singular.escapes >= 1
    assert result.reached, result.reason
