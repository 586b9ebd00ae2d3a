"""End to end through fps_qp.run: each method reaches case study 2; each failure reason
is produced by a scenario made to trigger it."""

from __future__ import annotations

import numpy as np
import pytest

import fps_qp
from fps_qp.errors import ConfigError, NoSolutionFound
from fps_qp.controller import Controller
from fps_qp.loop import LoopSettings, run_loop
from fps_qp.methods import Method
from fps_qp.tasks import EndEffectorTask
from fps_qp.robot import Robot
from fps_qp.scene import Scene

from ..conftest import EXPERIMENTS


def case_study_2(*overrides: str) -> fps_qp.Config:
    return fps_qp.load_config(EXPERIMENTS / "case_study_2.yaml", list(overrides))


CLOSED_FORM = ("controller.solver=closed-form", "controller.hard_joint_limits=false")


@pytest.mark.parametrize("method, overrides", [
    ("fps", ()), ("wln", ()),                        # the config's QP with hard joint bounds
    ("fps", CLOSED_FORM), ("wln", CLOSED_FORM),      # the paper's Eq. (22)
    ("ggpm", CLOSED_FORM), ("clik", CLOSED_FORM),
])
def test_each_method_completes_case_study_2(method: str, overrides: tuple[str, ...]) -> None:
    result = fps_qp.run(case_study_2(f"controller.method={method}", *overrides))
    assert result.reached, result.summary()
    assert result.final_error_m <= 0.005
    assert result.min_clearance_m > 0
    if not overrides:
        assert result.max_joint_limit_excess_rad <= 1e-9
    assert result.waypoints_reached == result.waypoints
    np.testing.assert_allclose(result.path[-1], [0.002, 0.140])


def test_qp_path_matches_closed_form_run() -> None:
    closed = fps_qp.run(case_study_2("controller.method=wln", *CLOSED_FORM))
    qp = fps_qp.run(case_study_2("controller.method=wln", "controller.hard_joint_limits=false"))
    assert qp.iterations == closed.iterations
    np.testing.assert_allclose(qp.trajectory_q, closed.trajectory_q, atol=1e-7)


def test_hard_joint_limits_hold_over_a_whole_run() -> None:
    # Tight limits and no joint-limit task: without bounds the run would leave the limits.
    free = fps_qp.run(case_study_2("robot.initial_q_deg=[0, 0, 0, 0, 0]", "controller.method=wln",
                                   "weights.joint_limit=0", "controller.hard_joint_limits=false",
                                   "robot.planar_chain={links: 5, link_length: 0.067, joint_limit_deg: 60}"))
    assert free.max_joint_limit_excess_rad > 1e-3
    bounded = fps_qp.run(free_config := case_study_2(
        "controller.method=wln", "weights.joint_limit=0", "controller.solver=daqp",
        "controller.hard_joint_limits=true",
        "robot.planar_chain={links: 5, link_length: 0.067, joint_limit_deg: 60}"))
    assert bounded.max_joint_limit_excess_rad <= 1e-9, bounded.summary()
    assert free_config.controller.hard_joint_limits


# -- failure reasons -----------------------------------------------------------------------

def test_budget() -> None:
    result = fps_qp.run(case_study_2("controller.max_iterations=5"))
    assert (result.status, result.reason_code) == ("failed", "budget")
    assert result.iterations == 5 and "iteration budget" in result.reason


def test_wall_time_budget() -> None:
    result = fps_qp.run(case_study_2("controller.max_wall_time_s=1e-6"))
    assert result.reason_code == "budget" and "wall-time" in result.reason


def test_collision_of_a_link_with_an_obstacle() -> None:
    # An obstacle in the links' sweep below the path, with the obstacle task switched off.
    result = fps_qp.run(case_study_2("scene.obstacles=[{center: [0.13, -0.045], radius: 0.01}]",
                                     "scene.obstacle_influence=0", "controller.method=wln"))
    assert result.reason_code == "collision", result.summary()
    assert "penetrates obstacle 1" in result.reason


def test_goal_unreachable() -> None:
    result = fps_qp.run(case_study_2("scene.goal=[0.5, 0.0]"))
    assert result.reason_code == "goal_unreachable" and result.iterations == 0


def test_goal_in_obstacle() -> None:
    result = fps_qp.run(case_study_2("scene.goal=[0.10, 0.16]"))
    assert result.reason_code == "goal_in_obstacle"


def test_start_in_collision() -> None:
    result = fps_qp.run(case_study_2("scene.obstacles=[{center: [0.2, 0.005], radius: 0.01}]"))
    assert result.reason_code == "start_in_collision"
    crossed = fps_qp.run(case_study_2("robot.initial_q_deg=[0, 100, 100, 100, 0]",
                                      "robot.planar_chain={links: 5, link_length: 0.067, joint_limit_deg: 120}"))
    assert crossed.reason_code == "start_in_collision" and "cross" in crossed.reason


U_TRAP = "[{center: [0.06, 0.17], radius: 0.012}, {center: [0.03, 0.175], radius: 0.012}, " \
         "{center: [0.0, 0.178], radius: 0.012}, {center: [-0.03, 0.175], radius: 0.012}]"


def test_planner_stalled_and_the_complete_planner_gets_through() -> None:
    # A cup of obstacles between the start and a goal behind it, open away from the start.
    trap = ("scene.goal=[0.0, 0.20]", f"scene.obstacles={U_TRAP}")
    stalled = fps_qp.run(case_study_2(*trap, "planner.algorithm=descent"))
    assert stalled.reason_code == "planner_stalled", stalled.summary()
    planned = fps_qp.run(case_study_2(*trap, "planner.algorithm=astar", "controller.max_iterations=1"))
    assert planned.reason_code == "budget" and planned.waypoints > 2


def test_no_path() -> None:
    ring = [{"center": [0.1 + 0.03 * np.cos(a), 0.15 + 0.03 * np.sin(a)], "radius": 0.012}
            for a in np.linspace(0, 2 * np.pi, 10, endpoint=False)]
    cfg = case_study_2("scene.goal=[0.1, 0.15]").replace({"scene.obstacles": ring})
    result = fps_qp.run(cfg)
    assert result.reason_code == "no_path"


class _Scripted(Method):
    """A method that does what the test says, to drive the loop into one failure."""

    name = "scripted"

    def __init__(self, step):
        self._step = step

    def step(self, tick, tasks, limits):
        return self._step(tick)


def _loop(method, robot=None, q0=None):
    robot = robot or Robot.planar_chain(5, 0.067, 180.0)
    scene = Scene(goal=np.array([0.0, 0.3]))
    path = np.array([[0.335, 0.0], [0.0, 0.3]])
    controller = Controller(robot, scene, [EndEffectorTask(1e5)], [], method, q0=q0)
    return run_loop(controller, path, LoopSettings())


def test_self_collision() -> None:
    fold = np.array([0.0, 3.0, 3.0, 3.0, 0.0])       # folds links 2-4 over each other
    outcome = _loop(_Scripted(lambda s: fold))
    assert outcome.reason_code == "self_collision" and "cross" in outcome.reason


def test_non_finite() -> None:
    outcome = _loop(_Scripted(lambda s: np.full(5, np.nan)))
    assert outcome.reason_code == "non_finite" and outcome.iterations == 0


def test_solver_failed() -> None:
    def fail(step):
        raise NoSolutionFound("daqp", "infeasible")
    outcome = _loop(_Scripted(fail))
    assert outcome.reason_code == "solver_failed" and "daqp" in outcome.reason


def test_closed_form_with_hard_constraints_is_rejected() -> None:
    with pytest.raises(ConfigError, match="hard constraints need the QP form"):
        case_study_2("controller.solver=closed-form")
    with pytest.raises(ConfigError, match="hard constraints need the QP form"):
        case_study_2("controller.method=ggpm")


def test_a_planar_arm_mounted_off_the_origin_plans_and_reaches(tmp_path) -> None:
    # Case study 2 moved bodily to a base at (0.5, 0.2): the arm, its goal and its obstacles.
    from fps_qp.urdf import planar_chain_urdf

    base = np.array([0.5, 0.2])
    urdf = planar_chain_urdf(5, 0.067, 100.0).replace('<origin xyz="0 0 0" rpy="0 0 0"/>\n    <axis',
                                                      f'<origin xyz="{base[0]} {base[1]} 0" rpy="0 0 0"/>\n    <axis', 1)
    assert f'xyz="{base[0]} {base[1]} 0"' in urdf
    (tmp_path / "arm.urdf").write_text(urdf)
    at_origin = case_study_2()
    obstacles = [{"center": list(np.asarray(o.center) + base), "radius": o.radius}
                 for o in at_origin.scene.obstacles]
    moved = at_origin.replace({"robot.urdf": str(tmp_path / "arm.urdf"),
                               "scene.goal": list(np.asarray(at_origin.scene.goal) + base),
                               "scene.obstacles": obstacles})
    result = fps_qp.run(moved)
    reference = fps_qp.run(at_origin)
    assert result.reached, result.reason
    np.testing.assert_allclose(result.trajectory_tip[0], [0.835, 0.2], atol=1e-12)
    # The planner's grid is centred on the base, so the moved scene is planned like the original.
    assert abs(result.iterations - reference.iterations) <= 0.02 * reference.iterations
    np.testing.assert_allclose(result.path - base, reference.path, atol=1e-9)
