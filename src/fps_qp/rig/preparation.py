"""Before the stream: the link to the servos, and their preparation (steps 3-4 of
:mod:`fps_qp.rig.player`).

:class:`Link` opens the bus :func:`~fps_qp.rig.player.play` talks through (a serial port,
a dry-run hex dump, or a bus it was given). :func:`prepare` PINGs every servo, writes the
return delay, READs where they stand (nothing moves up to here), plans the approach ramp,
then sets the moving speed, SYNC WRITEs the first goal and enables torque. From the moving
speed on a servo may move: a failure there applies ``on_stop`` before it propagates.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import IO

import numpy as np

from fps_qp.errors import CommError, ConfigError
from fps_qp.rig.bus import Bus, HexDumpBus, SerialBus
from fps_qp.rig.config import RigConfig
from fps_qp.rig.driver import Ax12Driver
from fps_qp.rig.errors import NoStatusError
from fps_qp.rig.protocol import BROADCAST_ID
from fps_qp.rig.signals import StopSignals
from fps_qp.rig.units import TICK_RAD, frame_step_limit, speed_to_ticks

__all__ = ["Link", "approach_ramp", "prepare", "torque_off"]


@dataclass
class Link:
    """The bus :func:`~fps_qp.rig.player.play` talks through, and what it must close: a bus
    it opened, a hex dump.

    Attributes:
        where: The bus as error messages name it: the device, or ``dry run``.
    """

    bus: Bus
    dump: IO[str] | None
    own_bus: bool
    where: str

    @classmethod
    def open(cls, bus: Bus | None, dry_path: Path | None, device: str | None, rig: RigConfig) -> Link:
        """``bus`` as given, else a hex dump to ``dry_path``, else the serial port ``device``."""
        dump: IO[str] | None = None
        own_bus = bus is None
        if bus is None:
            if dry_path is not None:
                try:
                    dump = dry_path.open("w", encoding="utf-8")
                except OSError as err:
                    why = f"cannot write {dry_path}: {err.strerror or err}"
                    raise ConfigError("dry_run", why) from err
                bus = HexDumpBus(dump)
            elif device is None:
                raise ConfigError("port", "no serial port: set 'port' in the rig config or pass --port",
                                  rig.source)
            else:
                bus = SerialBus.open(device, rig.baud_rate, timeout_s=rig.timeout_s, retries=rig.retries)
        where = "dry run" if isinstance(bus, HexDumpBus) else str(device or getattr(bus, "name", "bus"))
        return cls(bus, dump, own_bus, where)

    @property
    def dry(self) -> bool:
        """Packets go to a hex dump: nothing is read back, no clock is kept."""
        return isinstance(self.bus, HexDumpBus)

    def close(self) -> CommError | None:
        """Close what :meth:`open` opened; never raises.

        Returns:
            The error of a hex dump that could not be written in full, if any.
        """
        if self.own_bus:
            self.bus.close()
        if self.dump is not None:
            try:
                self.dump.close()
            except OSError as err:
                return CommError(f"dry run: cannot write the packet dump: {err.strerror or err}")
        return None


def approach_ramp(
    start: np.ndarray, goal: np.ndarray, speed_limit: float, rate_hz: float
) -> np.ndarray:
    """Frames [rad] from ``start`` toward ``goal`` (exclusive), each step below
    :func:`~fps_qp.rig.units.frame_step_limit` on every joint (so at most ``speed_limit /
    rate_hz`` apart once rounded to ticks).

    Returns:
        Shape (k, n); empty when every joint is within one tick of the goal.
    """
    delta = np.asarray(goal, dtype=float) - np.asarray(start, dtype=float)
    largest = float(np.max(np.abs(delta))) if delta.size else 0.0
    if largest <= TICK_RAD:
        return np.zeros((0, delta.size))
    k = math.ceil(largest / frame_step_limit(speed_limit, rate_hz))
    return start + np.outer(np.arange(k) / k, delta)


def torque_off(driver: Ax12Driver) -> None:
    """Broadcast torque off; a failing port must not hide the original fault."""
    try:
        driver.set_torque(BROADCAST_ID, False)
    except CommError:
        pass


def _ping_all(driver: Ax12Driver, rig: RigConfig, where: str) -> None:
    """PING every configured servo; raise one CommError naming all missing ones."""
    missing = []
    for servo_id in rig.ids:
        try:
            driver.ping(servo_id)
        except NoStatusError:
            missing.append(servo_id)
    if missing:
        ids = ", ".join(map(str, missing))
        raise CommError(
            f"servo(s) {ids} do not answer PING on {where} at {rig.baud_rate} bit/s "
            f"({1 + rig.retries} attempt(s) each); nothing was moved. Check power, wiring and "
            f"IDs (fps-qp rig scan --port ...)"
        )


def _frames_from_present(driver: Ax12Driver, rig: RigConfig, frames: np.ndarray, rate: float,
                         where: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """PINGs, the return delay, the READs of where the servos stand: nothing moves.

    Returns:
        The approach ramp [rad], every frame in ticks (ramp first) and the commanded angles
        those ticks stand for [rad].
    """
    joint_map = rig.joint_map
    _ping_all(driver, rig, where)
    if rig.return_delay_us is not None:
        for servo_id in rig.ids:
            driver.set_return_delay(servo_id, rig.return_delay_us)
    present = [driver.read_present_position(servo_id) for servo_id in rig.ids]
    ramp = np.zeros((0, rig.n_joints))
    if all(p is not None for p in present):
        start = joint_map.to_radians(np.array(present, dtype=float))
        safe = np.array([rig.safe_interval(j) for j in range(rig.n_joints)])
        start = np.clip(start, safe[:, 0], safe[:, 1])
        ramp = approach_ramp(start, frames[0], rig.speed_limit, rate)
    all_frames = np.vstack([ramp, frames]) if len(ramp) else frames
    ticks = joint_map.to_ticks(all_frames)
    return ramp, ticks, joint_map.to_radians(ticks)


def prepare(driver: Ax12Driver, rig: RigConfig, frames: np.ndarray, rate: float, where: str,
            signals: StopSignals) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Steps 3-4 of :mod:`fps_qp.rig.player`: nothing moves until the moving speed is set.

    The moving speed goes first, then the first goal, then torque on, so that no servo
    jumps to a stale goal. If anything fails (or a signal arrives) from the moving speed
    on, ``on_stop`` applies (a broadcast torque-off for ``torque_off``) before the error
    propagates.

    Returns:
        As :func:`_frames_from_present`.
    """
    ramp, ticks, commanded = _frames_from_present(driver, rig, frames, rate, where)
    try:
        speed_ticks = speed_to_ticks(rig.speed_limit)
        for servo_id in rig.ids:
            driver.set_moving_speed(servo_id, speed_ticks)
        driver.set_goal_positions(dict(zip(rig.ids, (int(v) for v in ticks[0]))))
        for servo_id in rig.ids:
            driver.set_torque(servo_id, True)
    except BaseException:
        signals.stop()
        if rig.on_stop == "torque_off":
            torque_off(driver)   # a servo may hold torque from here on
        raise
    return ramp, ticks, commanded
