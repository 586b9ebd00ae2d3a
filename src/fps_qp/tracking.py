"""Ticking toward one target until it is reached: :meth:`Controller.track <fps_qp.controller.Controller.track>`.

An offline follower (the loop of ``fps-qp run``, a solve-rate benchmark) ticks toward each
target until it is within tolerance, a fault comes, the distance stops shrinking, or a
budget runs out. Between two ticks of one :func:`track` call nobody else runs, so the pieces
are checked once, before the first tick. With the built-in ones (those
:class:`~fps_qp.fast_tick.FastTick` stands in for, and a method whose
:meth:`~fps_qp.methods.base.Method.tracker` fuses its solve: WLN and FPS on daqp or in
closed form) a tick is Pinocchio's pass and two compiled calls: the evaluation at the new
configuration (:func:`~fps_qp.fast_tick.evaluation_kernel`), then the solve with the
integration (:class:`~fps_qp.methods.fused_track.FusedTrack`). No state, pairs, tick or step
objects are built: only ``q_next``, its buffer, its error and its recorded tip. Anything
else (a piece of one's own, no numba, a tick the kernels cannot decide) goes through
:meth:`Controller.step`. Either way a tick is :meth:`Controller.step`'s bit for bit
(``tests/core/test_tracking.py``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from .fast_tick import evaluation_kernel, self_hit
from .geometry import SELF_CONTACT_DISTANCE, pair_index
from .controller import Controller
from .methods.base import Method
from .step import _MEASURE, Evaluation

__all__ = ["STOPS", "Track", "track"]

STOPS = ("reached", "fault", "stalled", "ticks", "deadline")
"""Why :func:`track` returned: the target within tolerance, a fault, no progress for the
given ticks, the tick budget, the deadline."""

#: The distance [m] a tick must gain on the closest one so far to count as progress.
MIN_PROGRESS = 1e-6


@dataclass(eq=False)
class Track:
    """What :meth:`Controller.track <fps_qp.controller.Controller.track>` did.

    Attributes:
        q: The configuration it stopped at [rad] (the last tick's ``q_next``).
        distance: The distance to the target there [m] (``Step.distance``'s measure).
        stop: Why it stopped, one of :data:`STOPS` (``reached``: the last target).
        fault: ``(reason_code, reason)`` when ``stop`` is ``fault``.
        waypoint: With a path, the row that is the target when it stopped (the path's
            length once the last is reached).
        reached_at: How many of the ticks came before each target was reached, in order.
        qs: Each tick's ``q_next``.
        measures: The space's measure at each ``q_next`` (what ``trajectory.csv`` records);
            None when ``track`` was asked to leave them out.
        clearances: The smallest link-obstacle clearance at each ``q_next`` [m] (None without
            obstacles).
    """

    q: np.ndarray
    distance: float = math.nan
    stop: str = "ticks"
    fault: tuple[str, str] | None = None
    waypoint: int = 0
    reached_at: list[int] = field(default_factory=list)
    qs: list[np.ndarray] = field(default_factory=list)
    measures: list[np.ndarray] | None = field(default_factory=list)
    clearances: list[float | None] = field(default_factory=list)

    @property
    def reached(self) -> bool:
        return self.stop == "reached"

    @property
    def ticks(self) -> int:
        return len(self.qs)


def set_waypoint(controller, path: np.ndarray, waypoint: int, path_speed: float, feedforward: bool) -> None:
    """:meth:`Controller.set_waypoint <fps_qp.controller.Controller.set_waypoint>`, the
    feed-forward velocity worked out only when ``feedforward`` (someone reads it)."""
    space = controller.space
    row = path[waypoint]
    p = len(space.rows)
    velocity = space.feedforward(path, waypoint, path_speed) if feedforward else None
    controller.set_target(row[:p], row[p:] if space.kind == "pose" else None, velocity)


def track(controller, q: np.ndarray, dt: float, max_ticks: int, deadline: float = math.inf, stall_ticks: int = 0,
          path: np.ndarray | None = None, waypoint: int = 0, path_speed: float = 0.05, measures: bool = True) -> Track:
    """:meth:`Controller.track <fps_qp.controller.Controller.track>` (see there)."""
    q = controller._checked_q(q)
    dt = controller._checked_dt(dt)
    last = waypoint if path is None else len(path) - 1
    if not 0 <= waypoint <= last:
        raise ValueError(f"waypoint: {waypoint} is not a row of the path ({last + 1} rows)")
    feedforward = path is not None and controller.reads_feedforward
    ticker = _Fused.of(controller, q, dt) or _Steps(controller, q, dt)
    tolerance = controller.tolerance
    closest = controller._closest     # [closest distance to this target, ticks on it then, ticks on it]
    out = Track(q, waypoint=waypoint)
    if not measures:
        out.measures = None     # the ticks leave them out (a pose's costs a quaternion each)
    qs = out.qs
    clock = time.perf_counter if deadline != math.inf else None
    try:
        while True:
            distance = ticker.distance
            if distance <= tolerance:
                ticker.arrive()       # the method is told the first time
                out.reached_at.append(len(qs))
                if path is None or out.waypoint == last:
                    out.waypoint += path is not None
                    out.stop = "reached"
                    break
                out.waypoint += 1
                set_waypoint(controller, path, out.waypoint, path_speed, feedforward)
                ticker.retarget()
                continue
            if distance < closest[0] - MIN_PROGRESS:
                closest[0], closest[1] = distance, closest[2]
            elif stall_ticks and closest[2] - closest[1] > stall_ticks:
                out.stop = "stalled"
                break
            if len(qs) >= max_ticks:
                out.stop = "ticks"
                break
            if clock is not None and clock() >= deadline:
                out.stop = "deadline"
                break
            fault = ticker.tick(out)
            if fault is not None:
                out.stop, out.fault = "fault", fault
                break
    finally:
        ticker.finish()
    out.q, out.distance = ticker.q, ticker.distance
    return out


def _add_step(controller, out: Track, step) -> None:
    """A :class:`~fps_qp.step.Step` that moved, into ``out`` (and the ticks on the target)."""
    controller._closest[2] += 1
    out.qs.append(step.q_next)
    if out.measures is not None:
        out.measures.append(step.next_measure(controller.space))
    out.clearances.append(step.min_clearance_m)


class _Steps:
    """A tick is :meth:`Controller.step` (any pieces)."""

    def __init__(self, controller, q: np.ndarray, dt: float) -> None:
        self.controller, self.q, self.dt = controller, q, dt

    @property
    def distance(self) -> float:
        return self.controller.distance(self.q)

    def arrive(self) -> None:
        self.controller.target_reached(self.q)

    def tick(self, out: Track) -> tuple[str, str] | None:
        step = self.controller.step(self.q, self.dt)
        if step.moved:
            _add_step(self.controller, out, step)
            self.q = step.q_next
        return step.fault

    def retarget(self) -> None:
        pass

    def finish(self) -> None:
        pass


class _Fused:
    """A tick in two compiled calls, for the built-in pieces (see the module); a tick the
    kernels cannot decide is :meth:`Controller.step`'s own, from the point the method was
    told of the solve. Kept by the controller from one :func:`track` call to the next while
    its pieces are the same."""

    @classmethod
    def of(cls, controller, q: np.ndarray, dt: float) -> "_Fused | None":
        """The fused ticker from ``q``, or None when a piece is not a built-in one."""
        kind = type(controller)
        if kind.step is not _STEP or kind.distance is not _DISTANCE or kind.target_reached is not _REACHED or \
                not controller.__dict__.keys().isdisjoint(("step", "distance", "target_reached")):
            return None     # a tick or a reached check of one's own: each tick is that
        fast = controller._fast_tick()
        space, task = controller.space, controller.target_task
        if not (fast.evaluates and fast.reads_tip_error(controller)) or type(space).measure is not _MEASURE \
                or "measure" in getattr(space, "__dict__", ()):
            return None
        here = controller._measured(q, fast)
        if here is None or here.buffer is None:
            return None     # not finite (the step says so), or not the fast tick's evaluation
        rows = fast._rows
        axes, target = task.axes, task.target
        if type(axes) is not np.ndarray or axes.shape != (rows,) or type(target) is not np.ndarray \
                or target.shape != (rows,):
            return None     # what numpy would broadcast, or refuse: the step decides
        robot = controller.robot
        obstacles, radii, _ = fast._scene_arrays()    # new arrays when the scene or the radii are
        if here._obstacles != obstacles.shape[0]:
            return None     # ``here`` was evaluated before the scene changed: the step reads it as it is
        link = pair_index(robot.n, here._obstacles)[0]
        tracker = controller.method.tracker(robot.n, controller.tasks, controller.limits, task, dt, link,
                                            robot._support)
        if tracker is None:
            return None
        kept = controller._tracking
        if kept is None or kept.fast is not fast or kept.tracker is not tracker or kept.method is not controller.method \
                or kept.obstacles is not obstacles or kept.radii is not radii or kept.views is not robot._views \
                or kept.space_methods != _space_methods(space):
            kept = controller._tracking = cls(controller, fast, tracker)
        kept.restart(here)
        return kept

    def __init__(self, controller, fast, tracker) -> None:
        self.controller, self.fast, self.tracker = controller, fast, tracker
        self.method, self.space, self.task = controller.method, controller.space, controller.target_task
        self.obstacles, self.radii, self.size = fast._scene_arrays()
        self.views = controller.robot._views     # Pinocchio's arrays the kernel reads
        self.space_methods = _space_methods(self.space)     # those the ticks call, as they are now
        self.tick = self._ticks()

    def restart(self, here: Evaluation) -> None:
        """A run of ticks from ``here`` (the controller's last evaluation)."""
        controller = self.controller
        self.check = controller.self_collision and self.fast.checks_self
        self.tolerance = controller.tolerance
        self._moved_to(here)

    def _moved_to(self, here: Evaluation) -> None:
        self.q, self.buffer, self._here, self._hit = here.q, here.buffer, here, None
        self.error = self.controller._error_at(here)
        self.distance = self.controller._distance_of(self.error)

    def arrive(self) -> None:
        self.controller._arrived(self.distance)

    def retarget(self) -> None:
        """A new target (a path's next row) at the same configuration: its error there."""
        at, (tip_error, distance_of, _) = self.fast._tip_at, self.space_methods
        self.error = tip_error(self.buffer[at:at + 3], self.task.target)
        self.distance = distance_of(self.error, self.tolerance)

    def _ticks(self):
        """``tick(out)``: one tick, its ``q_next``, measure and clearance added to ``out``;
        its fault or None. The pieces are bound once (they are the same for every tick)."""
        controller, task, method = self.controller, self.task, self.method
        before, tracker = method.before_solve, self.tracker
        told = type(method).before_solve is not _NO_HOOK     # the base's does nothing: not called
        robot = controller.robot
        pinocchio_pass, (J, tip_in, rotation_in, _), (skew, offset, parallel) = \
            robot._pinocchio_pass, robot._views, robot._kernel_axis
        starts, ends = robot.solid_link_ends
        obstacles, radii, size, pairs = self.obstacles, self.radii, self.size, self.obstacles.shape[0] > 0
        tip_error, distance_of, measure_tip = self.space_methods
        at = self.fast._tip_at
        closest, empty = controller._closest, np.empty

        def tick(out: Track) -> tuple[str, str] | None:
            if told and not controller._reached:
                before(controller.ticks, controller.targets_reached)
            q_next = tracker.step(self.q, self.error, self.buffer)     # rebound at each restart
            if q_next is None:
                return self._stepped(out)
            controller.ticks += 1
            joints = pinocchio_pass(q_next)
            buffer = empty(size)
            check = self.check
            smallest, i, j = evaluation_kernel(J, tip_in, rotation_in, joints, skew, offset, parallel, obstacles,
                                               radii, starts, ends, check, SELF_CONTACT_DISTANCE, buffer)
            clearance = float(smallest) if pairs else None
            tip = buffer[at:at + 3]     # as FastTick.tip gives it
            self.q, self.buffer, self._here, self._hit = q_next, buffer, None, (clearance, i, j)
            self.error = error = tip_error(tip, task.target)
            self.distance = distance_of(error, self.tolerance)
            closest[2] += 1
            out.qs.append(q_next)
            if out.measures is not None:
                out.measures.append(measure_tip(tip))
            out.clearances.append(clearance)
            if (pairs and not clearance >= 0) or (check and i >= 0):
                fault = controller._faults_at(self._evaluation())     # the general check words it
                if fault is not None:
                    return fault[0], f"{fault[1]} at iteration {controller.ticks}"
            return None

        return tick

    def _stepped(self, out: Track) -> tuple[str, str] | None:
        """This tick taken by the controller itself (the method was told already)."""
        controller = self.controller
        self.tracker.finish()
        step = controller._solved_step(self._evaluation(), self.error, self.distance, False, self.tracker.dt,
                                       self.fast)
        if step.moved:
            _add_step(controller, out, step)
            self._moved_to(controller._last[1])     # the evaluation at q_next
        return step.fault

    def _evaluation(self) -> Evaluation:
        """The :class:`Evaluation` at ``self.q``, as the controller would hold it (and now does)."""
        if self._here is None:
            clearance, i, j = self._hit
            # Its own q, as Controller._evaluated gives it: the caller gets self.q in Track.q.
            here = Evaluation(None, None, self.q.copy(), self.fast, self.buffer, self.obstacles.shape[0])
            here._min_clearance = clearance
            here._self_hit = self_hit(i, j, self.check)
            here._finite_q = True
            task = self.task
            here._error = (task, task.target_serial, task.target, self.error)
            self.controller._last = (self.q.tobytes(), here)
            self._here = here
        return self._here

    def finish(self) -> None:
        self.tracker.finish()
        self._evaluation()


_STEP, _DISTANCE, _REACHED = Controller.step, Controller.distance, Controller.target_reached
_NO_HOOK = Method.before_solve


def _space_methods(space) -> tuple:
    """The task space's methods a fused tick calls, bound (equal while neither the class's
    nor the instance's are replaced)."""
    return space.tip_error, space.distance, space.measure_tip


def warm_up(controller, here: Evaluation, error: np.ndarray, dt: float) -> None:
    """Compile or load the fused track's kernel (:meth:`Controller.warm_up
    <fps_qp.controller.Controller.warm_up>`): one step from ``here``, its outcome dropped."""
    robot = controller.robot
    link = pair_index(robot.n, here._obstacles)[0]
    tracker = controller.method.tracker(robot.n, controller.tasks, controller.limits, controller.target_task, dt,
                                        link, robot._support)
    if tracker is not None:
        tracker.step(here.q, error, here.buffer)
        tracker.restart()     # nothing of that step is handed over
