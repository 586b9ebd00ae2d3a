"""The velocity dampers of ``limits/dampers.py``: the ``step`` form and the Faverjon-Tournassoud
/ NEO form ``J_ci qdot <= xi (c - d_s) / (d_i - d_s)`` both keep every clearance above the
safety distance to first order over random scenes; the neo rows are exactly that formula."""

from __future__ import annotations

import numpy as np
import pytest

import fps_qp
from fps_qp.geometry import link_obstacle_pairs
from fps_qp.limits import ObstacleDamper
from fps_qp.methods.solvers import available_solvers, load_profile
from fps_qp.methods.wln import WeightedLeastNorm
from fps_qp.robot import Robot
from fps_qp.scene import Obstacle, Scene
from fps_qp.tasks import DampingTask, EndEffectorTask, Tick

from ..conftest import EXPERIMENTS

DT = 0.01
SAFETY = 0.004       # d_s [m]
INFLUENCE = 0.03     # d_i [m]
FORMS = {"step": dict(form="step"), "neo": dict(form="neo", speed=1.0)}


def damper(form: str, dt_ref: float = DT) -> ObstacleDamper:
    return ObstacleDamper(0.5, SAFETY, INFLUENCE, dt_ref, **FORMS[form])


def random_scene_tick(rng: np.random.Generator, robot: Robot) -> tuple[Tick, np.ndarray, Scene]:
    """A configuration with 1-3 obstacles beside the links, every clearance above d_s and
    some inside d_i, and a target through the nearest obstacle (the primary task pulls a
    link into it)."""
    while True:
        q = rng.uniform(0.7 * robot.lower, 0.7 * robot.upper)
        state = robot.state(q)
        obstacles = []
        for _ in range(int(rng.integers(1, 4))):
            link = int(rng.integers(0, robot.n))
            a, b = state.joint_points[link, :2], state.joint_points[link + 1, :2]
            along = a + rng.uniform(0.2, 0.8) * (b - a)
            normal = np.array([-(b - a)[1], (b - a)[0]]) / np.linalg.norm(b - a)
            radius = float(rng.uniform(0.005, 0.015))
            gap = float(rng.uniform(SAFETY + 0.001, INFLUENCE))
            obstacles.append(Obstacle(along + rng.choice([-1, 1]) * (radius + gap) * normal, radius))
        scene = Scene(goal=np.zeros(2), obstacles=tuple(obstacles), obstacle_influence=0.0)
        pairs = link_obstacle_pairs(state, scene)
        if pairs.clearance.min() > SAFETY:
            target = obstacles[int(np.argmin([np.linalg.norm(o.center[:2] - state.tip[:2]) for o in obstacles]))]
            return Tick(state, pairs, DT), np.asarray(target.center[:2], dtype=float), scene


def primary(target: np.ndarray) -> EndEffectorTask:
    """Pulling hard (K = 30 1/s) at up to 1 m/s: a link closes at most ~1 cm in a step, so a
    pair outside d_i cannot cross d_s before it gets its row."""
    task = EndEffectorTask(1e5, gain=30.0, max_tip_speed=1.0)
    task.set_target(target)
    return task


@pytest.mark.parametrize("solver", available_solvers())
@pytest.mark.parametrize("form", list(FORMS))
def test_both_forms_keep_the_clearance_above_the_safety_distance_to_first_order(solver: str, form: str,
                                                                                arm5: Robot) -> None:
    rng = np.random.default_rng(17)
    profile = load_profile(solver)
    tol = 1e-6 if profile.kind == "first-order" else 1e-9
    pushed = 0
    for _ in range(25):
        tick, target, _ = random_scene_tick(rng, arm5)
        tasks = [primary(target), DampingTask(1.0)]
        rows, before = tick.pairs.rows(tick.state), tick.pairs.clearance
        free = WeightedLeastNorm().step(tick, tasks, [])
        limit = [damper(form)]
        G, h = limit[0].compute_qp_inequalities(tick)
        pushed += bool(np.any(G @ free > h))                  # the scene really pushes past a row
        qdot = WeightedLeastNorm(profile).step(tick, tasks, limit)
        predicted = before - rows @ qdot * DT                          # first order, every pair
        assert np.all(predicted >= SAFETY - tol), (form, predicted.min())
    assert pushed >= 5, pushed


def test_the_neo_rows_are_its_formula(arm5: Robot) -> None:
    rng = np.random.default_rng(4)
    neo = damper("neo")
    for _ in range(20):
        tick, _, _ = random_scene_tick(rng, arm5)
        active = tick.pairs.clearance < INFLUENCE
        rows = neo.compute_qp_inequalities(tick)
        np.testing.assert_array_equal(rows.G, tick.pairs.select(active).rows(tick.state))
        c = tick.pairs.clearance[active]
        np.testing.assert_allclose(rows.h, 1.0 * (c - SAFETY) / (INFLUENCE - SAFETY), rtol=1e-15, atol=0)
        assert len(neo.row_names(tick)) == rows.G.shape[0] == int(active.sum())
        # Independent of the step it is stated for (the step form's rate is xi / dt_ref).
        for dt_ref in (0.001, 0.05):
            np.testing.assert_array_equal(damper("neo", dt_ref).compute_qp_inequalities(tick).h, rows.h)
        np.testing.assert_allclose(damper("step", 0.05).compute_qp_inequalities(tick).h, 0.5 / 0.05 * (c - SAFETY),
                                   rtol=1e-14)
        # A tick longer than (d_i - d_s) / xi is held to the whole margin, never past it.
        long = Tick(tick.state, tick.pairs, 0.1)
        np.testing.assert_allclose(neo.compute_qp_inequalities(long).h, (c - SAFETY) / 0.1, rtol=1e-14)


def test_the_neo_damper_refuses_an_influence_inside_the_safety_distance() -> None:
    with pytest.raises(ValueError, match="influence > safety_distance"):
        ObstacleDamper(0.5, 0.01, 0.01, form="neo")
    with pytest.raises(ValueError, match="step, neo"):
        ObstacleDamper(0.5, 0.01, 0.02, form="barrier")


@pytest.mark.parametrize("form", list(FORMS))
def test_a_run_with_either_damper_form_keeps_the_safety_distance(form: str) -> None:
    # Case study 2 with the obstacle task off: only the dampers keep the links off the obstacles.
    config = fps_qp.load_config(EXPERIMENTS / "case_study_2.yaml", [
        "weights.obstacle=0", "controller.obstacle_dampers=true", f"controller.damper_form={form}",
        f"controller.safety_distance={SAFETY}", f"controller.damper_influence={INFLUENCE}",
        "controller.max_iterations=3000"])
    controller = fps_qp.Controller.from_config(config)
    damper_limit = [limit for limit in controller.limits if isinstance(limit, ObstacleDamper)]
    assert len(damper_limit) == 1 and damper_limit[0].form == form
    result = fps_qp.run(config, controller=controller)
    scene = controller.scene
    clearance = [link_obstacle_pairs(controller.robot.state(q), scene).clearance.min() for q in result.trajectory_q]
    assert min(clearance) >= SAFETY - 1e-4, (form, min(clearance), result.summary())
