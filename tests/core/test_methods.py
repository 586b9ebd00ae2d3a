"""The methods: the QP equals the closed form, GGPM descends z, hard limits hold."""

from __future__ import annotations

import numpy as np
import pytest

from fps_qp.limits import JointPositionLimit, JointVelocityLimit, ObstacleDamper
from fps_qp.methods.gradient_projection import (ClosedLoopInverseKinematics, GradientProjection, damped_pseudo_inverse,
                                                null_space_projection)
from fps_qp.methods.potential import SecondaryPotential, tip_jacobian_derivatives
from fps_qp.methods.solvers import available_solvers, load_profile
from fps_qp.methods.wln import WeightedLeastNorm
from fps_qp.tasks import DampingTask, EndEffectorTask, JointLimitTask, ObstacleTask, assemble_objective

from ..conftest import make_step, random_configurations


def paper_tasks(robot, step):
    return [step.primary, ObstacleTask(2e7, step.influence_distance),
            JointLimitTask(50, robot.lower, robot.upper, np.radians(10)), DampingTask(50)]


def with_primary(step, *others):
    return [step.primary, *others]


def test_closed_form_is_eq22(arm5, scene) -> None:
    q = np.radians([10, 60, 40, -30, 50])
    step = make_step(arm5, q, scene)
    tasks = paper_tasks(arm5, step)
    qdot = WeightedLeastNorm().step(step.tick, tasks, [])
    H, _ = assemble_objective(tasks, step.tick)
    J = step.task_jacobian
    np.testing.assert_allclose(qdot, np.linalg.inv(H) @ (J.T @ (1e5 * step.xdot)), rtol=1e-12)


@pytest.mark.parametrize("solver", available_solvers())
@pytest.mark.parametrize("links", [5, 20])
def test_unconstrained_qp_equals_closed_form(solver: str, links: int, scene) -> None:
    from fps_qp.robot import Robot
    robot = Robot.planar_chain(links, 0.335 / links)
    profile = load_profile(solver)
    for q in random_configurations(robot, 4, seed=links):
        step = make_step(robot, q, scene)
        tasks = paper_tasks(robot, step)
        closed = WeightedLeastNorm().step(step.tick, tasks, [])
        qp = WeightedLeastNorm(profile).step(step.tick, tasks, [])
        scale = np.linalg.norm(closed)
        assert np.linalg.norm(qp - closed) <= profile.agreement_rtol * scale, (solver, qp, closed)


@pytest.mark.parametrize("solver", available_solvers())
def test_hard_joint_bounds_hold_for_one_step(solver: str, arm5, scene) -> None:
    # Joint 2 sits just inside its upper limit; the target pulls it past.
    q = np.radians([0, 99.5, 0, 0, 0])
    step = make_step(arm5, q, scene, target=np.array([-0.05, 0.25]), gain=50.0)
    tasks = with_primary(step, DampingTask(1e-3))
    free = WeightedLeastNorm().step(step.tick, tasks, [])
    assert (q + free * step.dt)[1] > arm5.upper[1]  # the scenario really pushes past the limit
    limits = [JointPositionLimit(arm5.lower, arm5.upper), JointVelocityLimit(6.0, 5)]
    qdot = WeightedLeastNorm(load_profile(solver)).step(step.tick, tasks, limits)
    q_next = q + qdot * step.dt
    tol = 1e-6 if load_profile(solver).kind == "first-order" else 1e-9
    assert np.all(q_next <= arm5.upper + tol) and np.all(q_next >= arm5.lower - tol)
    assert np.all(np.abs(qdot) <= 6.0 + tol / step.dt)


@pytest.mark.parametrize("solver", available_solvers())
def test_obstacle_damper_keeps_clearance_to_first_order(solver: str, arm5) -> None:
    from fps_qp.scene import Obstacle, Scene
    # The stretched arm with an obstacle 15 mm above link 3; the target pulls the tip up hard.
    scene = Scene(goal=np.zeros(2), obstacles=(Obstacle([0.17, 0.025], 0.01),), obstacle_influence=0.02)
    step = make_step(arm5, np.zeros(5), scene, target=np.array([0.30, 0.15]), gain=80.0)
    tasks = with_primary(step, DampingTask(1.0))
    ds = 0.008
    rows = step.pairs.rows(step.state)
    before = step.pairs.clearance
    assert np.all(before > ds)
    free = WeightedLeastNorm().step(step.tick, tasks, [])
    assert np.any(before - rows @ free * step.dt < ds)   # without the damper the gap closes past d_s
    profile = load_profile(solver)
    qdot = WeightedLeastNorm(profile).step(step.tick, tasks, [ObstacleDamper(1.0, ds, 0.03, step.dt)])
    predicted = before - rows @ qdot * step.dt          # first-order clearance after the step
    tol = 1e-6 if profile.kind == "first-order" else 1e-9
    assert np.all(predicted >= ds - tol)


def test_potential_gradient_matches_finite_differences(arm5, scene) -> None:
    pot = SecondaryPotential(arm5.lower, arm5.upper, joint_limit_gain=1.0, obstacle_gain=1e-5, singularity_gain=2.0,
                             influence=scene.obstacle_influence)

    def z(q):
        step = make_step(arm5, q, scene)
        return pot.value(step.tick, step.task_jacobian, (0, 1))

    for q in random_configurations(arm5, 4, seed=21, spread=0.9):
        step = make_step(arm5, q, scene)
        g = pot.gradient(step.tick, step.task_jacobian, (0, 1))
        fd = np.zeros(5)
        for k in range(5):
            dq = np.zeros(5)
            dq[k] = 1e-6
            fd[k] = (z(q + dq) - z(q - dq)) / 2e-6
        np.testing.assert_allclose(g, fd, rtol=1e-4, atol=1e-6)


def test_jacobian_derivatives_match_finite_differences(arm20, scene) -> None:
    q = random_configurations(arm20, 1, seed=2)[0]
    d = tip_jacobian_derivatives(arm20.state(q), (0, 1))
    for k in [0, 7, 19]:
        dq = np.zeros(20)
        dq[k] = 1e-6
        fd = (arm20.state(q + dq).tip_jacobian[:2] - arm20.state(q - dq).tip_jacobian[:2]) / 2e-6
        np.testing.assert_allclose(d[k], fd, atol=1e-7)


@pytest.mark.parametrize("name", ["ggpm", "clik"])
def test_gradient_projection_descends_z_without_moving_the_tip(name: str, arm5, scene) -> None:
    pot = SecondaryPotential(arm5.lower, arm5.upper, 1.0, 1e-5, 1.0, influence=scene.obstacle_influence)
    q = np.radians([40, 80, -60, 85, 30])
    step = make_step(arm5, q, scene, target=arm5.state(q).tip[:2])   # zero primary error
    kind = {"ggpm": GradientProjection, "clik": ClosedLoopInverseKinematics}[name]
    method = kind(pot, alpha=1.0, damping=np.sqrt(50 / 1e5))    # the default: the WLN damping
    qdot = method.step(step.tick, [step.primary], [])
    z0 = pot.value(step.tick, step.task_jacobian, (0, 1))
    after = make_step(arm5, q + 1e-3 * qdot, scene)
    z1 = pot.value(after.tick, after.task_jacobian, (0, 1))
    assert z1 < z0
    # Pure self-motion, whatever the damping of the primary term: the tip velocity is rounding.
    assert np.linalg.norm(step.task_jacobian @ qdot) < 1e-13 * np.linalg.norm(qdot)


def _projector_columns(J: np.ndarray) -> np.ndarray:
    """``N`` column by column, through :func:`null_space_projection` of the unit vectors."""
    return np.column_stack([null_space_projection(J, e) for e in np.eye(J.shape[1])])


@pytest.mark.parametrize("links", [5, 20])
def test_the_null_space_term_is_an_exact_projector_on_planar_arms(links: int) -> None:
    from fps_qp.robot import Robot
    robot = Robot.planar_chain(links, 0.335 / links)
    rng = np.random.default_rng(links)
    stretched = [np.zeros(links), np.r_[0.3, np.zeros(links - 1)]]          # singular: rank 1
    for q in stretched + random_configurations(robot, 20, seed=links, spread=1.0):
        J = robot.state(q).tip_jacobian[:2]
        N = _projector_columns(J)
        scale = np.linalg.norm(J, 2)
        for v in rng.normal(size=(5, links)):
            assert np.linalg.norm(J @ null_space_projection(J, v)) <= 1e-14 * scale * np.linalg.norm(v)
        np.testing.assert_allclose(N @ N, N, atol=1e-14)                    # a projector,
        np.testing.assert_allclose(N, N.T, atol=1e-14)                      # orthogonal,
        rank = 1 if any(q is s for s in stretched) else 2
        assert round(np.trace(N)) == links - rank                           # onto the null space
        # The damped I - J^+ J of the old code is not one: J (I - J^+ J) = rho^2 (J J^T + rho^2 I)^-1 J.
        if rank == 2:
            damped = np.eye(links) - damped_pseudo_inverse(J, np.sqrt(50 / 1e5)) @ J
            assert np.linalg.norm(J @ damped, 2) > 1e-4 * scale


def test_damped_pseudo_inverse_is_eq9() -> None:
    J = np.array([[0.0, 0.1, 0.2], [0.3, 0.1, 0.0]])
    np.testing.assert_allclose(damped_pseudo_inverse(J, 0.05), J.T @ np.linalg.inv(J @ J.T + 0.05**2 * np.eye(2)))
    np.testing.assert_allclose(damped_pseudo_inverse(J, 0.0), np.linalg.pinv(J), atol=1e-12)


def test_closed_form_refuses_a_rank_deficient_h(arm5, scene) -> None:
    # The primary task alone (no damping): H = W J^T J has rank 2 of 5. LU would return a
    # step of rounding noise; the closed form must say H is singular instead.
    from fps_qp.errors import NoSolutionFound
    step = make_step(arm5, np.radians([10, 60, 40, -30, 50]), scene)
    with pytest.raises(NoSolutionFound, match="singular"):
        WeightedLeastNorm().step(step.tick, [step.primary], [])
