"""Joint trajectories for the rig: read ``trajectory.csv``, check limits, resample in time.

``trajectory.csv`` has the header ``iteration,t,waypoint,<joint columns...>,ee_x,ee_y``;
the joint columns are everything between ``waypoint`` and ``ee_x``, in radians, and ``t``
is in seconds.

Resampling runs in two steps. First time is *stretched*: each segment between two rows
lasts at least ``max_j |dq_j| / speed_limit``, so no joint moves faster than the limit.
Then the stretched, piecewise-linear trajectory is sampled at the frame rate. The goals
sent are whole ticks, so the stretch uses the largest whole number of ticks per frame
within the limit (:func:`~fps_qp.rig.units.ticks_per_frame`): within a segment every joint
moves at a constant speed that keeps each step between frames below that many ticks, and
the rounded goals of two frames never differ by more than ``speed_limit / rate`` on any
joint. A rate at which a frame could not move one tick is refused, and so is a trajectory
that would resample to more than :data:`MAX_FRAMES` frames.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fps_qp.errors import ConfigError
from fps_qp.rig.config import RigConfig
from fps_qp.rig.errors import TrajectoryError
from fps_qp.rig.units import MAX_RATE_HZ, MIN_RATE_HZ, frame_rate_problem, frame_step_limit

__all__ = ["Trajectory", "read_trajectory", "check_trajectory", "resample", "stretch_times",
           "frame_rate_problem", "MAX_FRAMES", "MIN_RATE_HZ", "MAX_RATE_HZ"]

MAX_FRAMES = 360_000
"""Most frames a trajectory may resample to (two hours at 50 Hz, six minutes at 1 kHz)."""

_LEADING = ("iteration", "t", "waypoint")
_TRAILING = ("ee_x", "ee_y")


@dataclass(frozen=True)
class Trajectory:
    """A joint trajectory as read from ``trajectory.csv``.

    Attributes:
        joint_names: Names of the joint columns, base first.
        t: Time of each row [s], shape (m,), non-decreasing.
        q: Joint angles [rad], shape (m, n).
        iteration: The ``iteration`` column, shape (m,) (for messages).
        file: The file it came from.
    """

    joint_names: tuple[str, ...]
    t: np.ndarray
    q: np.ndarray
    iteration: np.ndarray
    file: str = ""


def read_trajectory(path: str | Path) -> Trajectory:
    """Read ``trajectory.csv``.

    Raises:
        TrajectoryError: Missing file, bad header, non-numeric or non-finite values,
            no rows, or time going backwards.
    """
    path = Path(path)
    try:
        with path.open(newline="", encoding="utf-8") as fh:
            rows = list(csv.reader(fh))
    except OSError as err:
        raise TrajectoryError(path, f"cannot read: {err.strerror or err}") from err
    if not rows:
        raise TrajectoryError(path, "empty file")
    header = [h.strip() for h in rows[0]]
    if (len(header) < len(_LEADING) + len(_TRAILING) + 1
            or tuple(header[:3]) != _LEADING or tuple(header[-2:]) != _TRAILING):
        raise TrajectoryError(
            path,
            "header must be 'iteration,t,waypoint,<joint columns...>,ee_x,ee_y' with at "
            f"least one joint column, got {','.join(header)!r}",
        )
    names = tuple(header[3:-2])
    if len(set(names)) != len(names):
        raise TrajectoryError(path, f"duplicate joint column names: {', '.join(names)}")
    data = [r for r in rows[1:] if any(cell.strip() for cell in r)]
    if not data:
        raise TrajectoryError(path, "no data rows")
    values = np.empty((len(data), len(header)))
    for i, row in enumerate(data):
        if len(row) != len(header):
            raise TrajectoryError(path, f"row {i + 1}: {len(row)} fields, header has {len(header)}")
        try:
            values[i] = [float(cell) for cell in row]
        except ValueError as err:
            raise TrajectoryError(path, f"row {i + 1}: not a number ({err})") from err
    joint_values = values[:, 3:-2]
    if not np.all(np.isfinite(values[:, 1])) or not np.all(np.isfinite(joint_values)):
        bad = int(np.argmax(~np.all(np.isfinite(values[:, 1:-2]), axis=1)))
        raise TrajectoryError(path, f"row {bad + 1}: non-finite time or joint angle")
    t = values[:, 1]
    if np.any(np.diff(t) < 0.0):
        bad = int(np.argmax(np.diff(t) < 0.0))
        raise TrajectoryError(
            path, f"row {bad + 2}: time goes backwards ({t[bad]:g} -> {t[bad + 1]:g} s)"
        )
    return Trajectory(names, t.copy(), joint_values.copy(), values[:, 0].copy(), str(path))


def check_trajectory(trajectory: Trajectory, rig: RigConfig) -> None:
    """Refuse a trajectory that would send any joint outside its limits or 0..1023 ticks.

    The whole trajectory is checked before anything is sent; the first offending row is
    reported (rows count from 1, after the header).

    Raises:
        ConfigError: Joint count differs from the rig's IDs, or an angle is out of range.
    """
    n = trajectory.q.shape[1]
    if n != rig.n_joints:
        raise ConfigError(
            "ids",
            f"{trajectory.file} has {n} joint column(s) ({', '.join(trajectory.joint_names)}) "
            f"but the rig config lists {rig.n_joints} servo ID(s) {list(rig.ids)}",
            rig.source,
        )
    lo = np.array([lim[0] for lim in rig.joint_limits])
    hi = np.array([lim[1] for lim in rig.joint_limits])
    q = trajectory.q
    outside_limits = (q < lo) | (q > hi)
    outside_ticks = rig.joint_map.out_of_range(q)
    bad = outside_limits | outside_ticks
    if not bad.any():
        return
    row, joint = (int(x) for x in np.argwhere(bad)[0])
    angle = float(q[row, joint])
    name = trajectory.joint_names[joint]
    where = (
        f"joint {name!r} (servo {rig.ids[joint]}) at row {row + 1} "
        f"(iteration {trajectory.iteration[row]:g}, t = {trajectory.t[row]:g} s) is "
        f"{angle:.4f} rad ({math.degrees(angle):.2f} deg)"
    )
    others = int(bad.sum()) - 1
    more = f"; {others} more value(s) out of range" if others else ""
    if outside_limits[row, joint]:
        key = "joint_limits_deg"
        why = (f"{where}, outside the joint limits [{math.degrees(lo[joint]):g}, "
               f"{math.degrees(hi[joint]):g}] deg{more}")
    else:
        ticks = float(rig.joint_map.ticks_float(q[row])[joint])
        key = "offsets_deg"
        why = f"{where}, which maps to {ticks:.1f} ticks, outside 0..1023{more}"
    raise ConfigError(key, f"refusing to play {trajectory.file}: {why}", rig.source)


def stretch_times(t: np.ndarray, q: np.ndarray, speed_limit: float) -> np.ndarray:
    """New row times [s] so that no joint exceeds ``speed_limit`` [rad/s] on any segment.

    A segment keeps its duration when it is slow enough, and is lengthened to
    ``max_j |dq_j| / speed_limit`` otherwise. The result starts at 0.
    """
    if len(t) < 2:
        return np.zeros(len(t))
    dt = np.diff(np.asarray(t, dtype=float))
    needed = np.max(np.abs(np.diff(q, axis=0)), axis=1) / speed_limit
    return np.concatenate(([0.0], np.cumsum(np.maximum(dt, needed))))


def resample(
    t: np.ndarray, q: np.ndarray, rate_hz: float, speed_limit: float, *, file: str = "trajectory.csv"
) -> tuple[np.ndarray, np.ndarray]:
    """Frames at ``rate_hz`` [Hz] along the stretched trajectory (module docstring).

    Args:
        t: Row times [s], shape (m,), non-decreasing.
        q: Joint angles [rad], shape (m, n).
        rate_hz: Frame rate [Hz].
        speed_limit: Joint speed limit [rad/s].
        file: The trajectory's file, for messages.

    Returns:
        ``(frame_times, frames)``: times [s] from 0, shape (k,), and angles [rad],
        shape (k, n). The first frame is the first row, the last frame the last row; the
        ticks of two consecutive frames differ by at most ``ticks_per_frame`` on every joint.

    Raises:
        ConfigError: ``rate_hz`` is refused by :func:`frame_rate_problem`.
        TrajectoryError: More than :data:`MAX_FRAMES` frames (nothing is allocated).
    """
    problem = frame_rate_problem(rate_hz, speed_limit)
    if problem is not None:
        raise ConfigError("rate_hz", problem)
    q = np.asarray(q, dtype=float)
    s = stretch_times(t, q, frame_step_limit(speed_limit, rate_hz) * rate_hz)
    total = float(s[-1]) if len(s) else 0.0
    period = 1.0 / rate_hz
    count = total / period
    if not (math.isfinite(count) and count < MAX_FRAMES):
        raise TrajectoryError(file, f"it would last {total:.4g} s at the speed limit, {count:.4g} frames at "
                              f"{rate_hz:g} Hz; at most {MAX_FRAMES:,} frames can be played "
                              f"({MAX_FRAMES / rate_hz / 60:.4g} min at {rate_hz:g} Hz): split it, or check its t column")
    k = int(math.floor(count + 1e-9))
    times = np.arange(k + 1) * period
    if total - times[-1] > 1e-9:
        times = np.append(times, total)
    # Duplicate times (zero-length segments) keep the later row, which np.interp handles.
    frames = np.column_stack([np.interp(times, s, q[:, j]) for j in range(q.shape[1])])
    frames[-1] = q[-1]
    return times, frames
