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

import csv
import enum
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

import numpy as np

from fps_qp.errors import CommError, ConfigError, ServoError
from fps_qp.rig.bus import Bus, HexDumpBus, SerialBus
from fps_qp.rig.config import RigConfig, load_rig_config
from fps_qp.rig.driver import Ax12Driver
from fps_qp.rig.errors import ChecksumError, NoStatusError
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
LOG_NAME = "rig_log.csv"
PLOT_NAME = "rig_commanded_vs_measured.png"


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


class _Log:
    """``rig_log.csv`` rows as they happen, plus arrays for the plot."""

    def __init__(self, path: Path, names: Sequence[str]) -> None:
        self.path = path
        self.n = len(names)
        self._fh: IO[str] = path.open("w", newline="", encoding="utf-8")
        self._writer = csv.writer(self._fh)
        header = ["t"]
        for name in names:
            header += [f"cmd_{name}", f"meas_{name}"]
        self._writer.writerow(header)
        self.t: list[float] = []
        self.cmd: list[np.ndarray] = []
        self.meas: list[np.ndarray] = []

    def row(self, t: float, cmd: np.ndarray, meas: np.ndarray | None) -> None:
        cells = [f"{t:.6f}"]
        for j in range(self.n):
            cells.append(f"{cmd[j]:.6f}")
            cells.append("" if meas is None else f"{meas[j]:.6f}")
        self._writer.writerow(cells)
        self.t.append(t)
        self.cmd.append(np.array(cmd, dtype=float))
        self.meas.append(np.full(self.n, np.nan) if meas is None else np.array(meas, dtype=float))

    def close(self) -> None:
        self._fh.flush()
        self._fh.close()

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if not self.t:
            empty = np.zeros((0, self.n))
            return np.zeros(0), empty, empty.copy()
        return np.array(self.t), np.vstack(self.cmd), np.vstack(self.meas)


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
    joint_map = rig.joint_map

    dry_path = None if dry_run is None else Path(dry_run)
    device = port or rig.port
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
            bus = SerialBus.open(device, rig.baud_rate, timeout_s=rig.timeout_s,
                                 retries=rig.retries)
    where = "dry run" if isinstance(bus, HexDumpBus) else str(device or getattr(bus, "name", "bus"))
    driver = Ax12Driver(bus)
    torque_sent = False
    try:
        # --- preparation: nothing moves until torque is enabled -------------------------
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
        torque_sent = True
        for servo_id in rig.ids:
            driver.set_torque(servo_id, True)
    except BaseException:
        if torque_sent and rig.on_stop == "torque_off":
            _torque_off(driver)
        if own_bus:
            bus.close()
        if dump is not None:
            dump.close()
        raise

    log = _Log(run_dir / LOG_NAME, trajectory.joint_names)
    n_frames = len(ticks)
    dry = isinstance(bus, HexDumpBus)
    period = 1.0 / rate
    settle_frames = math.ceil(settle_s * rate - 1e-9)
    sent = 0
    late = 0
    send_times: list[float] = []
    stop_error: BaseException | None = None
    reason = StopReason.COMPLETED
    last_error: float | None = None

    def read_back(row: int) -> np.ndarray | None:
        if row % rig.read_every:
            return None
        values = [driver.read_present_position(servo_id) for servo_id in rig.ids]
        if any(v is None for v in values):
            return None
        return joint_map.to_radians(np.array(values, dtype=float))

    start_time = clock()
    deadline = start_time
    unlogged: tuple[float, np.ndarray] | None = None  # a frame sent but not yet logged
    try:
        for k in range(n_frames + settle_frames):
            if on_frame is not None:
                on_frame(k)
            if not dry:
                now = clock()
                if now < deadline:
                    sleep(deadline - now)
                elif now - deadline > period:
                    late += 1
                    deadline = now
            t_row = (clock() - start_time) if not dry else k * period
            index = min(k, n_frames - 1)
            if k < n_frames:
                driver.set_goal_positions(dict(zip(rig.ids, (int(v) for v in ticks[k]))))
                sent += 1
                send_times.append(t_row)
            unlogged = (t_row, commanded[index])
            measured = read_back(k)
            if measured is not None:
                last_error = float(np.max(np.abs(measured - commanded[index])))
            log.row(t_row, commanded[index], measured)
            unlogged = None
            deadline += period
    except (KeyboardInterrupt, CommError, ServoError) as err:
        stop_error = err
        reason = _reason_of(err)
    finally:
        if unlogged is not None:
            log.row(unlogged[0], unlogged[1], None)  # the goal went out; nothing was measured
        if rig.on_stop == "torque_off":
            _torque_off(driver)
        if own_bus:
            bus.close()
        if dump is not None:
            dump.close()
        log.close()

    plot_path: Path | None = None
    if plot:
        t_arr, cmd_arr, meas_arr = log.arrays()
        try:
            plot_path = plot_commanded_vs_measured(
                t_arr, cmd_arr, meas_arr, trajectory.joint_names, run_dir / PLOT_NAME,
                title=(f"{run_dir.name}: commanded angles, dry run (nothing measured)" if dry_run is not None
                       else f"{run_dir.name}: commanded vs measured ({reason.value})"),
            )
        except OSError:
            plot_path = None  # the log is what matters; a full disk must not hide the result

    duration = send_times[-1] - send_times[0] if len(send_times) > 1 else 0.0
    achieved = rate if dry else ((len(send_times) - 1) / duration if duration > 0 else 0.0)
    after = "torque off" if rig.on_stop == "torque_off" else "servos holding"
    if stop_error is None and isinstance(bus, HexDumpBus):
        message = (f"dry run: {sent}/{n_frames} frames ({(n_frames - 1) * period:.2f} s at "
                   f"{rate:g} Hz), {len(bus.packets)} packets")
    elif stop_error is None:
        message = (f"played {sent}/{n_frames} frames in {duration:.2f} s "
                   f"({achieved:.1f} frames/s); {after}")
    else:
        what = "interrupted (Ctrl-C)" if reason is StopReason.INTERRUPTED else str(stop_error)
        message = f"stopped after {sent}/{n_frames} frames: {what}; {after}"
    return PlayResult(
        reason=reason,
        message=message,
        frames_planned=n_frames,
        frames_sent=sent,
        duration_s=duration,
        achieved_rate_hz=achieved,
        late_frames=late,
        ramp_frames=len(ramp),
        final_error_rad=last_error,
        log_path=log.path,
        plot_path=plot_path,
        dry_run_path=dry_path,
        error=stop_error,
    )


def _torque_off(driver: Ax12Driver) -> None:
    """Broadcast torque off; a failing port must not hide the original fault."""
    try:
        driver.set_torque(BROADCAST_ID, False)
    except CommError:
        pass
