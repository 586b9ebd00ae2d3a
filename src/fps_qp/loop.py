"""The offline IK loop (Alg. 3, and Alg. 5 with FPS): a client of the :class:`Controller`.

For each waypoint ``x_d`` of the planned path the loop sets it as the controller's target
and ticks ``q <- q + qdot dt`` until the controller says it is reached (within the
tolerance); one iteration is one tick, one kinematics evaluation plus one solve. On top of
the controller's own faults (a link inside an obstacle, two links crossing, a non-finite
value, a solver without a solution) the loop enforces the iteration, wall-time and stall
budgets. It never raises for these: it stops and says why.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from .controller import Controller
from .scheduling import WeightChange

__all__ = ["LoopSettings", "LoopOutcome", "run_loop"]


@dataclass(frozen=True)
class LoopSettings:
    """How the loop integrates and when it gives up.

    Attributes:
        dt: Integration step [s].
        path_speed: Speed of the path's feed-forward velocity ``xdot_d`` (CLIK) [m/s].
        max_iterations: Iteration budget of the whole run.
        max_wall_time_s: Wall-time budget [s] of the run: planning and the loop together.
        spent_before_s: What planning already took of that budget [s]; the loop has the rest.
        stall_iterations: Fail (reason ``budget``) when the distance to the current waypoint
            has not shrunk by 1 um for this many iterations; 0 disables the check.
    """

    dt: float = 0.01
    path_speed: float = 0.05
    max_iterations: int = 200_000
    max_wall_time_s: float = 600.0
    spent_before_s: float = 0.0
    stall_iterations: int = 5000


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
    weight_changes: list[WeightChange] | None = None
    iterations_per_waypoint: list[int] = field(default_factory=list)

    @property
    def iterations(self) -> int:
        return self.trajectory_q.shape[0] - 1


class _Record:
    """The trajectory as it grows, and the smallest clearance seen."""

    def __init__(self, controller: Controller, q0: np.ndarray) -> None:
        here = controller.evaluate(q0)
        self.space = controller.space
        self.qs = [here.state.q]
        self.tips = [here.measure(self.space)]
        self.wps = [0]
        self.min_clear = here.min_clearance_m

    def extend(self, track, wp: int) -> None:
        """The ticks of one :meth:`Controller.track` call from waypoint ``wp``."""
        self.qs.extend(track.qs)   # new arrays, never written to
        self.tips.extend(track.measures)
        done = 0
        for at in track.reached_at:     # the ticks on each waypoint reached, then on the last one
            self.wps.extend([wp] * (at - done))
            done, wp = at, wp + 1
        self.wps.extend([wp] * (track.ticks - done))
        for clearance in track.clearances:
            if clearance is not None:
                self.min_clear = min(self.min_clear, clearance)


def run_loop(controller: Controller, path: np.ndarray, settings: LoopSettings,
             progress: Callable[[int, int, int], None] | None = None) -> LoopOutcome:
    """Track every waypoint of ``path`` from ``controller.q0``.

    Args:
        controller: Tasks, limits and method on the robot and scene.
        path: Waypoints, shape (r, controller.space.width); the last one is the goal.
        settings: Step and budgets.
        progress: Called as ``progress(iteration, waypoints_reached, total)`` now and then.
    """
    controller.reset()      # a controller used before starts afresh: counters, FPS, solver
    dt = settings.dt
    q = controller.q0
    record = _Record(controller, q)
    wp = 0
    code = reason = None
    controller.set_waypoint(path, 0, settings.path_speed)
    # Compile or load the kernels before the clock starts, so that a machine's first run
    # does not time numba's compilation as IK work.
    controller.warm_up(q, dt)
    start = time.perf_counter()
    wall_budget = settings.max_wall_time_s - settings.spent_before_s
    next_report = start + 0.5

    def finish() -> LoopOutcome:
        changes = controller.method.weight_changes
        wps = np.array(record.wps, dtype=int)
        per_waypoint = np.bincount(wps[1:], minlength=wp + 1)[:wp].tolist()   # the ticks on each one reached
        return LoopOutcome(np.array(record.qs), np.array(record.tips), wps, wp,
                           time.perf_counter() - start, record.min_clear, code, reason,
                           None if changes is None else list(changes), per_waypoint)

    while True:
        # Tick along the path until its end, or a fault, a budget or a report is due.
        deadline = start + wall_budget if progress is None else min(start + wall_budget, next_report)
        track = controller.track(q, dt, settings.max_iterations - controller.ticks, deadline=deadline,
                                 stall_ticks=settings.stall_iterations, path=path, waypoint=wp,
                                 path_speed=settings.path_speed)
        record.extend(track, wp)
        q, wp = track.q, track.waypoint
        if track.reached:
            return finish()
        if track.stop == "fault":
            code, reason = track.fault
            return finish()
        if track.stop == "stalled":
            code, reason = "budget", (f"stalled: {settings.stall_iterations} iterations without getting closer "
                                      f"to waypoint {wp + 1} of {len(path)} ({track.distance * 1000:.2f} mm away; "
                                      "a singular configuration, or the secondary tasks outweigh the primary)")
            return finish()
        if track.stop == "ticks":
            code, reason = "budget", (f"iteration budget of {settings.max_iterations} exhausted "
                                      f"at waypoint {wp + 1} of {len(path)}")
            return finish()
        now = time.perf_counter()     # the deadline: the wall-time budget, or a report
        if now - start > wall_budget:
            code, reason = "budget", (f"wall-time budget of {settings.max_wall_time_s:g} s exhausted "
                                      f"at waypoint {wp + 1} of {len(path)}"
                                      + (f" (planning took {settings.spent_before_s:.3g} s of it)"
                                         if settings.spent_before_s else ""))
            return finish()
        if progress is not None and now >= next_report:
            progress(controller.ticks, wp, len(path))
            next_report = now + 0.5
