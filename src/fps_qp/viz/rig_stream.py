"""The AX-12 rig inside ``fps-qp live``: every tick's goal to the servos, their positions back.

The live loop has no trajectory to check and resample beforehand, so the player's rules
(:mod:`fps_qp.rig.player`) are applied one tick at a time, through the player's own code:

* the rig config, its rate and its joint count are checked before the port is opened
  (:func:`~fps_qp.rig.player.check_rate`); the link is opened and the servos prepared by
  :mod:`fps_qp.rig.preparation` (PING every servo, the return delay, their present
  positions; the moving speed, never 0; the first goal before torque on), and the approach
  ramp from where they stand to the Controller's start is streamed at the rate;
* every goal is checked against the rig's joint limits and the 0..1023 tick range by
  :func:`~fps_qp.rig.trajectory.check_trajectory` (a goal outside stops the stream), and no
  joint moves more than :func:`~fps_qp.rig.units.frame_step_limit` from one goal to the
  next (the speed limit at the rate);
* a fault (a lost or damaged status, a servo error, Ctrl-C, SIGTERM or SIGHUP through
  :class:`~fps_qp.rig.signals.StopSignals`) stops the stream, and so does its normal end:
  every stop applies ``on_stop`` (:func:`~fps_qp.rig.preparation.torque_off` for
  ``torque_off``) and closes the link.

Closed loop: the present positions, read at the start of a tick (every ``read_every`` ticks:
the servos have had a period to move toward the last goal), are the Controller's ``q``; on a
tick without a read, the last measured ``q`` plus the goals' motion since
(:meth:`RigStream.measured_q`).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from ..errors import CommError, ConfigError, ServoError
from ..rig.bus import Bus
from ..rig.config import RigConfig, load_rig_config
from ..rig.driver import Ax12Driver
from ..rig.errors import RigLogError
from ..rig.player import check_rate
from ..rig.preparation import Link, prepare, torque_off
from ..rig.signals import StopSignals, interruption_text
from ..rig.trajectory import Trajectory, check_trajectory
from ..rig.units import frame_step_limit

__all__ = ["RigStream", "STREAM_FAULTS"]

#: What stops a stream mid-run (as in the player).
STREAM_FAULTS = (KeyboardInterrupt, CommError, ServoError, RigLogError, ConfigError)


class RigStream:
    """The servos of a rig, one goal per tick.

    Args:
        rig: A :class:`RigConfig` or the path of a rig YAML.
        joint_names: The Controller's joints (their count must be the rig's).
        rate_hz: The live loop's rate [Hz] (checked as the player checks ``--rate``).
        port: Serial device; overrides the config's ``port``.
        bus: An already open bus to use instead (not closed here).

    Raises:
        ConfigError: A bad rig config or rate, or a joint count that differs.
    """

    def __init__(self, rig: RigConfig | str | Path, joint_names: list[str], rate_hz: float,
                 port: str | None = None, bus: Bus | None = None) -> None:
        self.rig = rig if isinstance(rig, RigConfig) else load_rig_config(rig)
        self.rate = check_rate(rate_hz, self.rig, "--rate")
        if self.rig.n_joints != len(joint_names):
            raise ConfigError("ids", f"the rig drives {self.rig.n_joints} servo(s) {list(self.rig.ids)} but the "
                              f"config's arm has {len(joint_names)} joint(s) ({', '.join(joint_names)})",
                              self.rig.source)
        self.joint_names = tuple(joint_names)
        self.port, self._bus = port, bus
        self.step_limit = frame_step_limit(self.rig.speed_limit, self.rate)
        self.link: Link | None = None
        self.driver: Ax12Driver | None = None
        self.signals = StopSignals()
        self.goal: np.ndarray | None = None        # the last goal sent [rad]
        self.measured: np.ndarray | None = None    # the last positions read [rad]
        self._goal_at_read: np.ndarray | None = None
        self.sent = 0
        self.stop_reason: str | None = None

    # -- start -------------------------------------------------------------------------
    def open(self, q0: np.ndarray, sleep=time.sleep) -> np.ndarray:
        """Open the link, prepare the servos and bring them to ``q0`` [rad] along the
        approach ramp; returns the positions then measured (the loop's first ``q``).

        Raises:
            ConfigError: ``q0`` outside the rig's limits or tick range (nothing sent).
            CommError: The port does not open, a servo does not answer (nothing moved).
            ServoError, KeyboardInterrupt: While preparing (``on_stop`` applied).
        """
        q0 = np.asarray(q0, dtype=float)
        self._check(q0)
        self.signals.__enter__()
        try:
            self.link = Link.open(self._bus, None, self.port or self.rig.port, self.rig)
            self.driver = Ax12Driver(self.link.bus)
            try:
                ramp, ticks, commanded = prepare(self.driver, self.rig, q0[None], self.rate, self.link.where,
                                                 self.signals)
            except BaseException:
                self.link.close()
                raise
        except BaseException:
            self.signals.__exit__(None, None, None)
            raise
        try:
            for k in range(1, len(ticks)):      # the ramp, at the rate, then the start
                sleep(1.0 / self.rate)
                self._send_ticks(ticks[k], commanded[k])
            self.goal = commanded[-1]
            self._read()
        except STREAM_FAULTS as err:
            self.stop(err)
            raise
        return self.measured_q()

    # -- one tick ----------------------------------------------------------------------
    def measure(self, tick: int) -> np.ndarray:
        """The Controller's ``q`` at the start of tick ``tick``: the present positions read
        now when a read is due (every ``read_every`` ticks; the servos have had a period to
        move toward the last goal), else :meth:`measured_q`.

        Raises:
            CommError, ServoError, KeyboardInterrupt: The stream must stop (call :meth:`stop`).
        """
        if tick % self.rig.read_every == 0:
            self._read()
        return self.measured_q()

    def send(self, q_goal: np.ndarray, tick: int) -> np.ndarray:
        """Send the goal of one tick, limited to the speed limit's step from the last one;
        returns the goal sent [rad] (whole ticks).

        Raises:
            ConfigError: The goal is outside the rig's limits or tick range (nothing sent).
            CommError, ServoError, KeyboardInterrupt: The stream must stop (call :meth:`stop`).
        """
        q_goal = np.asarray(q_goal, dtype=float)
        if self.goal is not None:
            q_goal = self.goal + np.clip(q_goal - self.goal, -self.step_limit, self.step_limit)
        self._check(q_goal, tick)
        ticks = self.rig.joint_map.to_ticks(q_goal)
        self._send_ticks(ticks, self.rig.joint_map.to_radians(ticks))
        return self.goal

    def measured_q(self) -> np.ndarray:
        """The last positions read [rad], plus the goals' motion since that read."""
        if self.measured is None:
            return self.goal.copy()
        return self.measured + (self.goal - self._goal_at_read)

    def _check(self, q: np.ndarray, tick: int = 0) -> None:
        """The player's check of a trajectory, on this one goal (:func:`check_trajectory`)."""
        row = Trajectory(self.joint_names, np.array([tick / self.rate]), q[None], np.array([tick]), "the live goal")
        check_trajectory(row, self.rig)

    def _send_ticks(self, ticks: np.ndarray, commanded: np.ndarray) -> None:
        with self.signals.critical():     # a goal sent is a goal counted
            self.driver.set_goal_positions(dict(zip(self.rig.ids, (int(v) for v in ticks))))
            self.sent += 1
            self.goal = commanded

    def _read(self) -> None:
        values = [self.driver.read_present_position(servo_id) for servo_id in self.rig.ids]
        if all(v is not None for v in values):
            self.measured = self.rig.joint_map.to_radians(np.array(values, dtype=float))
            self._goal_at_read = self.goal.copy()

    # -- stop --------------------------------------------------------------------------
    def stop(self, error: BaseException | None = None) -> str:
        """End the stream (idempotent): ``on_stop`` applied, the link closed. Returns one line."""
        if self.stop_reason is not None:
            return self.stop_reason
        self.signals.stop()
        try:
            if self.driver is not None and self.rig.on_stop == "torque_off":
                torque_off(self.driver)
            if self.link is not None:
                self.link.close()
        finally:
            self.signals.__exit__(None, None, None)
        after = "torque off" if self.rig.on_stop == "torque_off" else "servos holding"
        if error is None:
            why = "stream ended"
        elif isinstance(error, KeyboardInterrupt):
            why = f"stopped: {interruption_text(error)}"
        else:
            why = f"stopped: {error}"
        self.stop_reason = f"rig: {why} after {self.sent} goal(s); {after}"
        return self.stop_reason
