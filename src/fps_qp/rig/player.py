"""Play a run's joint trajectory on the AX-12 rig and log commanded against measured.

Sequence of one :func:`play`:

1. Read ``RUN_DIR/trajectory.csv``, check the joint count against the rig's IDs and every
   angle of every row against the joint limits and the 0..1023 tick range. A violation
   raises :class:`~fps_qp.errors.ConfigError` before the port is opened.
2. Stretch and resample the trajectory to the frame rate and the joint speed limit
   (:func:`~fps_qp.rig.trajectory.resample`).
3. Open the port (or, for ``dry_run``, the hex dump file), PING every servo (a missing one
   raises :class:`~fps_qp.errors.CommError` naming it), write the return delay if
   configured, READ the present positions, set the moving speed (never 0) and SYNC WRITE
   the first goal before enabling torque, so that no servo jumps to a stale goal.
4. If a servo stands away from the first pose, prepend an approach ramp at the speed limit
   (not in a dry run: nothing is read back there).
5. Stream one SYNC WRITE of goal positions per frame and READ every servo's present
   position every ``read_every`` frames (the AX-12 has no sync read); after the last
   frame keep reading for ``settle_s`` so the log shows the servos arriving.
6. Any fault stops the stream at once: Ctrl-C, a damaged (bad checksum) status, a status
   with error bits, or a status still missing after ``retries`` re-sends. Nothing is sent
   afterwards, except a broadcast torque-off when ``on_stop`` is ``torque_off`` (which
   applies to every end of the stream, a completed one included). The log and the plot are
   written either way and the result says why the stream stopped.
"""

from __future__ import annotations

import enum
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

import numpy as np

from fps_qp.errors import CommError, ConfigError, ServoError
from fps_qp.results import RIG_PLOT_PNG
from fps_qp.rig.bus import Bus, HexDumpBus, SerialBus
from fps_qp.rig.config import RigConfig, load_rig_config
from fps_qp.rig.driver import Ax12Driver
from fps_qp.rig.errors import ChecksumError, NoStatusError
from fps_qp.rig.log import LOG_NAME, RigLog
from fps_qp.rig.plot import plot_commanded_vs_measured
from fps_qp.rig.protocol import BROADCAST_ID
from fps_qp.rig.trajectory import check_trajectory, read_trajectory, resample
from fps_qp.rig.units import TICK_RAD, speed_to_ticks

__all__ = [
    "StopReason",
    "PlayResult",
    "play",
    "LOG_NAME",
    "PLOT_NAME",
    "TRAJECTORY_NAME",
    "approach_ramp",
]

TRAJECTORY_NAME = "trajectory.csv"
PLOT_NAME = RIG_PLOT_PNG


class StopReason(enum.Enum):
    """Why the stream ended."""

    COMPLETED = "completed"
    INTERRUPTED = "interrupted"
    CHECKSUM_ERROR = "checksum_error"
    SERVO_ERROR = "servo_error"
    NO_REPLY = "no_reply"
    COMM_ERROR = "comm_error"


@dataclass(frozen=True)
class PlayResult:
    """Outcome of :func:`play`.

    Attributes:
        reason: Why the stream ended.
        message: One line for humans.
        frames_planned: Goal frames of the resampled trajectory, approach ramp included.
        frames_sent: Goal frames actually sent.
        duration_s: Wall time from the first to the last goal frame [s].
        achieved_rate_hz: Goal frames per second actually achieved [Hz] (0 when < 2 frames;
            in a dry run, the nominal rate).
        late_frames: Frames sent more than one period late (the schedule then restarts).
        ramp_frames: Frames of the approach ramp from the servos' present pose.
        final_error_rad: Largest |commanded - measured| over the joints at the last row
            that was read back [rad], or None if nothing was read.
        log_path: ``rig_log.csv``.
        plot_path: The PNG, or None if plotting was off or failed.
        dry_run_path: The hex dump, for a dry run.
        error: The exception that stopped the stream, if any.
    """

    reason: StopReason
    message: str
    frames_planned: int
    frames_sent: int
    duration_s: float
    achieved_rate_hz: float
    late_frames: int
    ramp_frames: int
    final_error_rad: float | None
    log_path: Path
    plot_path: Path | None
    dry_run_path: Path | None = None
    error: BaseException | None = field(default=None, compare=False)

    @property
    def completed(self) -> bool:
        """Whether every frame was sent and the stream ended normally."""
        return self.reason is StopReason.COMPLETED


def approach_ramp(
    start: np.ndarray, goal: np.ndarray, speed_limit: float, rate_hz: float
) -> np.ndarray:
    """Frames [rad] from ``start`` toward ``goal`` (exclusive) at most ``speed_limit`` apart.

    Returns:
        Shape (k, n); empty when every joint is within one tick of the goal.
    """
    delta = np.asarray(goal, dtype=float) - np.asarray(start, dtype=float)
    largest = float(np.max(np.abs(delta))) if delta.size else 0.0
    if largest <= TICK_RAD:
        return np.zeros((0, delta.size))
    k = math.ceil(largest / (speed_limit / rate_hz))
    return start + np.outer(np.arange(k) / k, delta)


def _reason_of(err: BaseException) -> StopReason:
    if isinstance(err, KeyboardInterrupt):
        return StopReason.INTERRUPTED
    if isinstance(err, ChecksumError):
        return StopReason.CHECKSUM_ERROR
    if isinstance(err, ServoError):
        return StopReason.SERVO_ERROR
    if isinstance(err, NoStatusError):
        return StopReason.NO_REPLY
    return StopReason.COMM_ERROR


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


def play(
    run_dir: str | Path,
    rig_config: RigConfig | str | Path,
    port: str | None = None,
    rate_hz: float | None = None,
    dry_run: str | Path | None = None,
    *,
    bus: Bus | None = None,
    settle_s: float = 0.2,
    plot: bool = True,
    on_frame: Callable[[int], None] | None = None,
    clock: Callable[[], float] = time.perf_counter,
    sleep: Callable[[float], None] = time.sleep,
) -> PlayResult:
    """Play ``RUN_DIR/trajectory.csv`` on the rig.

    Args:
        run_dir: Run directory; ``trajectory.csv`` is read from it and ``rig_log.csv`` and
            ``rig_commanded_vs_measured.png`` are written to it.
        rig_config: A :class:`RigConfig` or the path of a rig YAML.
        port: Serial device; overrides the config's ``port``.
        rate_hz: Frame rate [Hz]; overrides the config's ``rate_hz``.
        dry_run: Write every packet as a hex line to this file instead of opening a port.
            The dump holds every packet the host would send (PINGs and READs included),
            assuming each reply arrives at the first attempt and the servos already stand
            at the first pose (no approach ramp); replies are not simulated, so the log
            has commanded angles only.
        bus: An already open bus to use instead of opening ``port`` (it is not closed).
        settle_s: Time to keep reading positions after the last frame [s].
        plot: Write the PNG.
        on_frame: Called with the frame index before each frame is sent (a test hook). A
            KeyboardInterrupt, CommError or ServoError it raises stops the stream like the
            corresponding fault; anything else propagates (after the log is closed).
        clock: Monotonic clock [s].
        sleep: Sleep function [s].

    Returns:
        The :class:`PlayResult`; faults during the stream are reported there, not raised.

    Raises:
        ConfigError: Bad rig config or rate, no port, joint count mismatch, an angle out of
            the limits or the tick range (nothing is sent).
        TrajectoryError: ``trajectory.csv`` missing or malformed.
        CommError: The port does not open, or a servo does not answer PING (nothing moved).
        ServoError: A servo reports an error while being prepared (nothing moved).
    """
    rig = rig_config if isinstance(rig_config, RigConfig) else load_rig_config(rig_config)
    rate = rig.rate_hz if rate_hz is None else float(rate_hz)
    if not (math.isfinite(rate) and 0.0 < rate <= 1000.0):
        raise ConfigError("rate_hz", f"must be in (0, 1000] Hz, got {rate_hz!r}")
    if not (math.isfinite(settle_s) and settle_s >= 0.0):
        raise ConfigError("settle_s", f"must be >= 0, got {settle_s!r}")
    run_dir = Path(run_dir)
    trajectory = read_trajectory(run_dir / TRAJECTORY_NAME)
    check_trajectory(trajectory, rig)
    _, frames = resample(trajectory.t, trajectory.q, rate, rig.speed_limit)

    dry_path = None if dry_run is None else Path(dry_run)
    link = _Link.open(bus, dry_path, port or rig.port, rig)
    driver = Ax12Driver(link.bus)
    try:
        ramp, ticks, commanded = _prepare(driver, rig, frames, rate, link.where)
    except BaseException:
        link.close()
        raise
    log = RigLog(run_dir / LOG_NAME, trajectory.joint_names)
    stream = _stream(driver, rig, ticks, commanded, log, link, rate=rate, settle_s=settle_s,
                     on_frame=on_frame, clock=clock, sleep=sleep)
    plot_path: Path | None = None
    if plot:
        title = (f"{run_dir.name}: commanded angles, dry run (nothing measured)" if dry_run is not None
                 else f"{run_dir.name}: commanded vs measured ({stream.reason.value})")
        plot_path = _plot(log, trajectory.joint_names, run_dir / PLOT_NAME, title)
    return _result(stream, rig, link, rate, len(ticks), len(ramp), log.path, plot_path, dry_path)


@dataclass
class _Link:
    """The bus :func:`play` talks through, and what it must close: a bus it opened, a hex dump.

    Attributes:
        where: The bus as error messages name it: the device, or ``dry run``.
    """

    bus: Bus
    dump: IO[str] | None
    own_bus: bool
    where: str

    @classmethod
    def open(cls, bus: Bus | None, dry_path: Path | None, device: str | None, rig: RigConfig) -> "_Link":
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

    def close(self) -> None:
        if self.own_bus:
            self.bus.close()
        if self.dump is not None:
            self.dump.close()


def _prepare(driver: Ax12Driver, rig: RigConfig, frames: np.ndarray, rate: float,
             where: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Steps 3-4 of the module docstring: nothing moves until torque is enabled.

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
    commanded = joint_map.to_radians(ticks)
    speed_ticks = speed_to_ticks(rig.speed_limit)
    for servo_id in rig.ids:
        driver.set_moving_speed(servo_id, speed_ticks)
    first_goal = dict(zip(rig.ids, (int(v) for v in ticks[0])))
    driver.set_goal_positions(first_goal)
    try:
        for servo_id in rig.ids:
            driver.set_torque(servo_id, True)
    except BaseException:
        if rig.on_stop == "torque_off":
            _torque_off(driver)   # the first goal went out: some servo may hold torque
        raise
    return ramp, ticks, commanded


@dataclass
class _Stream:
    """What the stream has done so far (kept when a fault stops it).

    Attributes:
        unlogged: A frame sent but not yet logged: (time [s], commanded angles [rad]).
    """

    sent: int = 0
    late: int = 0
    send_times: list[float] = field(default_factory=list)
    stop_error: BaseException | None = None
    reason: StopReason = StopReason.COMPLETED
    last_error: float | None = None
    unlogged: tuple[float, np.ndarray] | None = None


def _stream(driver: Ax12Driver, rig: RigConfig, ticks: np.ndarray, commanded: np.ndarray, log: RigLog,
            link: _Link, *, rate: float, settle_s: float, on_frame: Callable[[int], None] | None,
            clock: Callable[[], float], sleep: Callable[[float], None]) -> _Stream:
    """Steps 5-6 of the module docstring: stream the frames until done or a fault, then stop.

    Whatever ends the stream, the last goal sent is logged, torque goes off if ``on_stop``
    says so, and the link and the log are closed.
    """
    stream = _Stream()
    try:
        _stream_frames(driver, rig, ticks, commanded, log, stream, rate=rate, settle_s=settle_s, dry=link.dry,
                       on_frame=on_frame, clock=clock, sleep=sleep)
    except (KeyboardInterrupt, CommError, ServoError) as err:
        stream.stop_error = err
        stream.reason = _reason_of(err)
    finally:
        if stream.unlogged is not None:
            log.row(*stream.unlogged, None)  # the goal went out; nothing was measured
        if rig.on_stop == "torque_off":
            _torque_off(driver)
        link.close()
        log.close()
    return stream


def _stream_frames(driver: Ax12Driver, rig: RigConfig, ticks: np.ndarray, commanded: np.ndarray, log: RigLog,
                   stream: _Stream, *, rate: float, settle_s: float, dry: bool,
                   on_frame: Callable[[int], None] | None, clock: Callable[[], float],
                   sleep: Callable[[float], None]) -> None:
    """One goal frame per period, with read-backs, then the settling reads; a fault
    propagates, ``stream`` says what was done up to it."""
    joint_map = rig.joint_map
    n_frames = len(ticks)
    period = 1.0 / rate
    settle_frames = math.ceil(settle_s * rate - 1e-9)

    def read_back(row: int) -> np.ndarray | None:
        if row % rig.read_every:
            return None
        values = [driver.read_present_position(servo_id) for servo_id in rig.ids]
        if any(v is None for v in values):
            return None
        return joint_map.to_radians(np.array(values, dtype=float))

    start_time = clock()
    deadline = start_time
    for k in range(n_frames + settle_frames):
        if on_frame is not None:
            on_frame(k)
        if not dry:
            now = clock()
            if now < deadline:
                sleep(deadline - now)
            elif now - deadline > period:
                stream.late += 1
                deadline = now
        t_row = (clock() - start_time) if not dry else k * period
        index = min(k, n_frames - 1)
        if k < n_frames:
            driver.set_goal_positions(dict(zip(rig.ids, (int(v) for v in ticks[k]))))
            stream.sent += 1
            stream.send_times.append(t_row)
        stream.unlogged = (t_row, commanded[index])
        measured = read_back(k)
        if measured is not None:
            stream.last_error = float(np.max(np.abs(measured - commanded[index])))
        log.row(t_row, commanded[index], measured)
        stream.unlogged = None
        deadline += period


def _plot(log: RigLog, joint_names: Sequence[str], path: Path, title: str) -> Path | None:
    """The commanded-vs-measured figure, or None when it cannot be written."""
    t_arr, cmd_arr, meas_arr = log.arrays()
    try:
        return plot_commanded_vs_measured(t_arr, cmd_arr, meas_arr, joint_names, path, title=title)
    except OSError:
        return None  # the log is what matters; a full disk must not hide the result


def _result(stream: _Stream, rig: RigConfig, link: _Link, rate: float, n_frames: int, ramp_frames: int,
            log_path: Path, plot_path: Path | None, dry_path: Path | None) -> PlayResult:
    """The :class:`PlayResult` of a stream: timing from the send times, one line for humans."""
    send_times = stream.send_times
    duration = send_times[-1] - send_times[0] if len(send_times) > 1 else 0.0
    achieved = rate if link.dry else ((len(send_times) - 1) / duration if duration > 0 else 0.0)
    return PlayResult(
        reason=stream.reason,
        message=_message(stream, n_frames, rate, duration, achieved, rig, link.bus),
        frames_planned=n_frames,
        frames_sent=stream.sent,
        duration_s=duration,
        achieved_rate_hz=achieved,
        late_frames=stream.late,
        ramp_frames=ramp_frames,
        final_error_rad=stream.last_error,
        log_path=log_path,
        plot_path=plot_path,
        dry_run_path=dry_path,
        error=stream.stop_error,
    )


def _message(stream: _Stream, n_frames: int, rate: float, duration: float, achieved: float,
             rig: RigConfig, bus: Bus) -> str:
    """The one line of :attr:`PlayResult.message`."""
    period = 1.0 / rate
    after = "torque off" if rig.on_stop == "torque_off" else "servos holding"
    if stream.stop_error is None and isinstance(bus, HexDumpBus):
        return (f"dry run: {stream.sent}/{n_frames} frames ({(n_frames - 1) * period:.2f} s at "
                f"{rate:g} Hz), {len(bus.packets)} packets")
    if stream.stop_error is None:
        return (f"played {stream.sent}/{n_frames} frames in {duration:.2f} s "
                f"({achieved:.1f} frames/s); {after}")
    what = "interrupted (Ctrl-C)" if stream.reason is StopReason.INTERRUPTED else str(stream.stop_error)
    return f"stopped after {stream.sent}/{n_frames} frames: {what}; {after}"


def _torque_off(driver: Ax12Driver) -> None:
    """Broadcast torque off; a failing port must not hide the original fault."""
    try:
        driver.set_torque(BROADCAST_ID, False)
    except CommError:
        pass
