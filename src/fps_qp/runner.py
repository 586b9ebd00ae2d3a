"""One run from a :class:`~fps_qp.config.Config`: build, check, plan, loop, write.

This is what ``fps-qp run`` does, one call away in Python::

    import fps_qp
    result = fps_qp.run(fps_qp.load_config("experiments/case_study_2.yaml"), out_dir="runs/cs2")
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import sys
import xml.etree.ElementTree as ElementTree
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .config import MAX_LINKS, Config, config_to_dict
from .errors import ConfigError, NoSolutionFound, PlanningError, UrdfError
from .geometry import link_obstacle_pairs
from .limits import JointPositionLimit, JointVelocityLimit, ObstacleDamper
from .loop import LoopOutcome, LoopSettings, configuration_faults, run_loop
from .methods.gradient_projection import GradientProjection
from .methods.potential import SecondaryPotential
from .methods.solvers import CLOSED_FORM, load_profile
from .methods.wln import WeightedLeastNorm
from .planning import plan_path
from .robot import Robot, bundled_urdf
from .scene import Obstacle, Scene
from .scheduling import FpsScheduler
from .tasks import DampingTask, EndEffectorTask, JointLimitTask, ObstacleTask

__all__ = ["RunResult", "run", "build_robot", "build_scene", "build_method", "initial_configuration",
           "REASON_CODES", "SCHEMA_VERSION"]

SCHEMA_VERSION = 1
MAX_GRID_CELLS = 5_000_000
"""Largest planner grid ``run`` accepts (about 0.6 GB and a few seconds of A*); the default
2 mm grid over the paper's 335 mm arm has ~115,000 cells."""
REASON_CODES = ("budget", "collision", "self_collision", "non_finite", "solver_failed", "goal_unreachable",
                "goal_in_obstacle", "start_in_collision", "planner_stalled", "no_path")


@dataclass
class RunResult:
    """The outcome of one run, as written to ``result.json`` (plus the arrays)."""

    status: str
    reason: str | None
    reason_code: str | None
    method: str
    solver: str
    joint_names: list[str]
    iterations: int
    waypoints: int
    waypoints_reached: int
    wall_time_s: float
    final_error_m: float
    min_clearance_m: float | None
    max_joint_limit_excess_rad: float
    config: dict
    trajectory_q: np.ndarray = field(repr=False)
    trajectory_tip: np.ndarray = field(repr=False)
    trajectory_waypoint: np.ndarray = field(repr=False)
    path: np.ndarray = field(repr=False)
    dt: float = 0.01
    fps_weight_changes: list[tuple[int, int, float]] = field(default_factory=list, repr=False)
    iterations_per_waypoint: list[int] = field(default_factory=list, repr=False)

    @property
    def reached(self) -> bool:
        return self.status == "reached"

    def to_json(self) -> dict[str, Any]:
        """The ``result.json`` document (schema version 1): finite numbers or null only."""
        per_wp = np.asarray(self.iterations_per_waypoint, dtype=float)
        doc = {
            "schema_version": SCHEMA_VERSION,
            "status": self.status,
            "reason": self.reason,
            "reason_code": self.reason_code,
            "method": self.method,
            "solver": self.solver,
            "joint_names": self.joint_names,
            "iterations": self.iterations,
            "waypoints": self.waypoints,
            "waypoints_reached": self.waypoints_reached,
            "wall_time_s": self.wall_time_s,
            "time_per_iteration_s": self.wall_time_s / self.iterations if self.iterations else None,
            "final_error_m": self.final_error_m,
            "min_clearance_m": self.min_clearance_m,
            "max_joint_limit_excess_rad": self.max_joint_limit_excess_rad,
            "iterations_per_waypoint": {
                "median": float(np.median(per_wp)) if per_wp.size else None,
                "max": float(per_wp.max()) if per_wp.size else None,
            },
            "fps": {"weight_changes": len(self.fps_weight_changes),
                    "final_scale": self.fps_weight_changes[-1][2] if self.fps_weight_changes else 1.0}
            if self.method == "fps" else None,
            "config": self.config,
        }
        return _finite(doc)

    def write(self, out_dir: str | Path) -> Path:
        """Write ``result.json``, ``trajectory.csv`` and ``path.csv`` (and ``fps_weights.csv``).

        What an earlier run left in the directory (its figures, FPS weights, rig log) is
        removed first, so that nothing in it describes another run.
        """
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        from .plots import RUN_FIGURES
        from .rig.player import LOG_NAME, PLOT_NAME
        for name in ("fps_weights.csv", *RUN_FIGURES, LOG_NAME, PLOT_NAME):
            (out / name).unlink(missing_ok=True)
        (out / "result.json").write_text(json.dumps(self.to_json(), indent=2, allow_nan=False) + "\n")
        with open(out / "trajectory.csv", "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["iteration", "t", "waypoint", *self.joint_names, "ee_x", "ee_y"])
            for k, (q, tip, wp) in enumerate(zip(self.trajectory_q, self.trajectory_tip, self.trajectory_waypoint)):
                w.writerow([k, repr(k * self.dt), int(wp), *map(repr, map(float, q)), *map(repr, map(float, tip[:2]))])
        with open(out / "path.csv", "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["x", "y"])
            for p in self.path:
                w.writerow([repr(float(p[0])), repr(float(p[1]))])
        if self.method == "fps":
            with open(out / "fps_weights.csv", "w", newline="") as fh:
                w = csv.writer(fh)
                w.writerow(["iteration", "waypoint", "scale"])
                w.writerows([[i, wp, repr(s)] for i, wp, s in self.fps_weight_changes])
        return out

    def summary(self) -> str:
        """One line for the terminal."""
        head = (f"{self.status}: {self.method}/{self.solver}, {self.iterations} iterations, "
                f"{self.waypoints_reached}/{self.waypoints} waypoints, {self.wall_time_s:.3f} s, "
                f"final error {self.final_error_m * 1000:.2f} mm")
        if self.min_clearance_m is not None:
            clear = self.min_clearance_m * 1000
            head += f", min clearance {clear:.2f} mm" if abs(clear) >= 0.01 else f", min clearance {clear * 1000:.1f} um"
        return head + (f" ({self.reason_code}: {self.reason})" if self.reason_code else "")


def _finite(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    if isinstance(obj, (float, np.floating)):
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, np.integer):
        return int(obj)
    return obj


# -- building -----------------------------------------------------------------------------

def build_robot(config: Config) -> Robot:
    """The arm the config names.

    Raises:
        ConfigError: The URDF is missing, does not load, or lacks the end-effector frame.
    """
    rc = config.robot
    file = config.source or None
    try:
        if rc.planar_chain is not None:
            pc = rc.planar_chain
            robot = Robot.planar_chain(pc.links, pc.link_length, pc.joint_limit_deg)
            if rc.end_effector != "tip":
                robot = Robot(robot.model, rc.end_effector, robot.source)
            return robot
        path = Path(rc.urdf)
        if not path.is_absolute() and config.source:
            path = Path(config.source).resolve().parent / path
        if not path.is_file() and bundled_urdf(rc.urdf) is not None:
            path = bundled_urdf(rc.urdf)
        if path.is_file():
            _precheck_urdf(path, file)
        return Robot.from_urdf(path, rc.end_effector)
    except UrdfError as err:
        key = "robot.end_effector" if rc.urdf is None or "no frame named" in str(err) else "robot.urdf"
        raise ConfigError(key, str(err), file) from err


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
    return Scene(goal=np.array(sc.goal), obstacles=tuple(Obstacle(np.array(o.center), o.radius) for o in sc.obstacles),
                 obstacle_influence=sc.obstacle_influence)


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
    tasks = [EndEffectorTask(w.primary), ObstacleTask(w.obstacle),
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


def loop_settings(config: Config) -> LoopSettings:
    c = config.controller
    return LoopSettings(dt=c.dt, tolerance=c.tolerance, gain=c.gain, max_tip_speed=c.max_tip_speed,
                        path_speed=c.path_speed, max_iterations=c.max_iterations,
                        max_wall_time_s=c.max_wall_time_s,
                        stall_iterations=c.stall_iterations, self_collision=c.self_collision)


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
    if scene.goal.size != 2:
        raise ConfigError("scene.goal", "a planar task needs 2 values", config.source or None)
    method, scheduler = build_method(config, robot)
    settings = loop_settings(config)
    solver = getattr(method, "solver_name", CLOSED_FORM)
    state = robot.state(q0)
    start_tip = state.tip[:2].copy()
    path = np.zeros((0, 2))

    def early(code: str, reason: str) -> RunResult:
        pairs = link_obstacle_pairs(state, scene)
        outcome = LoopOutcome(q0[None, :], start_tip[None, :], np.zeros(1, int), 0, 0.0,
                              float(pairs.clearance.min()) if len(pairs) else None, code, reason)
        return _result(config, robot, config.controller.method, solver, outcome, path)

    planner = config.planner
    if planner.max_reach is None:
        planner = dataclasses.replace(planner, max_reach=robot.reach)
    _check_grid_size(planner, config.source or None)
    failure = _geometry_failure(robot, scene, state, config.controller.self_collision)
    if failure is not None:
        result = early(*failure)
    else:
        try:
            path = plan_path(start_tip, scene.goal, scene.obstacles, planner)
        except PlanningError as err:
            result = early(err.reason_code, str(err))
        else:
            bar = _progress_bar(len(path)) if progress else None
            outcome = run_loop(robot, scene, path, q0, _GuardedMethod(method, robot.n, solver), settings, scheduler,
                               progress=bar.update if bar else None)
            if bar:
                bar.close()
            result = _result(config, robot, config.controller.method, solver, outcome, path)
    if out_dir is not None:
        result.write(out_dir)
    return result


def _check_grid_size(planner, file: str | None) -> None:
    """Refuse a planner grid too large to build (it would exhaust memory, or run for hours)."""
    h = planner.resolution
    if planner.workspace is not None:
        xmin, xmax, ymin, ymax = planner.workspace
    else:
        reach = planner.max_reach
        xmin, xmax, ymin, ymax = -reach - h, reach + h, -reach - h, reach + h
    cells = (math.floor((xmax - xmin) / h) + 1.0) * (math.floor((ymax - ymin) / h) + 1.0)
    if cells > MAX_GRID_CELLS:
        key = "planner.resolution" if planner.workspace is None else "planner.workspace"
        raise ConfigError(key, f"the planner grid would have {cells:.3g} cells (resolution {h:g} m over "
                          f"[{xmin:g}, {xmax:g}] x [{ymin:g}, {ymax:g}] m); at most {MAX_GRID_CELLS:,} are "
                          "allowed: coarsen planner.resolution or shrink planner.workspace", file)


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


def _geometry_failure(robot: Robot, scene: Scene, state, check_self: bool = True) -> tuple[str, str] | None:
    """Failures visible before the loop: goal out of reach or in an obstacle, start in collision."""
    goal = scene.goal
    base = state.joint_points[0, :2]
    dist = float(np.linalg.norm(goal - base))
    lengths = robot.link_lengths
    inner = max(0.0, float(lengths.max() - (lengths.sum() - lengths.max())))
    if dist > robot.reach + 1e-12 or dist < inner - 1e-12:
        return ("goal_unreachable", f"the goal {goal.tolist()} m lies {dist:.4f} m from the base, outside "
                f"the reachable annulus [{inner:.4f}, {robot.reach:.4f}] m")
    if scene.obstacles:
        clear = scene.point_clearance(goal[None, :])[0]
        inside = np.flatnonzero(clear < 0)
        if inside.size:
            return ("goal_in_obstacle", f"the goal {goal.tolist()} m lies inside obstacle {inside[0] + 1}")
    fault = configuration_faults(robot, state, link_obstacle_pairs(state, scene), check_self)
    if fault is not None:
        return ("start_in_collision", f"the initial configuration collides: {fault[1]}")
    return None


def _result(config: Config, robot: Robot, method: str, solver: str, outcome: LoopOutcome,
            path: np.ndarray) -> RunResult:
    scene_goal = np.asarray(config.scene.goal)
    q = outcome.trajectory_q
    excess = np.maximum(np.maximum(q - robot.upper, robot.lower - q), 0.0)
    final_error = float(np.linalg.norm(outcome.trajectory_tip[-1] - scene_goal))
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
        iterations_per_waypoint=outcome.iterations_per_waypoint)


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


