"""One run from a :class:`~fps_qp.config.Config`: build, check, plan, loop, write.

This is what ``fps-qp run`` does, one call away in Python::

    import fps_qp
    result = fps_qp.run(fps_qp.load_config("experiments/case_study_2.yaml"), out_dir="runs/cs2")
"""

from __future__ import annotations

import dataclasses
import math
import sys
import xml.etree.ElementTree as ElementTree

from pathlib import Path

import numpy as np

from .config import MAX_LINKS, Config, config_to_dict
from .results import REASON_CODES, SCHEMA_VERSION, RunResult
from .errors import ConfigError, NoSolutionFound, PlanningError, UrdfError
from .limits import JointPositionLimit, JointVelocityLimit, ObstacleDamper
from .loop import LoopOutcome, LoopSettings, capsule_pairs, configuration_faults, run_loop
from .methods.gradient_projection import GradientProjection
from .methods.potential import SecondaryPotential
from .methods.solvers import CLOSED_FORM, load_profile
from .methods.wln import WeightedLeastNorm
from .planning import plan_path
from .robot import Robot, bundled_urdf
from .scene import Obstacle, Scene
from .scheduling import FpsScheduler
from .task_space import TaskSpace, slerp_path
from .tasks import DampingTask, EndEffectorTask, JointLimitTask, ObstacleTask

__all__ = ["RunResult", "run", "build_robot", "build_scene", "build_method", "build_task", "initial_configuration",
           "REASON_CODES", "SCHEMA_VERSION"]

MAX_GRID_CELLS = 5_000_000
"""Largest planner grid ``run`` accepts (about 0.6 GB and a few seconds of A*); the default
2 mm grid over the paper's 335 mm arm has ~115,000 cells."""


# -- building -----------------------------------------------------------------------------

def build_robot(config: Config) -> Robot:
    """The arm the config names, with its link radii.

    Raises:
        ConfigError: The URDF is missing, does not load, lacks the end-effector frame, or a
            locked joint or a link radius does not fit it.
    """
    rc = config.robot
    file = config.source or None
    locked = dict(rc.locked_joints or {})
    try:
        if rc.planar_chain is not None:
            pc = rc.planar_chain
            robot = Robot.planar_chain(pc.links, pc.link_length, pc.joint_limit_deg)
            if (rc.end_effector or "tip") != "tip" or locked:
                robot = Robot(robot.model, rc.end_effector or "tip", robot.source, locked_q=locked)
        elif rc.example_robot_data is not None:
            robot = Robot.from_example_robot_data(rc.example_robot_data, rc.end_effector, locked_q=locked)
        else:
            path = Path(rc.urdf)
            if not path.is_absolute() and config.source:
                path = Path(config.source).resolve().parent / path
            if not path.is_file() and bundled_urdf(rc.urdf) is not None:
                path = bundled_urdf(rc.urdf)
            if path.is_file():
                _precheck_urdf(path, file)
            robot = Robot.from_urdf(path, rc.end_effector or "tip", locked_q=locked)
    except UrdfError as err:
        text = str(err)
        if text.startswith("robot.locked_joints: "):
            raise ConfigError("robot.locked_joints", text.split(": ", 1)[1], file) from err
        source = ("robot.example_robot_data" if rc.example_robot_data is not None else
                  "robot.urdf" if rc.urdf is not None else "robot.planar_chain")
        key = "robot.end_effector" if "no frame named" in text else source
        raise ConfigError(key, text, file) from err
    if rc.link_radii is not None:
        radii = np.asarray(rc.link_radii, dtype=float)
        if radii.size not in (1, robot.n):
            raise ConfigError("robot.link_radii", f"needs one value per link ({robot.n}) or one for all, "
                              f"got {radii.size}", file)
        robot.link_radii = np.broadcast_to(radii, (robot.n,)).copy()
    return robot


def build_obstacle_pairs(config: Config, robot: Robot, scene: Scene):
    """``state -> ObstaclePairs``: capsules around the links (``robot.collision: capsules``)
    or the URDF's collision geometry through coal (``urdf``), called right after
    ``robot.state`` (it reuses that pass's placements).

    Raises:
        ConfigError: ``urdf`` for a model without collision geometry (or its meshes).
    """
    if config.robot.collision == "capsules":
        return capsule_pairs(robot, scene)
    from .collision import ExactDistances

    try:
        exact = ExactDistances.from_robot(robot, scene.obstacles)
    except UrdfError as err:
        raise ConfigError("robot.collision", str(err), config.source or None) from err
    return lambda state: exact.pairs(robot.pinocchio_q(state.q), robot.data, kinematics_done=True)


def build_task(config: Config, robot: Robot) -> TaskSpace:
    """The task space: ``controller.task``, or for ``auto`` planar for a planar arm, else
    position.

    Raises:
        ConfigError: The goal's size does not fit the task.
    """
    c = config.controller
    file = config.source or None
    goal = config.scene.goal
    kind = c.task
    if kind == "auto":
        kind = "planar" if robot.is_planar else "position"
    want = 2 if kind == "planar" else 3
    if len(goal) != want:
        raise ConfigError("scene.goal", f"the {kind} task needs {want} values "
                          f"({'x, y' if want == 2 else 'x, y, z'}), got {len(goal)}"
                          + (f" (controller.task: auto picks {kind} for this arm)" if c.task == "auto" else ""),
                          file)
    if kind == "planar":
        for i, o in enumerate(config.scene.obstacles):
            if o.shape != "cylinder":
                raise ConfigError(f"scene.obstacles[{i}].shape", "a planar task takes vertical cylinders only "
                                  "(a sphere needs controller.task: position or pose)", file)
    if config.scene.goal_orientation is not None and kind != "pose":
        raise ConfigError("scene.goal_orientation", f"is for controller.task: pose (the task is {kind})", file)
    axes = config.weights.task_axes
    if axes is not None and len(axes) != TaskSpace(kind).dim:
        raise ConfigError("weights.task_axes", f"the {kind} task has {TaskSpace(kind).dim} rows, got {len(axes)} values",
                          file)
    return TaskSpace(kind, math.radians(c.orientation_tolerance_deg), c.max_tip_angular_speed)


def _precheck_urdf(path: Path, file: str | None) -> None:
    """Reject what is not a URDF document before the C++ parser sees it (it prints to stderr)."""
    try:
        root = ElementTree.parse(path).getroot()
    except ElementTree.ParseError as err:
        raise ConfigError("robot.urdf", f"{path}: does not load as URDF (not well-formed XML: {err})", file) from err
    except OSError as err:
        raise ConfigError("robot.urdf", f"{path}: cannot be read ({err.strerror or err})", file) from err
    if root.tag != "robot":
        raise ConfigError("robot.urdf", f"{path}: does not load as URDF (the root element is <{root.tag}>, "
                          "not <robot>)", file)
    movable = [j for j in root.iter("joint") if j.get("type") not in ("fixed", None)]
    if len(movable) > MAX_LINKS:
        raise ConfigError("robot.urdf", f"{path}: {len(movable)} movable joints; fps-qp takes at most {MAX_LINKS}",
                          file)


def initial_configuration(config: Config, robot: Robot) -> np.ndarray:
    """``robot.initial_q_deg`` in radians, checked against the joint count and limits."""
    file = config.source or None
    if config.robot.initial_q_deg is None:
        return np.clip(np.zeros(robot.n), robot.lower, robot.upper)
    q = np.radians(np.asarray(config.robot.initial_q_deg, dtype=float))
    if q.size != robot.n:
        raise ConfigError("robot.initial_q_deg", f"needs one value per joint ({robot.n}), got {q.size}", file)
    outside = np.flatnonzero((q < robot.lower - 1e-12) | (q > robot.upper + 1e-12))
    if outside.size:
        i = int(outside[0])
        raise ConfigError("robot.initial_q_deg",
                          f"{robot.joint_names[i]} = {math.degrees(q[i]):g} deg is outside its limits "
                          f"[{math.degrees(robot.lower[i]):g}, {math.degrees(robot.upper[i]):g}] deg", file)
    return q


def build_scene(config: Config) -> Scene:
    """The scene the config names."""
    sc = config.scene
    return Scene(goal=np.array(sc.goal),
                 obstacles=tuple(Obstacle(np.array(o.center), o.radius, o.shape) for o in sc.obstacles),
                 obstacle_influence=sc.obstacle_influence,
                 goal_orientation=None if sc.goal_orientation is None else np.array(sc.goal_orientation))


def build_method(config: Config, robot: Robot):
    """``(method, scheduler)``: the IK method and, for ``fps``, its weight scheduler."""
    c, w, g = config.controller, config.weights, config.gradient
    file = config.source or None
    if c.method in ("ggpm", "clik"):
        if c.solver != CLOSED_FORM:
            raise ConfigError("controller.solver", f"{c.method} is a closed-form method; use solver {CLOSED_FORM!r}", file)
        damping = g.damping if g.damping is not None else math.sqrt(w.damping / w.primary) if w.primary > 0 else 0.0
        potential = SecondaryPotential(robot.lower, robot.upper, g.joint_limit_gain, g.obstacle_gain,
                                       g.singularity_gain)
        return GradientProjection(c.method, potential, g.alpha, damping, g.kp, c.max_tip_speed), None
    axes = None if w.task_axes is None else np.array(w.task_axes, dtype=float)
    tasks = [EndEffectorTask(w.primary, axes), ObstacleTask(w.obstacle),
             JointLimitTask(w.joint_limit, robot.lower, robot.upper, math.radians(w.joint_limit_margin_deg)),
             DampingTask(w.damping)]
    profile = None if c.solver == CLOSED_FORM else load_profile(c.solver)
    method = WeightedLeastNorm(
        tasks, profile,
        position_limit=JointPositionLimit(robot.lower, robot.upper) if c.hard_joint_limits else None,
        velocity_limit=JointVelocityLimit(c.max_joint_speed, robot.n) if c.max_joint_speed else None,
        damper=ObstacleDamper(c.damper_gain, c.safety_distance, c.damper_influence) if c.obstacle_dampers else None)
    scheduler = None
    if c.method == "fps":
        try:
            scheduler = FpsScheduler(config.fps, tasks)
        except ValueError as err:
            raise ConfigError("fps.tasks", str(err), file) from err
    return method, scheduler


def loop_settings(config: Config, task: TaskSpace | None = None) -> LoopSettings:
    c = config.controller
    return LoopSettings(dt=c.dt, tolerance=c.tolerance, gain=c.gain, max_tip_speed=c.max_tip_speed,
                        path_speed=c.path_speed, max_iterations=c.max_iterations,
                        max_wall_time_s=c.max_wall_time_s,
                        stall_iterations=c.stall_iterations, self_collision=c.self_collision,
                        task=task or TaskSpace())


# -- running ------------------------------------------------------------------------------

def run(config: Config, out_dir: str | Path | None = None, progress: bool = False) -> RunResult:
    """Run one experiment: checks, planning, the IK loop; write the files if ``out_dir``.

    A run that fails (for a reason found from the geometry or in the loop) returns a
    result with ``status == "failed"`` and its reason; it does not raise.

    Numerical trouble inside the method (a singular system, a backend that raises or
    returns no solution, a non-finite or misshapen velocity) ends the run with
    ``solver_failed`` or ``non_finite``; it never escapes as a raw exception.

    Raises:
        ConfigError: Input that cannot run at all (bad URDF, joint count, initial angle
            outside its limits, unknown solver, a planner grid over ``MAX_GRID_CELLS``):
            nothing is written.
    """
    robot = build_robot(config)
    q0 = initial_configuration(config, robot)
    scene = build_scene(config)
    task = build_task(config, robot)
    method, scheduler = build_method(config, robot)
    settings = loop_settings(config, task)
    solver = getattr(method, "solver_name", CLOSED_FORM)
    state = robot.state(q0)
    start = task.measure(state)
    obstacle_pairs = build_obstacle_pairs(config, robot, scene)
    path = np.zeros((0, task.width))

    def early(code: str, reason: str) -> RunResult:
        pairs = obstacle_pairs(state)
        outcome = LoopOutcome(q0[None, :], start[None, :], np.zeros(1, int), 0, 0.0,
                              float(pairs.clearance.min()) if len(pairs) else None, code, reason)
        return _result(config, robot, config.controller.method, solver, outcome, path, task)

    planner = config.planner
    if planner.max_reach is None:
        planner = dataclasses.replace(planner, max_reach=robot.reach)
    base = state.joint_points[0]
    _check_grid_size(planner, task, start, scene.goal, base, config.source or None)
    failure = _geometry_failure(robot, scene, state, config.controller.self_collision, obstacle_pairs)
    if failure is not None:
        result = early(*failure)
    else:
        try:
            path = _plan(task, start, scene, planner, base)
        except PlanningError as err:
            result = early(err.reason_code, str(err))
        else:
            bar = _progress_bar(len(path)) if progress else None
            outcome = run_loop(robot, scene, path, q0, _GuardedMethod(method, robot.n, solver), settings, scheduler,
                               progress=bar.update if bar else None, obstacle_pairs=obstacle_pairs)
            if bar:
                bar.close()
            result = _result(config, robot, config.controller.method, solver, outcome, path, task)
    if out_dir is not None:
        result.write(out_dir)
    return result


def _plan(task: TaskSpace, start: np.ndarray, scene: Scene, planner, base: np.ndarray) -> np.ndarray:
    """The tip's path in the task's own rows (a pose path turns the orientation along it)."""
    if task.kind == "planar":
        return plan_path(start, scene.goal, scene.obstacles, planner)
    from .planning.grid3d import plan_path_3d

    positions = plan_path_3d(start[:3], scene.goal, scene.obstacles, planner, base=base)
    if task.kind == "position":
        return positions
    goal_orientation = scene.goal_orientation if scene.goal_orientation is not None else start[3:]
    return slerp_path(positions, start[3:], goal_orientation)


def _check_grid_size(planner, task: TaskSpace, start: np.ndarray, goal: np.ndarray, base: np.ndarray,
                     file: str | None) -> None:
    """Refuse a planner grid too large to build (it would exhaust memory, or run for hours)."""
    if planner.algorithm == "none":
        return
    h = planner.resolution
    if task.kind != "planar":
        if planner.workspace is not None and len(planner.workspace) != 6:
            raise ConfigError("planner.workspace", "a 3-D task needs 6 values (xmin, xmax, ymin, ymax, zmin, zmax), "
                              f"got {len(planner.workspace)}", file)
        from .planning.grid3d import grid_cell_count_3d

        cells = float(grid_cell_count_3d(planner, start[:3], goal, base))
        where = "the 3-D workspace" if planner.workspace is None else f"{list(planner.workspace)} m"
    else:
        if planner.workspace is not None and len(planner.workspace) != 4:
            raise ConfigError("planner.workspace", "a planar task needs 4 values (xmin, xmax, ymin, ymax), "
                              f"got {len(planner.workspace)}", file)
        if planner.workspace is not None:
            xmin, xmax, ymin, ymax = planner.workspace
        else:
            reach = planner.max_reach
            xmin, xmax, ymin, ymax = -reach - h, reach + h, -reach - h, reach + h
        cells = (math.floor((xmax - xmin) / h) + 1.0) * (math.floor((ymax - ymin) / h) + 1.0)
        where = f"[{xmin:g}, {xmax:g}] x [{ymin:g}, {ymax:g}] m"
    if cells > MAX_GRID_CELLS:
        key = "planner.resolution" if planner.workspace is None else "planner.workspace"
        typical = " (0.01 m is typical in 3-D)" if task.kind != "planar" else ""
        raise ConfigError(key, f"the planner grid would have {cells:.3g} cells (resolution {h:g} m over "
                          f"{where}); at most {MAX_GRID_CELLS:,} are allowed: coarsen planner.resolution{typical} "
                          "or shrink planner.workspace", file)


class _GuardedMethod:
    """The IK method as the loop sees it: numerical failures become :class:`NoSolutionFound`.

    A singular system (``numpy.linalg.LinAlgError``), a floating-point trap or a velocity of
    the wrong shape then stops the run with ``solver_failed`` and the trajectory so far,
    instead of escaping as a raw exception.
    """

    def __init__(self, method, n: int, solver: str) -> None:
        self.method = method
        self.n = n
        self.solver = solver

    def __getattr__(self, name: str):
        return getattr(self.method, name)

    def step(self, step) -> np.ndarray:
        try:
            qdot = self.method.step(step)
        except NoSolutionFound:
            raise
        except (np.linalg.LinAlgError, ArithmeticError) as err:
            raise NoSolutionFound(self.solver, f"{type(err).__name__}: {err}") from err
        qdot = np.asarray(qdot, dtype=float)
        if qdot.shape != (self.n,):
            raise NoSolutionFound(self.solver, f"the joint velocity has shape {qdot.shape}, expected ({self.n},)")
        return qdot


def _geometry_failure(robot: Robot, scene: Scene, state, check_self: bool,
                      obstacle_pairs) -> tuple[str, str] | None:
    """Failures visible before the loop: goal out of reach or in an obstacle, start in collision."""
    goal = scene.goal
    base = state.joint_points[0, :goal.size]
    dist = float(np.linalg.norm(goal - base))
    lengths = robot.link_lengths
    inner = max(0.0, float(lengths.max() - (lengths.sum() - lengths.max())))
    if dist > robot.reach + 1e-12 or dist < inner - 1e-12:
        shape = "annulus" if goal.size == 2 else "shell"
        return ("goal_unreachable", f"the goal {goal.tolist()} m lies {dist:.4f} m from the first joint, outside "
                f"the reachable {shape} [{inner:.4f}, {robot.reach:.4f}] m")
    if scene.obstacles:
        clear = scene.point_clearance(goal[None, :])[0]
        inside = np.flatnonzero(clear < 0)
        if inside.size:
            return ("goal_in_obstacle", f"the goal {goal.tolist()} m lies inside obstacle {inside[0] + 1} "
                    f"(scene.obstacles[{inside[0]}])")
    fault = configuration_faults(robot, state, obstacle_pairs(state), check_self)
    if fault is not None:
        return ("start_in_collision", f"the initial configuration collides: {fault[1]}")
    return None


def _result(config: Config, robot: Robot, method: str, solver: str, outcome: LoopOutcome,
            path: np.ndarray, task: TaskSpace | None = None) -> RunResult:
    task = task or TaskSpace()
    scene_goal = np.asarray(config.scene.goal)
    q = outcome.trajectory_q
    excess = np.maximum(np.maximum(q - robot.upper, robot.lower - q), 0.0)
    final = outcome.trajectory_tip[-1]
    final_error = float(np.linalg.norm(final[:scene_goal.size] - scene_goal))
    orientation_error = None
    if task.kind == "pose":
        goal_q = (np.asarray(config.scene.goal_orientation) if config.scene.goal_orientation is not None
                  else outcome.trajectory_tip[0][3:])
        dot = abs(float(np.dot(final[3:] / np.linalg.norm(final[3:]), goal_q / np.linalg.norm(goal_q))))
        orientation_error = 2.0 * math.acos(min(1.0, dot))
    reached = outcome.reason_code is None
    return RunResult(
        status="reached" if reached else "failed", reason=outcome.reason, reason_code=outcome.reason_code,
        method=method, solver=solver, joint_names=robot.joint_names, iterations=outcome.iterations,
        waypoints=len(path), waypoints_reached=outcome.waypoints_reached, wall_time_s=outcome.wall_time_s,
        final_error_m=final_error, min_clearance_m=outcome.min_clearance,
        max_joint_limit_excess_rad=float(excess.max()) if excess.size else 0.0,
        config=config_to_dict(config), trajectory_q=q, trajectory_tip=outcome.trajectory_tip,
        trajectory_waypoint=outcome.trajectory_waypoint, path=path, dt=config.controller.dt,
        fps_weight_changes=[tuple(c) for c in outcome.weight_changes],
        iterations_per_waypoint=outcome.iterations_per_waypoint,
        task_space=task.kind, final_orientation_error_rad=orientation_error)


class _progress_bar:
    """A tqdm bar over waypoints on stderr (shown only on a terminal)."""

    def __init__(self, total: int) -> None:
        from tqdm import tqdm
        self.bar = tqdm(total=total, unit="wp", file=sys.stderr, disable=None, leave=False,
                        desc="IK loop")

    def update(self, iteration: int, reached: int, total: int) -> None:
        self.bar.n = reached
        self.bar.set_postfix_str(f"{iteration} it", refresh=True)

    def close(self) -> None:
        self.bar.close()


