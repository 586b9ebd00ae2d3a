"""AX-12 units, and the one place where joint angles become servo ticks and back.

The AX-12 position registers count ``0..1023`` ticks over 300 deg with 512 at the centre,
so one tick is ``300/1023`` deg (about 0.293 deg, 5.12 mrad). The moving-speed register
counts about 0.111 rpm per tick, and 0 does **not** mean stop: it means "as fast as the
motor can", so :func:`speed_to_ticks` never returns it.

A joint of the arm maps to its servo through a direction sign and a zero offset::

    servo_angle = sign * joint_angle + offset        # [rad], measured from the servo centre
    ticks       = 512 + servo_angle / TICK_RAD

so ``offset`` is the servo angle at which the joint reads zero.

A stream of goal frames at ``rate`` [Hz] under a joint speed limit [rad/s] may move a joint
by a whole number of ticks per frame, at most ``speed_limit / rate``:
:func:`ticks_per_frame`. The resampled trajectory keeps every step between frames strictly
below that many ticks (:func:`frame_step_limit`), so that the rounded goals never differ
by more: two angles less than ``m`` ticks apart round to ticks at most ``m`` apart.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = [
    "TICK_MIN",
    "TICK_MAX",
    "TICK_CENTRE",
    "RANGE_DEG",
    "TICK_DEG",
    "TICK_RAD",
    "SPEED_TICK_RPM",
    "SPEED_TICK_RAD_S",
    "SPEED_TICK_MAX",
    "MAX_SPEED_RAD_S",
    "servo_angle_to_ticks",
    "ticks_to_servo_angle",
    "speed_to_ticks",
    "ticks_to_speed",
    "ticks_per_frame",
    "frame_step_limit",
    "frame_rate_problem",
    "MIN_RATE_HZ",
    "MAX_RATE_HZ",
    "JointMap",
]

TICK_MIN = 0
TICK_MAX = 1023
TICK_CENTRE = 512
RANGE_DEG = 300.0
TICK_DEG = RANGE_DEG / TICK_MAX
"""One position tick [deg]."""
TICK_RAD = math.radians(TICK_DEG)
"""One position tick [rad]."""
SPEED_TICK_RPM = 0.111
"""One moving-speed tick [rpm] (AX-12 e-manual)."""
SPEED_TICK_RAD_S = SPEED_TICK_RPM * 2.0 * math.pi / 60.0
"""One moving-speed tick [rad/s]."""
SPEED_TICK_MAX = 1023
MAX_SPEED_RAD_S = SPEED_TICK_MAX * SPEED_TICK_RAD_S
"""Largest speed the moving-speed register can ask for [rad/s] (about 11.9)."""
MIN_RATE_HZ = 1.0
"""Lowest frame rate of a goal stream [Hz]: slower, the servos would cut across the path."""
MAX_RATE_HZ = 1000.0
"""Highest frame rate of a goal stream [Hz]."""


def servo_angle_to_ticks(servo_angle: float | np.ndarray) -> float | np.ndarray:
    """Servo angle from the centre [rad] to *unrounded* ticks (may lie outside 0..1023)."""
    return TICK_CENTRE + np.asarray(servo_angle, dtype=float) / TICK_RAD


def ticks_to_servo_angle(ticks: int | float | np.ndarray) -> float | np.ndarray:
    """Ticks to servo angle from the centre [rad]."""
    return (np.asarray(ticks, dtype=float) - TICK_CENTRE) * TICK_RAD


def speed_to_ticks(speed: float) -> int:
    """Speed [rad/s] to a moving-speed register value in 1..1023 (never 0, which is "full").

    Args:
        speed: Joint speed [rad/s], > 0.

    Raises:
        ValueError: ``speed`` is not a positive finite number.
    """
    if not math.isfinite(speed) or speed <= 0.0:
        raise ValueError(f"speed must be positive and finite, got {speed}")
    return int(min(SPEED_TICK_MAX, max(1, round(speed / SPEED_TICK_RAD_S))))


def ticks_to_speed(ticks: int) -> float:
    """Moving-speed register value to speed [rad/s] (0, "full speed", maps to the maximum)."""
    return (ticks if ticks > 0 else SPEED_TICK_MAX) * SPEED_TICK_RAD_S


def ticks_per_frame(speed_limit: float, rate_hz: float) -> int:
    """The whole ticks a joint may move from one goal frame to the next (module docstring).

    Args:
        speed_limit: Joint speed limit [rad/s], > 0.
        rate_hz: Frame rate [Hz], > 0.

    Returns:
        ``floor(speed_limit / rate_hz / TICK_RAD)``; 0 when a frame may not move a joint
        by even one tick.
    """
    return int(math.floor(speed_limit / rate_hz / TICK_RAD * (1.0 + 1e-12)))


def frame_rate_problem(rate_hz: float, speed_limit: float) -> str | None:
    """Why frames cannot be streamed at ``rate_hz`` [Hz] under ``speed_limit`` [rad/s], or None.

    The rate must lie in ``[MIN_RATE_HZ, MAX_RATE_HZ]`` and let a frame move a joint by at
    least one tick (:func:`ticks_per_frame`).
    """
    if not (math.isfinite(rate_hz) and MIN_RATE_HZ <= rate_hz <= MAX_RATE_HZ):
        return f"must be in [{MIN_RATE_HZ:g}, {MAX_RATE_HZ:g}] Hz, got {float(rate_hz)!r}"
    if ticks_per_frame(speed_limit, rate_hz) < 1:
        highest = math.floor(speed_limit / TICK_RAD)
        return (f"at {rate_hz:g} Hz a frame may move a joint by at most speed_limit_rad_s / rate = "
                f"{speed_limit / rate_hz * 1e3:.3g} mrad, less than one tick ({TICK_RAD * 1e3:.3f} mrad), so "
                f"no frame could move; at {speed_limit:g} rad/s the rate may be at most {highest:g} Hz")
    return None


def frame_step_limit(speed_limit: float, rate_hz: float) -> float:
    """The largest joint step [rad] between two frames that keeps the rounded goals within
    :func:`ticks_per_frame` ticks of each other: that many ticks, minus a hair for rounding.
    """
    return ticks_per_frame(speed_limit, rate_hz) * TICK_RAD * (1.0 - 1e-9)


@dataclass(frozen=True)
class JointMap:
    """Per-joint servo IDs, direction signs and zero offsets.

    Attributes:
        ids: Bus ID of the servo driving each joint, in joint order.
        signs: +1 or -1 per joint: the servo turns with (+1) or against (-1) the joint.
        offsets: Servo angle at joint zero [rad], per joint.
    """

    ids: tuple[int, ...]
    signs: tuple[int, ...]
    offsets: tuple[float, ...]

    def __post_init__(self) -> None:
        n = len(self.ids)
        if len(self.signs) != n or len(self.offsets) != n:
            raise ValueError("ids, signs and offsets must have the same length")
        if any(s not in (-1, 1) for s in self.signs):
            raise ValueError(f"signs must be +1 or -1, got {self.signs}")

    @classmethod
    def identity(cls, ids: Sequence[int]) -> JointMap:
        """Signs +1 and zero offsets for ``ids``."""
        return cls(tuple(ids), (1,) * len(ids), (0.0,) * len(ids))

    @property
    def n_joints(self) -> int:
        """Number of joints (and servos)."""
        return len(self.ids)

    def ticks_float(self, joint_angles: np.ndarray) -> np.ndarray:
        """Joint angles [rad], shape (..., n), to unrounded ticks of the same shape."""
        q = np.asarray(joint_angles, dtype=float)
        servo_angle = np.asarray(self.signs, dtype=float) * q + np.asarray(self.offsets)
        return np.asarray(servo_angle_to_ticks(servo_angle))

    def to_ticks(self, joint_angles: np.ndarray) -> np.ndarray:
        """Joint angles [rad], shape (..., n), to register ticks (int64, same shape).

        Raises:
            ValueError: An angle does not round into 0..1023; callers check trajectories
                first (:meth:`out_of_range`) so this is a last line of defence.
        """
        ticks = np.rint(self.ticks_float(joint_angles)).astype(np.int64)
        if ticks.size and (ticks.min() < TICK_MIN or ticks.max() > TICK_MAX):
            raise ValueError(f"angles map outside {TICK_MIN}..{TICK_MAX} ticks")
        return np.asarray(ticks)

    def to_radians(self, ticks: np.ndarray | Sequence[int]) -> np.ndarray:
        """Register ticks, shape (..., n), to joint angles [rad]."""
        servo_angle = np.asarray(ticks_to_servo_angle(np.asarray(ticks, dtype=float)))
        joint = (servo_angle - np.asarray(self.offsets)) * np.asarray(self.signs, dtype=float)
        return np.asarray(joint)

    def out_of_range(self, joint_angles: np.ndarray) -> np.ndarray:
        """Boolean mask, same shape: the angle does not round into 0..1023 ticks."""
        ticks = np.rint(self.ticks_float(joint_angles))
        return np.asarray((ticks < TICK_MIN) | (ticks > TICK_MAX) | ~np.isfinite(ticks))

    def representable_interval(self, joint: int) -> tuple[float, float]:
        """Joint angles [rad] of ticks 0 and 1023 for ``joint``, as (low, high)."""
        ends = self.to_radians_single(joint, (TICK_MIN, TICK_MAX))
        return (min(ends), max(ends))

    def to_radians_single(self, joint: int, ticks: Sequence[int]) -> tuple[float, ...]:
        """Ticks of one joint's servo to that joint's angles [rad]."""
        sign, offset = self.signs[joint], self.offsets[joint]
        return tuple(
            float(sign * (float(ticks_to_servo_angle(t)) - offset)) for t in ticks
        )
