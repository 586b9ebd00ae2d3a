"""Play a run's joint trajectory on the AX-12 rig and log commanded against measured.

Sequence of one :func:`play`:

1. Read ``RUN_DIR/trajectory.csv``, check the joint count against the rig's IDs and every
   angle of every row against the joint limits and the 0..1023 tick range. A violation
   raises :class:`~fps_qp.errors.ConfigError` before the port is opened.
2. Stretch and resample the trajectory to the frame rate and the joint speed limit
   (:func:`~fps_qp.rig.trajectory.resample`; a rate outside 1..1000 Hz or too high for a
   frame to move one tick, or more than ``MAX_FRAMES`` frames, is refused).
3. Open ``rig_log.csv`` (a run directory that cannot be written stops here, before any
   packet), then the port (or, for ``dry_run``, the hex dump file); PING every servo (a
   missing one raises :class:`~fps_qp.errors.CommError` naming it), write the return delay
   if configured, READ the present positions, set the moving speed (never 0) and SYNC
   WRITE the first goal before enabling torque, so that no servo jumps to a stale goal
   (:mod:`~fps_qp.rig.preparation`).
4. If a servo stands away from the first pose, prepend an approach ramp at the speed limit
   (not in a dry run: nothing is read back there).
5. Stream one SYNC WRITE of goal positions per frame and READ every servo's present
   position every ``read_every`` frames (the AX-12 has no sync read); after the last
   frame keep reading for ``settle_s`` so the log shows the servos arriving.
6. Any fault stops the stream at once: Ctrl-C, SIGTERM or SIGHUP
   (:mod:`~fps_qp.rig.signals`), a damaged (bad checksum) status, a status with error bits,
   a status still missing after ``retries`` re-sends, a log that cannot be written (a full
   disk). Nothing is sent afterwards, except a broadcast torque-off when ``on_stop`` is
   ``torque_off`` (which applies to every end of the stream from the moving speed on, a
   completed one included). The log is closed with every row sent so far, the plot is
   written, and the result says why the stream stopped.
"""

from __future__ import annotations

import enum
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fps_qp.errors import CommError, ConfigError, ServoError
from fps_qp.results import RIG_PLOT_PNG, OutputError, record_files
from fps_qp.rig.bus import Bus, HexDumpBus
from fps_qp.rig.config import RigConfig, load_rig_config
from fps_qp.rig.driver import Ax12Driver
from fps_qp.rig.errors import ChecksumError, NoStatusError, RigLogError
from fps_qp.rig.log import LOG_NAME, RigLog
from fps_qp.rig.plot import plot_commanded_vs_measured
from fps_qp.rig.preparation import Link, approach_ramp, prepare, torque_off
from fps_qp.rig.signals import StopSignals, interruption_text
from fps_qp.rig.trajectory import check_trajectory, frame_rate_problem, read_trajectory, resample

__all__ = [
    "StopReason",
    "PlayResult",
    "play",
    "LOG_NAME",
    "PLOT_NAME",
    "TRAJECTORY_NAME",
    "approach_ramp",
    "check_rate",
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
    LOG_ERROR = "log_error"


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


def _reason_of(err: BaseException) -> StopReason:
    if isinstance(err, KeyboardInterrupt):
        return StopReason.INTERRUPTED
    if isinstance(err, ChecksumError):
        return StopReason.CHECKSUM_ERROR
    if isinstance(err, ServoError):
        return StopReason.SERVO_ERROR
    if isinstance(err, NoStatusError):
        return StopReason.NO_REPLY
    if isinstance(err, RigLogError):
        return StopReason.LOG_ERROR
    return StopReason.COMM_ERROR


def check_rate(rate_hz: float, rig: RigConfig, key: str = "rate_hz", file: str | None = None) -> float:
    """``rate_hz`` [Hz] if the player can stream at it under the rig's speed limit.

    Raises:
        ConfigError: :func:`~fps_qp.rig.trajectory.frame_rate_problem` refuses it (named
            ``key``, from ``file``).
    """
    problem = frame_rate_problem(rate_hz, rig.speed_limit)
    if problem is not None:
        raise ConfigError(key, problem, file)
    return float(rate_hz)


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
            corresponding fault; anything else propagates (after the stop: ``on_stop``
            applied, the log closed).
        clock: Monotonic clock [s].
        sleep: Sleep function [s].

    In the main thread, SIGTERM and SIGHUP stop the stream like Ctrl-C while the servos are
    being prepared or streamed (:mod:`~fps_qp.rig.signals`).

    Returns:
        The :class:`PlayResult`; faults during the stream are reported there, not raised.

    Raises:
        ConfigError: Bad rig config or rate, no port, joint count mismatch, an angle out of
            the limits or the tick range (nothing is sent).
        TrajectoryError: ``trajectory.csv`` missing or malformed, or too long to play.
        RigLogError: ``rig_log.csv`` cannot be written (nothing is sent).
        CommError: The port does not open, or a servo does not answer PING (nothing moved).
        ServoError: A servo reports an error while being prepared.
        KeyboardInterrupt: Ctrl-C, SIGTERM or SIGHUP (a
            :class:`~fps_qp.rig.signals.SignalInterrupt`) while the servos were prepared.
        In the last two cases ``on_stop`` was applied if the moving speed had been sent.
    """
    rig = rig_config if isinstance(rig_config, RigConfig) else load_rig_config(rig_config)
    if rate_hz is None:
        rate = check_rate(rig.rate_hz, rig, "rate_hz", rig.source)
    else:
        rate = check_rate(float(rate_hz), rig)
    if not (math.isfinite(settle_s) and settle_s >= 0.0):
        raise ConfigError("settle_s", f"must be >= 0, got {settle_s!r}")
    run_dir = Path(run_dir)
    trajectory = read_trajectory(run_dir / TRAJECTORY_NAME)
    check_trajectory(trajectory, rig)
    _, frames = resample(trajectory.t, trajectory.q, rate, rig.speed_limit, file=trajectory.file)

    dry_path = None if dry_run is None else Path(dry_run)
    log = RigLog(run_dir / LOG_NAME, trajectory.joint_names)   # before the first packet
    with StopSignals() as signals:
        link, driver, (ramp, ticks, commanded) = _connect(bus, dry_path, port or rig.port, rig, frames, rate,
                                                          log, signals)
        stream = _stream(driver, rig, ticks, commanded, log, link, signals, rate=rate, settle_s=settle_s,
                         on_frame=on_frame, clock=clock, sleep=sleep)
        plot_path = _plot(log, trajectory.joint_names, run_dir, stream, link.dry) if plot else None
    _record(run_dir, [p for p in (log.path, plot_path) if p is not None])
    return _result(stream, rig, link, rate, len(ticks), len(ramp), log.path, plot_path, dry_path)


def _connect(bus: Bus | None, dry_path: Path | None, device: str | None, rig: RigConfig, frames: np.ndarray,
             rate: float, log: RigLog, signals: StopSignals
             ) -> tuple[Link, Ax12Driver, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Open the link and prepare the servos (steps 3-4); on failure close both and remove the
    log, which holds no frame yet."""
    try:
        link = Link.open(bus, dry_path, device, rig)
    except BaseException:
        log.discard()
        raise
    driver = Ax12Driver(link.bus)
    try:
        return link, driver, prepare(driver, rig, frames, rate, link.where, signals)
    except BaseException:
        link.close()
        log.discard()
        raise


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
            link: Link, signals: StopSignals, *, rate: float, settle_s: float,
            on_frame: Callable[[int], None] | None, clock: Callable[[], float],
            sleep: Callable[[float], None]) -> _Stream:
    """Steps 5-6 of the module docstring: stream the frames until done or a fault, then stop.

    Whatever ends the stream (a bug in a hook included), torque goes off if ``on_stop`` says
    so, the link is closed and the log is closed with the last goal sent; a signal during
    this stop sequence is held back, and an error of the log or the dump is reported in the
    result, never raised.
    """
    stream = _Stream()
    try:
        _stream_frames(driver, rig, ticks, commanded, log, stream, signals, rate=rate, settle_s=settle_s,
                       dry=link.dry, on_frame=on_frame, clock=clock, sleep=sleep)
    except (KeyboardInterrupt, CommError, ServoError, RigLogError) as err:
        stream.stop_error = err
        stream.reason = _reason_of(err)
    finally:
        signals.stop()
        if rig.on_stop == "torque_off":
            torque_off(driver)
        late_error = link.close()
        late_error = log.finish(stream.unlogged) or late_error   # the goal went out; nothing was measured
        if late_error is not None and stream.stop_error is None:
            stream.stop_error = late_error
            stream.reason = _reason_of(late_error)
    return stream


def _stream_frames(driver: Ax12Driver, rig: RigConfig, ticks: np.ndarray, commanded: np.ndarray, log: RigLog,
                   stream: _Stream, signals: StopSignals, *, rate: float, settle_s: float, dry: bool,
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
        with signals.critical():   # a goal sent is a goal counted, then logged
            if k < n_frames:
                driver.set_goal_positions(dict(zip(rig.ids, (int(v) for v in ticks[k]))))
                stream.sent += 1
                stream.send_times.append(t_row)
            stream.unlogged = (t_row, commanded[index])
        measured = read_back(k)
        if measured is not None:
            stream.last_error = float(np.max(np.abs(measured - commanded[index])))
        with signals.critical():
            stream.unlogged, row = None, stream.unlogged
            log.row(*row, measured)
        deadline += period


def _record(run_dir: Path, written: Sequence[Path]) -> None:
    """List the log and the figure in the run folder's manifest, so that a later run there
    may remove them (a manifest that cannot be written costs only that)."""
    try:
        record_files(run_dir, [p.name for p in written])
    except OutputError:
        pass


def _plot(log: RigLog, joint_names: Sequence[str], run_dir: Path, stream: _Stream, dry: bool) -> Path | None:
    """The commanded-vs-measured figure, or None when it cannot be written."""
    title = (f"{run_dir.name}: commanded angles, dry run (nothing measured)" if dry
             else f"{run_dir.name}: commanded vs measured ({stream.reason.value})")
    t_arr, cmd_arr, meas_arr = log.arrays()
    try:
        return plot_commanded_vs_measured(t_arr, cmd_arr, meas_arr, joint_names, run_dir / PLOT_NAME, title=title)
    except OSError:
        return None  # the log is what matters; a full disk must not hide the result


def _result(stream: _Stream, rig: RigConfig, link: Link, rate: float, n_frames: int, ramp_frames: int,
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
    error = stream.stop_error
    what = interruption_text(error) if isinstance(error, KeyboardInterrupt) else str(error)
    return f"stopped after {stream.sent}/{n_frames} frames: {what}; {after}"
