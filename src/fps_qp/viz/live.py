"""``fps-qp live CONFIG``: the Controller in real time toward a target dragged in the browser.

A :class:`LiveSession` builds the config's :class:`~fps_qp.Controller` (its tasks, limits,
dampers and FPS scheduler, all active), serves the scene with a transform gizmo at
``/target`` (position; orientation too for a pose task) and runs one tick per period
(:meth:`LiveSession.run`):

1. the gizmo's pose is the target (``set_target`` when it moved, so that FPS counts the
   ticks spent on one target);
2. ``step(q, 1 / rate)``; a fault (a collision at ``q_next``, a failed solve) keeps ``q``
   and is shown, and the loop goes on: drag the target elsewhere;
3. without a rig, ``q_next`` is the next ``q``; with one (:mod:`~fps_qp.viz.rig_stream`)
   ``q_next`` is the goal sent, and the positions read back at the start of the next tick
   are its ``q``, drawn as a ghost arm beside the commanded one;
4. the arm is redrawn every tick, the side panel (error, clearance, active constraints,
   weights) a few times a second.

Ticks are scheduled on a fixed grid of periods; a tick that starts more than one period
late restarts the grid (no burst of catch-up ticks). Every tick's lateness and compute time
is kept (:class:`TickLog`) for ``--tick-log`` and the timing benchmark.
"""

from __future__ import annotations

import csv
import math
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from ..errors import FpsQpError
from . import require_viser
from .bodies import arm_bodies
from .live_panel import LivePanel
from .rig_stream import STREAM_FAULTS, RigStream
from .world import ArmNodes, WorldDrawing, draw_world, set_camera

__all__ = ["LiveSession", "LiveSummary", "TickLog", "LATE_S"]

#: A tick that starts more than this after its time is late [s] (the issue's "Done when").
LATE_S = 0.005
MAX_RATE_HZ = 1000.0
#: How often the display redraws the arm and the panel at most [Hz] (a browser's frame rate).
DISPLAY_HZ = 30.0
#: The interpreter's thread switch interval while the loop runs [s] (see :meth:`LiveSession.run`).
GIL_SWITCH_S = 0.0005


class ViewerFailed(FpsQpError):
    """The display thread died (viser's server, a drawing error): the session stops, and a
    rig in the loop gets its ``on_stop``."""


class _Frame(NamedTuple):
    """What one tick did, for the display thread: configurations [rad], joint points [m], the Step."""

    tick: int
    q_commanded: np.ndarray
    points_commanded: np.ndarray
    q_measured: np.ndarray
    points_measured: np.ndarray
    step: Any
    active: tuple[str, ...] | None


@dataclass
class TickLog:
    """Per tick: when it was due and started [s from the start], its compute time [s],
    the error [m], the clearance [m] and the fault code ('' for none)."""

    due: list[float] = field(default_factory=list)
    start: list[float] = field(default_factory=list)
    compute: list[float] = field(default_factory=list)
    error: list[float] = field(default_factory=list)
    clearance: list[float] = field(default_factory=list)
    fault: list[str] = field(default_factory=list)

    @property
    def lateness(self) -> np.ndarray:
        """How late each tick started [s]."""
        return np.asarray(self.start) - np.asarray(self.due)

    def late_fraction(self, threshold_s: float = LATE_S) -> float:
        """The fraction of ticks that started more than ``threshold_s`` late."""
        return float(np.mean(self.lateness > threshold_s)) if self.due else 0.0

    def write(self, path: str | Path) -> None:
        """One CSV row per tick (milliseconds and millimetres).

        Raises:
            FpsQpError: The file cannot be written.
        """
        try:
            self._write(path)
        except OSError as err:
            raise FpsQpError(f"--tick-log {path}: cannot be written ({err.strerror or err})") from err

    def _write(self, path: str | Path) -> None:
        with open(path, "w", newline="") as fh:
            writer = csv.writer(fh)
            writer.writerow(["tick", "due_s", "start_s", "late_ms", "compute_ms", "error_mm", "clearance_mm", "fault"])
            for k, row in enumerate(zip(self.due, self.start, self.compute, self.error, self.clearance, self.fault)):
                due, start, compute, error, clearance, fault = row
                writer.writerow([k, f"{due:.6f}", f"{start:.6f}", f"{(start - due) * 1e3:.3f}", f"{compute * 1e3:.3f}",
                                 f"{error * 1e3:.3f}", "" if not math.isfinite(clearance) else f"{clearance * 1e3:.3f}",
                                 fault])


@dataclass(frozen=True)
class LiveSummary:
    """How a :meth:`LiveSession.run` went.

    Attributes:
        ticks: Ticks run.
        duration_s: Wall time [s].
        late_fraction: Fraction of ticks that started more than :data:`LATE_S` late.
        faults: Ticks with a fault.
        rig: The rig's last line, or None without a rig.
        stopped: Why a fault stopped the run early (a rig fault), or None.
        interrupted: ``interrupted (Ctrl-C)`` (or SIGTERM, SIGHUP) when that ended it: the
            usual way to end ``fps-qp live``, not a fault.
    """

    ticks: int
    duration_s: float
    late_fraction: float
    faults: int
    rig: str | None = None
    stopped: str | None = None
    interrupted: str | None = None

    @property
    def ok(self) -> bool:
        """No fault stopped the run (Ctrl-C is not one)."""
        return self.stopped is None

    def line(self) -> str:
        """One line for the terminal: ticks, lateness, faults, how it ended."""
        text = (f"fps-qp live: {self.ticks} ticks in {self.duration_s:.1f} s, {self.late_fraction:.2%} late by "
                f"> {LATE_S * 1e3:g} ms, {self.faults} tick(s) with a fault")
        for extra in (self.interrupted, self.rig, self.stopped):
            text += f"; {extra}" if extra else ""
        return text


class LiveSession:
    """The Controller of a config, driven from the browser (module docstring).

    Args:
        config: A loaded :class:`~fps_qp.config.Config`.
        port, host: Where to serve (port 0: any free one).
        rate_hz: Ticks per second [Hz], ``dt = 1 / rate_hz``.
        meshes: Draw the URDF's visual meshes when it has them.
        rig: A rig config (or its path) to stream every tick to; None: no rig.
        serial_port: The rig's serial device (overrides the rig config's).
        tick_log: Write the tick log there when :meth:`run` ends.
        bus: An open bus for the rig instead of the serial port (tests).

    Raises:
        FpsQpError: viser missing, a bad rate, a config that cannot run, a rig that does not fit.
    """

    def __init__(self, config, *, port: int = 8080, host: str = "127.0.0.1", rate_hz: float = 50.0,
                 meshes: bool = True, rig: Any = None, serial_port: str | None = None,
                 tick_log: str | Path | None = None, bus: Any = None) -> None:
        viser = require_viser("live")
        from ..build import build_controller
        from ..plots.run_figures import robot_root

        if not (math.isfinite(rate_hz) and 0 < rate_hz <= MAX_RATE_HZ):
            raise FpsQpError(f"--rate: must be in (0, {MAX_RATE_HZ:g}] Hz, got {rate_hz:g}")
        self.config = config
        self.controller = controller = build_controller(config)
        self.rate, self.dt = float(rate_hz), 1.0 / float(rate_hz)
        self.tick_log_path = None if tick_log is None else Path(tick_log)
        if self.tick_log_path is not None:
            TickLog().write(self.tick_log_path)     # a file that cannot be written stops here
        robot = controller.robot
        self.rig = RigStream(rig, robot.joint_names, self.rate, serial_port, bus) if rig is not None else None
        self.q = controller.q0.copy()
        self.q_commanded = self.q.copy()
        root = robot_root(robot, self.q)
        space = controller.space
        self.planar = space.kind == "planar"
        self.world = WorldDrawing.of(controller.scene, root, robot.state(self.q).joint_points,
                                     goal=controller.scene.goal, planar=self.planar,
                                     reach=robot.reach if self.planar else 0.0)
        self.server = viser.ViserServer(host=host, port=port, label=f"fps-qp live: {self.title}", verbose=False)
        draw_world(self.server, self.world)
        bodies = arm_bodies(robot, root, self.q, meshes=meshes)
        self.arm = ArmNodes(self.server, bodies)
        self.ghost = ArmNodes(self.server, bodies, "/ghost", ghost=True) if self.rig is not None else None
        set_camera(self.server, self.world)
        self.gizmo = self._add_gizmo(space.kind)
        self._target_key: bytes | None = None
        self.log = TickLog()
        self.ticks = 0
        self.last_step = None
        self.panel = LivePanel(self.server, controller, self)
        self._points_commanded = robot.state(self.q).joint_points
        self.arm.show(self.q, self._points_commanded)           # the start, before the first tick
        if self.ghost is not None:
            self.ghost.show(self.q, self._points_commanded)
        self._latest: _Frame | None = None
        self._display_stop = threading.Event()
        self._restart = False
        self._prepared = False

    @property
    def title(self) -> str:
        """``case_study_2: FPS, 5 joints (planar)``."""
        robot = self.controller.robot
        return f"{self.config.name}: {self.controller.method.name.upper()}, {robot.n} joints ({self.controller.space.kind})"

    @property
    def url(self) -> str:
        """Where a browser opens the session."""
        host = self.server.get_host()
        return f"http://{'localhost' if host in ('0.0.0.0', '127.0.0.1') else host}:{self.server.get_port()}"

    def _add_gizmo(self, kind: str):
        """The target: at the tip's start pose, so that nothing moves until it is dragged."""
        state = self.controller.evaluate(self.q).state
        measure = self.controller.space.measure(state)
        wxyz = (1.0, 0.0, 0.0, 0.0)
        if kind == "pose":
            wxyz = (measure[6], *measure[3:6])
        return self.server.scene.add_transform_controls(
            "/target", scale=0.18 * self.world.size, position=tuple(state.tip), wxyz=wxyz,
            active_axes=(True, True, not self.planar), disable_rotations=kind != "pose", depth_test=False)

    # -- the target --------------------------------------------------------------------
    def target(self) -> tuple[np.ndarray, np.ndarray | None]:
        """The gizmo's position (its x, y for a planar task) [m] and, for a pose task, its
        orientation ``(x, y, z, w)``."""
        position = np.array(self.gizmo.position, dtype=float)
        if self.planar:
            return position[:2], None
        if self.controller.space.kind != "pose":
            return position, None
        w, x, y, z = (float(v) for v in self.gizmo.wxyz)
        return position, np.array([x, y, z, w])

    def move_target(self, position, wxyz=None) -> None:
        """Put the gizmo somewhere, as a drag in the browser does [m]."""
        position = np.asarray(position, dtype=float)
        if position.size == 2:
            position = np.append(position, 0.0)
        self.gizmo.position = tuple(position)
        if wxyz is not None:
            self.gizmo.wxyz = tuple(wxyz)

    def _follow_gizmo(self) -> None:
        position, orientation = self.target()
        key = position.tobytes() + (b"" if orientation is None else orientation.tobytes())
        if key != self._target_key:
            self.controller.set_target(position, orientation)
            self._target_key = key

    def request_restart(self) -> None:
        """Back to the start configuration at the next tick (the panel's button; no rig)."""
        self._restart = self.rig is None

    def _back_to_start(self) -> None:
        """The start configuration, the Controller reset, the target on the tip."""
        self._restart = False
        self.controller.reset()
        self.q = self.q_commanded = self.controller.q0.copy()
        state = self.controller.evaluate(self.q).state
        self._points_commanded = state.joint_points
        self.move_target(state.tip)

    # -- one tick ----------------------------------------------------------------------
    def tick(self):
        """One control tick (steps 1-3 of the module docstring); returns the Controller's Step.
        What it did is published for the display (:meth:`_publish`); nothing is drawn here.

        Raises:
            KeyboardInterrupt, CommError, ServoError, ConfigError: a rig stream must stop.
        """
        if self._restart:
            self._back_to_start()
        self._follow_gizmo()
        if self.rig is not None and self.ticks > 0:     # the first tick's q was read by open()
            self.q = self.rig.measure(self.ticks)
        step = self.controller.step(self.q, self.dt)
        self.last_step = step
        if step.fault is None and step.moved:
            self.q_commanded = step.q_next
            self._points_commanded = step.next_state.joint_points
        if self.rig is not None:
            self.rig.send(self.q_commanded, self.ticks + 1)
        elif step.fault is None and step.moved:
            self.q = step.q_next
        self.ticks += 1
        self._publish(step)
        return step

    def _publish(self, step) -> None:
        """Hand the display what this tick did: one tuple, swapped in whole."""
        measured = self.controller.evaluate(self.q).state.joint_points   # the next tick reuses it
        active = step.active if self.ticks % self.panel.text_every == 0 else None
        self.panel.record(step, self.ticks)
        self._latest = _Frame(self.ticks, self.q_commanded, self._points_commanded, self.q.copy(), measured, step,
                              active)

    # -- the display -------------------------------------------------------------------
    def _display_loop(self) -> None:
        """The arm (and the ghost) and the panel, at most :data:`DISPLAY_HZ` times a second,
        from the last published tick: the control loop never waits on the viewer."""
        shown = None
        try:
            while not self._display_stop.wait(1.0 / DISPLAY_HZ):
                frame = self._latest
                if frame is not None and frame is not shown:
                    self.draw(frame)
                    shown = frame
        except Exception as err:            # the control loop sees it and stops (on_stop applies)
            self._display_error = err

    def draw(self, frame: _Frame | None = None) -> None:
        """Draw a published tick (default the last one): arms, then the panel."""
        frame = frame or self._latest
        if frame is None:
            return
        with self.server.atomic():
            self.arm.show(frame.q_commanded, frame.points_commanded)
            if self.ghost is not None:
                self.ghost.show(frame.q_measured, frame.points_measured)
        self.panel.refresh(frame.step, frame.tick, frame.active)

    # -- the loop ----------------------------------------------------------------------
    def prepare(self) -> None:
        """Compile the tick's kernels and, with a rig, open it and bring the servos to the
        start (:meth:`RigStream.open`); done once, by :meth:`run` if not before.

        Raises:
            FpsQpError: The rig's port does not open, a servo is missing, the start is outside
                the rig's limits (nothing moved).
        """
        if self._prepared:
            return
        self.controller.warm_up(self.q, self.dt)
        if self.rig is not None:
            self.q = self.rig.open(self.q)
            self.q_commanded = self.rig.goal.copy()
            self._points_commanded = self.controller.evaluate(self.q_commanded).state.joint_points
        self._prepared = True

    def run(self, duration_s: float | None = None, ticks: int | None = None, stop=None, *,
            clock=time.perf_counter, sleep=time.sleep) -> LiveSummary:
        """Tick at the rate until ``duration_s`` [s], ``ticks`` ticks, ``stop`` (an Event) is
        set, Ctrl-C, or a rig fault; the rig is stopped (``on_stop``) whatever ends it."""
        self.prepare()
        stopped, error, interrupted = None, None, None
        period = self.dt
        # viser's threads (its event loop encodes every message) hold the GIL for up to the
        # switch interval (5 ms by default) when the loop wakes up: a tick would start that late.
        switch_interval = sys.getswitchinterval()
        sys.setswitchinterval(min(switch_interval, GIL_SWITCH_S))
        self._display_stop.clear()
        self._display_error = None
        display = threading.Thread(target=self._display_loop, name="fps-qp-live-display", daemon=True)
        display.start()
        start = clock()
        due = start
        try:
            while not (stop is not None and stop.is_set()):
                if ticks is not None and self.ticks >= ticks:
                    break
                if duration_s is not None and due - start >= duration_s:
                    break
                now = clock()
                if now < due:
                    sleep(due - now)
                    now = clock()
                elif now - due > period:
                    due = now                     # start the grid again: no burst of catch-up ticks
                if self._display_error is not None:
                    raise ViewerFailed(f"the viewer failed: {self._display_error!r}") from self._display_error
                step = self.tick()
                self._record(due - start, now - start, clock() - now, step)
                due += period
        except KeyboardInterrupt as err:      # Ctrl-C, SIGTERM, SIGHUP: how a session ends
            interrupted, error = _stop_text(err), err
        except (*STREAM_FAULTS, ViewerFailed) as err:
            if self.rig is None:
                raise
            stopped, error = _stop_text(err), err
        except BaseException as err:          # anything else still stops the rig as a fault
            error = err
            raise
        finally:
            sys.setswitchinterval(switch_interval)
            rig_line = self.rig.stop(error) if self.rig is not None else None   # on_stop first
            self._display_stop.set()
            display.join(timeout=1.0)
            if self._display_error is None:
                self.draw()
            if self.tick_log_path is not None:
                self.log.write(self.tick_log_path)
        faults = sum(1 for f in self.log.fault if f)
        return LiveSummary(self.ticks, clock() - start, self.log.late_fraction(), faults, rig_line, stopped,
                           interrupted)

    def _record(self, due: float, began: float, compute: float, step) -> None:
        log = self.log
        log.due.append(due)
        log.start.append(began)
        log.compute.append(compute)
        log.error.append(step.error_m)
        log.clearance.append(math.nan if step.min_clearance_m is None else step.min_clearance_m)
        log.fault.append(step.fault[0] if step.fault else "")

    def close(self) -> None:
        """Stop the rig (if still streaming) and the server."""
        if self.rig is not None:
            self.rig.stop()
        self.server.stop()


def _stop_text(err: BaseException) -> str:
    if isinstance(err, KeyboardInterrupt):
        from ..rig.signals import interruption_text

        return interruption_text(err)
    return str(err)
