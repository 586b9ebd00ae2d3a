"""Shared fixtures: the paper's arms, a scene, and a one-tick builder."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import settings

# CI runs the property tests on fixed examples (FPS_QP_HYPOTHESIS_PROFILE=ci in .ci/run), so
# that a fresh machine runs exactly what passed here; a local run keeps exploring at random.
settings.register_profile("ci", derandomize=True, database=None)
if os.environ.get("FPS_QP_HYPOTHESIS_PROFILE"):
    settings.load_profile(os.environ["FPS_QP_HYPOTHESIS_PROFILE"])

from fps_qp.geometry import link_obstacle_pairs
from fps_qp.robot import Robot
from fps_qp.scene import Obstacle, Scene
from fps_qp.tasks import EndEffectorTask, Tick

REPO = Path(__file__).resolve().parent.parent
EXPERIMENTS = REPO / "experiments"


@pytest.fixture(scope="session")
def arm5() -> Robot:
    return Robot.planar_chain(5, 0.067, 100.0)


@pytest.fixture(scope="session")
def arm20() -> Robot:
    return Robot.planar_chain(20, 0.01675, 100.0)


@pytest.fixture
def scene() -> Scene:
    return Scene(goal=np.array([0.002, 0.14]),
                 obstacles=(Obstacle([0.24, 0.13], 0.012), Obstacle([0.12, 0.18], 0.012),
                            Obstacle([0.20, -0.075], 0.012), Obstacle([0.08, -0.055], 0.012),
                            Obstacle([0.30, 0.05], 0.012)),
                 obstacle_influence=0.04)


class StepCase:
    """One tick at ``q`` (``tick``) with a planar end-effector task tracking ``target``
    (``primary``, weight 1e5), and the values the tests hold the tasks and methods to."""

    def __init__(self, tick: Tick, primary: EndEffectorTask, influence: float) -> None:
        self.tick = tick
        self.primary = primary
        self.influence_distance = influence
        self.state, self.pairs, self.dt = tick.state, tick.pairs, tick.dt
        self.task_jacobian = primary.jacobian(tick.state)
        self.error = primary.error(tick.state)
        self.xdot = primary.commanded_velocity(tick.state, tick.dt)


def make_step(robot: Robot, q: np.ndarray, scene: Scene, target: np.ndarray | None = None,
              gain: float = 10.0, dt: float = 0.01, weight: float = 1e5) -> StepCase:
    state = robot.state(q)
    pairs = link_obstacle_pairs(state, scene)
    target = state.tip[:2] + np.array([-0.01, 0.02]) if target is None else target
    primary = EndEffectorTask(weight, gain=gain, max_tip_speed=np.inf)
    primary.set_target(target)
    return StepCase(Tick(state, pairs, dt), primary, scene.obstacle_influence)


def random_configurations(robot: Robot, count: int, seed: int = 0, spread: float = 0.8) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    return [rng.uniform(spread * robot.lower, spread * robot.upper) for _ in range(count)]
