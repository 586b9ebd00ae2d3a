"""One run from a :class:`~fps_qp.config.Config`: build, check, plan, loop, write.

This is what ``fps-qp run`` does, one call away in Python::

    import fps_qp
    result = fps_qp.run(fps_qp.load_config("experiments/case_study_2.yaml"), out_dir="runs/cs2")
"""

from __future__ import annotations

import dataclasses
import math
import sys
from pathlib import Path

import numpy as np

from .build import build_controller
from .config import Config, config_to_dict
from .controller import Controller
from .errors import ConfigError, PlanningError
from .loop import LoopOutcome, LoopSettings, run_loop
from .planning import Deadline, grid_cell_count, plan_path
from .results import RunResult, check_output_dir
from .task_space import TaskSpace

__all__ = ["MAX_GRID_CELLS", "loop_settings", "run"]

MAX_GRID_CELLS = 5_000_000
"""Largest planner grid ``run`` accepts (about 0.6 GB and a few seconds of A*); the default
2 mm grid over the paper's 335 mm arm has ~115,000 cells."""


def loop_settings(config: Config) -> LoopSettings:
    """The loop's step and budgets from ``controller.*``."""
    c = config.controller
    return LoopSettings(dt=c.dt, path_speed=c.path_speed, max_iterations=c.max_iterations,
                        max_wall_time_s=c.max_wall_time_s, stall_iterations=c.stall_iterations)


def run(config: Config, out_dir: str | Path | None = None, progress: bool = False,
        controller: Controller | None = None) -> RunResult:
    """Run one experiment: checks, planning, the IK loop; write the files if ``out_dir``.

    ``controller`` is the config's :class:`~fps_qp.controller.Controller`, built here when
    None; pass one built with :meth:`Controller.from_config` to run it with tasks or limits
    of your own added to its lists.

    A run that fails (for a reason found from the geometry or in the loop) returns a
    result with ``status == "failed"`` and its reason; it does not raise.

    ``controller.max_wall_time_s`` covers planning and the loop together: the planner gets
    the deadline (and fails with reason ``budget`` past it), the loop what is left of it.

    Numerical trouble inside the method (a singular system, a backend that raises or
    returns no solution, a non-finite or misshapen velocity) ends the run with
    ``solver_failed`` or ``non_finite``; it never escapes as a raw exception.

    Raises:
        ConfigError: Input that cannot run at all (bad URDF, joint count, initial angle
            outside its limits, unknown solver, a planner grid over ``MAX_GRID_CELLS``):
            nothing is written.
        TypeError: ``config`` is not a :class:`~fps_qp.config.Config`.
        OutputError: ``out_dir`` cannot be written (checked before anything runs).
    """
    if not isinstance(config, Config):
        raise TypeError(f"fps_qp.run takes a Config (from fps_qp.load_config or fps_qp.config_from_dict), "
                        f"got {type(config).__name__}")
    if out_dir is not None:
        check_output_dir(out_dir, "out_dir")
    controller = controller or build_controller(config)
    budget = Deadline.after(config.controller.max_wall_time_s)
    q0 = controller.q0
    space = controller.space
    here = controller.evaluate(q0)
    start = space.measure(here.state)
    path = np.zeros((0, space.width))

    def early(code: str, reason: str) -> RunResult:
        outcome = LoopOutcome(q0[None, :], start[None, :], np.zeros(1, int), 0, 0.0, here.min_clearance_m,
                              code, reason, controller.method.weight_changes)
        return _result(config, controller, outcome, path)

    planner = config.planner
    if planner.max_reach is None:
        planner = dataclasses.replace(planner, max_reach=controller.robot.reach)
    base = here.state.joint_points[0, :len(space.rows)]
    _check_grid_size(planner, start[:len(space.rows)], controller.scene.goal, base, config.source or None)
    failure = _geometry_failure(controller, q0)
    if failure is not None:
        result = early(*failure)
    else:
        try:
            path = _plan(space, start, controller, config.robot.collision, planner, base, budget)
        except PlanningError as err:
            result = early(err.reason_code, str(err))
        else:
            bar = _ProgressBar(len(path)) if progress else None
            spent = min(budget.budget_s - budget.remaining(), budget.budget_s)
            settings = dataclasses.replace(loop_settings(config), spent_before_s=spent)
            outcome = run_loop(controller, path, settings, progress=bar.update if bar else None)
            if bar:
                bar.close()
            result = _result(config, controller, outcome, path)
    if out_dir is not None:
        result.write(out_dir)
    return result


def _plan(space: TaskSpace, start: np.ndarray, controller: Controller, collision: str, planner, base: np.ndarray,
          deadline: Deadline) -> np.ndarray:
    """The tip's path in the task's own rows. A pose path turns the orientation along it and
    is planned again, with more clearance, where the volume the hand carries would not fit."""
    scene = controller.scene
    if space.kind != "pose":
        return plan_path(start[:len(space.rows)], scene.goal, scene.obstacles, planner, base=base, deadline=deadline)
    from .planning.carried import CarriedVolume, plan_pose_path

    goal_orientation = scene.goal_orientation if scene.goal_orientation is not None else start[3:]
    goal = np.concatenate([scene.goal, goal_orientation])
    carried = CarriedVolume.for_robot(controller.robot, collision)
    return plan_pose_path(start, goal, scene.obstacles, planner, carried, base=base, deadline=deadline)


def _check_grid_size(planner, start: np.ndarray, goal: np.ndarray, base: np.ndarray, file: str | None) -> None:
    """Refuse a planner grid too large to build (it would exhaust memory, or run for hours)."""
    if planner.algorithm == "none":
        return
    try:
        cells = float(grid_cell_count(planner, start, goal, base))
    except ValueError as err:
        raise ConfigError("planner.workspace", str(err), file) from err
    if cells > MAX_GRID_CELLS:
        key = "planner.resolution" if planner.workspace is None else "planner.workspace"
        where = "the default workspace" if planner.workspace is None else f"{list(planner.workspace)} m"
        fits = _fitting_resolution(planner, start, goal, base, cells)
        raise ConfigError(key, f"the planner grid would have {cells:.3g} cells (resolution {planner.resolution:g} m "
                          f"over {where}); at most {MAX_GRID_CELLS:,} are allowed: coarsen planner.resolution"
                          f" (to {fits:g} m or more here) or shrink planner.workspace", file)


def _fitting_resolution(planner, start: np.ndarray, goal: np.ndarray, base: np.ndarray, cells: float) -> float:
    """The finest resolution, in whole millimetres, whose grid fits :data:`MAX_GRID_CELLS`
    (the cell count falls as the resolution to the power of the grid's dimension)."""
    millimetres = math.ceil(1000 * planner.resolution * (cells / MAX_GRID_CELLS) ** (1 / start.size))
    while grid_cell_count(dataclasses.replace(planner, resolution=millimetres / 1000), start, goal, base) \
            > MAX_GRID_CELLS:
        millimetres += 1
    return millimetres / 1000


def _geometry_failure(controller: Controller, q0: np.ndarray) -> tuple[str, str] | None:
    """Failures visible before the loop: goal out of reach or in an obstacle, start in collision."""
    robot, scene = controller.robot, controller.scene
    goal = scene.goal
    base = controller.evaluate(q0).state.joint_points[0, :goal.size]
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
    fault = controller.fault_at(q0)
    if fault is not None:
        return ("start_in_collision", f"the initial configuration collides: {fault[1]}")
    return None


def _result(config: Config, controller: Controller, outcome: LoopOutcome, path: np.ndarray) -> RunResult:
    robot, space, method = controller.robot, controller.space, controller.method
    scene_goal = np.asarray(config.scene.goal)
    q = outcome.trajectory_q
    excess = np.maximum(np.maximum(q - robot.upper, robot.lower - q), 0.0)
    final = outcome.trajectory_tip[-1]
    final_error = float(np.linalg.norm(final[:scene_goal.size] - scene_goal))
    orientation_error = None
    if space.kind == "pose":
        goal_q = (np.asarray(config.scene.goal_orientation) if config.scene.goal_orientation is not None
                  else outcome.trajectory_tip[0][3:])
        dot = abs(float(np.dot(final[3:] / np.linalg.norm(final[3:]), goal_q / np.linalg.norm(goal_q))))
        orientation_error = 2.0 * math.acos(min(1.0, dot))
    changes = outcome.weight_changes
    return RunResult(
        status="reached" if outcome.reason_code is None else "failed", reason=outcome.reason,
        reason_code=outcome.reason_code, method=method.name, solver=method.solver_name,
        joint_names=robot.joint_names, iterations=outcome.iterations,
        waypoints=len(path), waypoints_reached=outcome.waypoints_reached, wall_time_s=outcome.wall_time_s,
        final_error_m=final_error, min_clearance_m=outcome.min_clearance,
        max_joint_limit_excess_rad=float(excess.max()) if excess.size else 0.0,
        config=config_to_dict(config), trajectory_q=q, trajectory_tip=outcome.trajectory_tip,
        trajectory_waypoint=outcome.trajectory_waypoint, path=path, dt=config.controller.dt,
        fps_weight_changes=None if changes is None else [tuple(c) for c in changes],
        iterations_per_waypoint=outcome.iterations_per_waypoint,
        task_space=space.kind, final_orientation_error_rad=orientation_error)


class _ProgressBar:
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
