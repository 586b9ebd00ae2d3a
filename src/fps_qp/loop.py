"""The one IK loop every method runs through (Alg. 3, and Alg. 5 with a scheduler).

For each waypoint ``x_d`` of the planned path the loop iterates ``q <- q + qdot dt`` until
``||x_d - x(q)|| <= tolerance``; one iteration is one kinematics evaluation plus one solve.
After every step it checks what the paper calls failure: a link inside an obstacle, two
non-adjacent links crossing, a non-finite value, a solver without a solution, and the
iteration and wall-time budgets. The loop never raises for these: it stops and says why.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from .errors import NoSolutionFound
from .geometry import (SELF_CONTACT_DISTANCE, ObstaclePairs, first_self_collision, link_obstacle_pairs,
                       segment_distances, self_collision_pairs)
from .methods.base import Method
from .robot import KinematicState, Robot
from .scene import Scene
from .scheduling import FpsScheduler, WeightChange
from .task_space import TaskSpace
from .tasks.base import StepInput

__all__ = ["LoopSettings", "LoopOutcome", "run_loop", "configuration_faults", "commanded_velocity", "capsule_pairs"]


@dataclass(frozen=True)
class LoopSettings:
    """How the loop integrates and when it gives up.

    Attributes:
        dt: Integration step [s].
        tolerance: A waypoint is reached within this distance [m].
        gain: ``K`` of the common rule ``xdot = K (x_d - x)`` [1/s].
        max_tip_speed: The commanded velocity is clipped to this norm [m/s].
        path_speed: Speed of the path's feed-forward velocity ``xdot_d`` (CLIK) [m/s].
        max_iterations: Iteration budget of the whole run.
        max_wall_time_s: Wall-time budget of the whole loop [s].
        stall_iterations: Fail (reason ``budget``) when the distance to the current waypoint
            has not shrunk by 1 um for this many iterations; 0 disables the check.
        self_collision: Check non-adjacent links for crossing.
        task: What the end-effector task controls (the plane, the 3-D position, the pose).
    """

    dt: float = 0.01
    tolerance: float = 0.005
    gain: float = 10.0
    max_tip_speed: float = 0.5
    path_speed: float = 0.05
    max_iterations: int = 200_000
    max_wall_time_s: float = 600.0
    stall_iterations: int = 5000
    self_collision: bool = True
    task: TaskSpace = TaskSpace()

    @property
    def task_rows(self) -> tuple[int, ...]:
        """Rows of the tip position the task controls ((0, 1): the plane)."""
        return self.task.rows


@dataclass
class LoopOutcome:
    """What the loop did; ``reason_code`` is None when the goal was reached."""

    trajectory_q: np.ndarray
    trajectory_tip: np.ndarray
    trajectory_waypoint: np.ndarray
    waypoints_reached: int
    wall_time_s: float
    min_clearance: float | None
    reason_code: str | None = None
    reason: str | None = None
    weight_changes: list[WeightChange] = field(default_factory=list)
    iterations_per_waypoint: list[int] = field(default_factory=list)

    @property
    def iterations(self) -> int:
        return self.trajectory_q.shape[0] - 1


def commanded_velocity(error: np.ndarray, settings: LoopSettings) -> np.ndarray:
    """The common rule: ``xdot = K (x_d - x)``, clipped to ``max_tip_speed`` [m/s]."""
    return settings.task.commanded(error, settings.gain, settings.max_tip_speed)


def capsule_pairs(robot: Robot, scene: Scene) -> Callable[[KinematicState], ObstaclePairs]:
    """``state -> ObstaclePairs`` of the robot's links (capsules of ``robot.link_radii``, or
    the bare segments when every radius is 0) against the scene's obstacles."""
    radii = robot.link_radii if robot.link_radii.any() else None
    return lambda state: link_obstacle_pairs(state, scene, radii)


def _obstacle_fault(pairs: ObstaclePairs) -> tuple[str, str] | None:
    """``("collision", reason)`` for the deepest link inside an obstacle, else None."""
    if not len(pairs):
        return None
    worst = int(np.argmin(pairs.clearance))
    if pairs.clearance[worst] >= 0:
        return None
    k = int(pairs.obstacle[worst])
    return ("collision", f"link {pairs.link[worst] + 1} penetrates obstacle {k + 1} (scene.obstacles[{k}]) "
                         f"by {-pairs.clearance[worst] * 1e6:.1f} um")


def configuration_faults(robot: Robot, state: KinematicState, pairs: ObstaclePairs,
                         check_self: bool = True) -> tuple[str, str] | None:
    """``(reason_code, reason)`` if the configuration collides, else None."""
    fault = _obstacle_fault(pairs)
    if fault is not None:
        return fault
    if check_self and robot.n >= 3:
        points = state.joint_points
        solid = robot.solid_links
        if solid.size == robot.n:
            hit = first_self_collision(points[:-1], points[1:])
        else:
            # Zero-length links merged away: links meeting at one joint are adjacent.
            hit = first_self_collision(points[solid], points[solid + 1])
            hit = None if hit is None else (int(solid[hit[0]]), int(solid[hit[1]]))
        if hit is not None:
            return ("self_collision", f"links {hit[0] + 1} and {hit[1] + 1} cross")
    return None


def configuration_faults_reference(robot: Robot, state: KinematicState, pairs: ObstaclePairs,
                                   check_self: bool = True) -> tuple[str, str] | None:
    """:func:`configuration_faults` with the distance of every non-adjacent pair (the reference)."""
    fault = _obstacle_fault(pairs)
    if fault is not None:
        return fault
    if check_self and robot.n >= 3:
        i, j = self_collision_pairs(robot.n)
        starts, ends = state.link_starts, state.link_ends
        dist = segment_distances(starts[i], ends[i], starts[j], ends[j])
        hit = np.flatnonzero(dist <= SELF_CONTACT_DISTANCE)
        if hit.size:
            return ("self_collision", f"links {i[hit[0]] + 1} and {j[hit[0]] + 1} cross")
    return None


def run_loop(robot: Robot, scene: Scene, path: np.ndarray, q0: np.ndarray, method: Method,
             settings: LoopSettings, scheduler: FpsScheduler | None = None,
             progress: Callable[[int, int, int], None] | None = None,
             obstacle_pairs: Callable[[KinematicState], ObstaclePairs] | None = None) -> LoopOutcome:
    """Track every waypoint of ``path`` from ``q0``.

    Args:
        robot: The arm.
        scene: Goal, obstacles and ``d0``.
        path: Waypoints [m], shape (r, settings.task.width); the last one is the goal.
        q0: Start configuration [rad].
        method: Computes ``qdot`` each iteration.
        settings: Step rule and budgets.
        scheduler: FPS, or None for constant weights.
        progress: Called as ``progress(iteration, waypoints_reached, total)`` now and then.
        obstacle_pairs: The link-obstacle pairs of a state; None: :func:`capsule_pairs`.
    """
    task = settings.task
    rows = task.rows
    if obstacle_pairs is None:
        obstacle_pairs = capsule_pairs(robot, scene)
    dt = settings.dt
    tol = settings.tolerance
    q = np.array(q0, dtype=float)
    qs = [q.copy()]
    state = robot.state(q)
    pairs = obstacle_pairs(state)
    tips = [task.measure(state)]
    wps = [0]
    min_clear = float(pairs.clearance.min()) if len(pairs) else None
    per_waypoint: list[int] = []
    wp = 0
    on_wp = 0
    best_error = np.inf      # closest approach to the current waypoint [m] ...
    best_at = 0              # ... and the iteration (on this waypoint) it was reached
    iteration = 0
    code = reason = None
    warm_up = getattr(method, "warm_up", None)
    if warm_up is not None:
        # Compile or load the method's kernels before the clock starts, so that a
        # machine's first run does not time numba's compilation as IK work.
        error0 = task.error(state, path[0])
        warm_up(StepInput(state=state, pairs=pairs, task_jacobian=task.jacobian(state), error=error0,
                          xdot=commanded_velocity(error0, settings), xdot_feedforward=np.zeros_like(error0),
                          dt=dt, influence_distance=scene.obstacle_influence, task_rows=rows))
    start = time.perf_counter()
    next_report = start + 0.5

    feedforward, feedforward_wp = None, -1

    def finish() -> LoopOutcome:
        return LoopOutcome(np.array(qs), np.array(tips), np.array(wps, dtype=int), wp,
                           time.perf_counter() - start, min_clear, code, reason,
                           list(scheduler.history) if scheduler else [], per_waypoint)

    while True:
        error = task.error(state, path[wp])
        distance = task.distance(error, tol)
        if distance <= tol:
            if scheduler is not None:
                scheduler.on_waypoint_reached(iteration, wp)
            per_waypoint.append(on_wp)
            on_wp = 0
            best_error, best_at = np.inf, 0
            wp += 1
            if wp == len(path):
                return finish()
            continue
        if distance < best_error - 1e-6:
            best_error, best_at = distance, on_wp
        elif settings.stall_iterations and on_wp - best_at > settings.stall_iterations:
            code, reason = "budget", (f"stalled: {settings.stall_iterations} iterations without getting closer "
                                      f"to waypoint {wp + 1} of {len(path)} ({distance * 1000:.2f} mm away; "
                                      "a singular configuration, or the secondary tasks outweigh the primary)")
            return finish()
        if iteration >= settings.max_iterations:
            code, reason = "budget", (f"iteration budget of {settings.max_iterations} exhausted "
                                      f"at waypoint {wp + 1} of {len(path)}")
            return finish()
        now = time.perf_counter()
        if now - start > settings.max_wall_time_s:
            code, reason = "budget", (f"wall-time budget of {settings.max_wall_time_s:g} s exhausted "
                                      f"at waypoint {wp + 1} of {len(path)}")
            return finish()
        if progress is not None and now >= next_report:
            progress(iteration, wp, len(path))
            next_report = now + 0.5
        if scheduler is not None:
            scheduler.on_iteration(iteration, wp)
        if feedforward_wp != wp:
            feedforward, feedforward_wp = task.feedforward(path, wp, settings.path_speed), wp
        step = StepInput(state=state, pairs=pairs, task_jacobian=task.jacobian(state),
                         error=error, xdot=commanded_velocity(error, settings),
                         xdot_feedforward=feedforward, dt=dt,
                         influence_distance=scene.obstacle_influence, task_rows=rows)
        try:
            qdot = method.step(step)
        except NoSolutionFound as err:
            code, reason = "solver_failed", f"at iteration {iteration + 1}: {err}"
            return finish()
        if not np.isfinite(qdot).all():
            code, reason = "non_finite", f"the joint velocity is not finite at iteration {iteration + 1}"
            return finish()
        q = robot.integrate(q, qdot, dt)
        if not np.all(np.isfinite(q)):
            code, reason = "non_finite", f"the configuration is not finite at iteration {iteration + 1}"
            return finish()
        iteration += 1
        on_wp += 1
        state = robot.state(q)
        pairs = obstacle_pairs(state)
        qs.append(q)   # a new array every iteration, never written to
        tips.append(task.measure(state))
        wps.append(wp)
        if len(pairs):
            min_clear = min(min_clear, float(pairs.clearance.min()))
        fault = configuration_faults(robot, state, pairs, settings.self_collision)
        if fault is not None:
            code, reason = fault[0], f"{fault[1]} at iteration {iteration}"
            return finish()
