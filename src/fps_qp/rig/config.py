"""The rig configuration (``experiments/rig.yaml``): a frozen dataclass and its validation.

Every key is checked for type and range; an unknown key, a wrong type or a value out of
range raises :class:`~fps_qp.errors.ConfigError` naming the key and the file. Degrees are
accepted only in keys that say ``_deg`` and are converted to radians here, once. The file is
read by the experiment configs' loader (:func:`fps_qp.config.reading.read_yaml_file`: the same
numbers, caps and refusal of duplicate keys).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from fps_qp.config.reading import read_yaml_file, short_repr
from fps_qp.errors import ConfigError
from fps_qp.rig.protocol import MAX_SERVO_ID
from fps_qp.rig.units import MAX_SPEED_RAD_S, SPEED_TICK_RAD_S, JointMap, frame_rate_problem

__all__ = [
    "RigConfig",
    "OnStop",
    "AX12_BAUD_RATES",
    "DEFAULT_SPEED_LIMIT_RAD_S",
    "baud_register_value",
    "load_rig_config",
    "rig_config_from_mapping",
]

AX12_BAUD_RATES: tuple[int, ...] = (
    1_000_000, 500_000, 400_000, 250_000, 200_000, 117_647, 57_600, 9_600,
)
"""The rates of the AX-12 e-manual's baud table [bit/s], fastest first."""

DEFAULT_SPEED_LIMIT_RAD_S = 5.9
"""Default joint speed limit [rad/s]: a margin under the AX-12's no-load 0.169 s/60 deg
(6.2 rad/s at 12 V); a loaded servo or a 9-10 V supply is slower still."""

OnStop = Literal["hold", "torque_off"]
"""``"hold"`` (torque stays on, servos hold the last goal) or ``"torque_off"``."""

_BAUD_TOLERANCE = 0.03  # the e-manual allows 3 % between host and servo


def baud_register_value(baud_rate: int) -> int | None:
    """AX-12 baud register value (``2_000_000 / (value + 1)`` bit/s) for a rate, if any.

    Returns:
        The register value 1..254 whose rate is within 3 % of ``baud_rate``, else None.
    """
    if baud_rate <= 0:
        return None
    value = round(2_000_000 / baud_rate) - 1
    if not 1 <= value <= 254:
        return None
    actual = 2_000_000 / (value + 1)
    return value if abs(actual - baud_rate) / actual <= _BAUD_TOLERANCE else None


@dataclass(frozen=True)
class RigConfig:
    """Validated rig settings. Angles are in radians here, whatever the YAML said.

    Attributes:
        port: Serial device (``/dev/ttyUSB0``), or None to require ``--port``.
        baud_rate: Bus rate [bit/s]; the AX-12 default is 1 000 000.
        ids: Servo ID of each joint, base first.
        signs: +1/-1 per joint (servo turns with/against the joint).
        offsets: Servo angle at joint zero [rad], per joint.
        joint_limits: (min, max) joint angle [rad], per joint.
        speed_limit: Joint speed limit [rad/s], at least one moving-speed tick
            (:data:`~fps_qp.rig.units.SPEED_TICK_RAD_S`, 0.0116); the trajectory is stretched in time
            so that no joint exceeds it between frames, and the servos' moving speed is set
            to it.
        rate_hz: Frame rate of the goal stream [Hz].
        return_delay_us: Return delay time to write to every servo [us] (0..508, even), or
            None to leave the servos' setting alone.
        read_every: Read present positions back every N frames (>= 1).
        on_stop: ``"hold"`` or ``"torque_off"``: what the servos do when the stream ends.
        retries: Re-sends of an instruction whose status packet was lost.
        timeout_s: Serial read timeout per status packet [s].
        source: The file the config came from, if any (for error messages).
    """

    port: str | None = None
    baud_rate: int = 1_000_000
    ids: tuple[int, ...] = (1, 2, 3, 4, 5)
    signs: tuple[int, ...] = (1, 1, 1, 1, 1)
    offsets: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0)
    joint_limits: tuple[tuple[float, float], ...] = ((-math.radians(100), math.radians(100)),) * 5
    speed_limit: float = DEFAULT_SPEED_LIMIT_RAD_S
    rate_hz: float = 50.0
    return_delay_us: int | None = None
    read_every: int = 1
    on_stop: OnStop = "hold"
    retries: int = 3
    timeout_s: float = 0.05
    source: str | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        n = len(self.ids)
        for key, value in (("signs", self.signs), ("offsets_deg", self.offsets),
                           ("joint_limits_deg", self.joint_limits)):
            if len(value) != n:
                raise ConfigError(key, f"must have one entry per servo ID ({n}), got {len(value)}",
                                  self.source)
        if not (math.isfinite(self.speed_limit) and self.speed_limit >= SPEED_TICK_RAD_S):
            raise ConfigError("speed_limit_rad_s", _below_one_tick(self.speed_limit), self.source)
        if not (math.isfinite(self.rate_hz) and self.rate_hz > 0.0):
            raise ConfigError("rate_hz", f"must be > 0, got {self.rate_hz}", self.source)
        if self.read_every < 1:
            raise ConfigError("read_every", f"must be >= 1, got {self.read_every}", self.source)

    @property
    def n_joints(self) -> int:
        """Number of joints (servos) on the rig."""
        return len(self.ids)

    @property
    def joint_map(self) -> JointMap:
        """The ticks <-> radians mapping of this rig."""
        return JointMap(self.ids, self.signs, self.offsets)

    def safe_interval(self, joint: int) -> tuple[float, float]:
        """Joint angles [rad] that are both inside the limits and inside 0..1023 ticks."""
        lo, hi = self.joint_limits[joint]
        rlo, rhi = self.joint_map.representable_interval(joint)
        return (max(lo, rlo), min(hi, rhi))


_KEYS = (
    "port",
    "baud_rate",
    "ids",
    "signs",
    "offsets_deg",
    "joint_limits_deg",
    "speed_limit_rad_s",
    "rate_hz",
    "return_delay_us",
    "read_every",
    "on_stop",
    "retries",
    "timeout_s",
)


class _Checker:
    def __init__(self, file: str | None) -> None:
        self.file = file

    def fail(self, key: str, why: str) -> ConfigError:
        return ConfigError(key, why, self.file)

    def integer(self, key: str, value: Any, lo: int, hi: int) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(key, f"must be an integer, got {short_repr(value)}")
        if not lo <= value <= hi:
            raise self.fail(key, f"must be in {lo}..{hi}, got {short_repr(value)}")
        return value

    def number(self, key: str, value: Any, lo: float, hi: float, *, open_lo: bool = False) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.fail(key, f"must be a number, got {short_repr(value)}")
        x = float(value) if not isinstance(value, int) or value.bit_length() <= 1000 else math.inf
        if not math.isfinite(x):
            raise self.fail(key, f"must be finite, got {short_repr(value)}")
        if (x <= lo if open_lo else x < lo) or x > hi:
            bracket = "(" if open_lo else "["
            raise self.fail(key, f"must be in {bracket}{lo:g}, {hi:g}], got {short_repr(value)}")
        return x

    def sequence(self, key: str, value: Any, n: int | None) -> Sequence[Any]:
        if isinstance(value, (str, bytes)) or not isinstance(value, Sequence):
            raise self.fail(key, f"must be a list, got {short_repr(value)}")
        if n is not None and len(value) != n:
            raise self.fail(key, f"must have one entry per servo ID ({n}), got {len(value)}")
        return value


def rig_config_from_mapping(
    data: Mapping[str, Any] | None, file: str | Path | None = None
) -> RigConfig:
    """Validate a parsed ``rig.yaml`` and build the :class:`RigConfig`.

    Args:
        data: The YAML mapping (None or empty: all defaults).
        file: Where it came from, for error messages.

    Raises:
        ConfigError: Unknown key, wrong type or value out of range.
    """
    src = None if file is None else str(file)
    check = _Checker(src)
    if data is None:
        data = {}
    if not isinstance(data, Mapping):
        raise check.fail("", f"the rig config must be a mapping of keys, got {type(data).__name__}")
    for key in data:
        if key not in _KEYS:
            raise check.fail(key[:60] if isinstance(key, str) else short_repr(key),
                             f"unknown key; valid keys: {', '.join(_KEYS)}")
    # In the order of rig.yaml, so that the first bad key is the one reported.
    fields = {**_bus(check, data), **_joints(check, data), **_motion(check, data),
              **_servo_settings(check, data)}
    return RigConfig(**fields, source=src)


def _bus(check: _Checker, data: Mapping[str, Any]) -> dict[str, Any]:
    """``port`` and ``baud_rate`` (an AX-12 rate)."""
    port = data.get("port")
    if port is not None and (not isinstance(port, str) or not port):
        raise check.fail("port", f"must be a device path string, got {short_repr(port)}")

    baud = check.integer("baud_rate", data.get("baud_rate", 1_000_000), 1, 10_000_000)
    if baud_register_value(baud) is None:
        raise check.fail(
            "baud_rate",
            f"{baud} bit/s is not an AX-12 rate (2000000/(n+1), n = 1..254, within 3 %); "
            f"common: {', '.join(map(str, AX12_BAUD_RATES))}",
        )
    return {"port": port, "baud_rate": baud}


def _joints(check: _Checker, data: Mapping[str, Any]) -> dict[str, Any]:
    """``ids`` (their count is the joints'), then per joint ``signs``, ``offsets_deg`` [-> rad]
    and ``joint_limits_deg`` [-> rad]."""
    raw_ids = check.sequence("ids", data.get("ids", [1, 2, 3, 4, 5]), None)
    if not raw_ids:
        raise check.fail("ids", "must list at least one servo ID")
    ids = tuple(check.integer(f"ids[{i}]", v, 0, MAX_SERVO_ID) for i, v in enumerate(raw_ids))
    if len(set(ids)) != len(ids):
        raise check.fail("ids", f"IDs must be unique, got {short_repr(list(ids))}")
    n = len(ids)

    signs: tuple[int, ...] = (1,) * n
    if "signs" in data:
        raw = check.sequence("signs", data["signs"], n)
        signs = tuple(check.integer(f"signs[{i}]", v, -1, 1) for i, v in enumerate(raw))
        if 0 in signs:
            raise check.fail("signs", f"each sign must be +1 or -1, got {short_repr(list(signs))}")

    offsets: tuple[float, ...] = (0.0,) * n
    if "offsets_deg" in data:
        raw = check.sequence("offsets_deg", data["offsets_deg"], n)
        offsets = tuple(
            math.radians(check.number(f"offsets_deg[{i}]", v, -150.0, 150.0))
            for i, v in enumerate(raw)
        )

    limits = _joint_limits(check, data.get("joint_limits_deg", 100.0), n)
    return {"ids": ids, "signs": signs, "offsets": offsets, "joint_limits": limits}


def _motion(check: _Checker, data: Mapping[str, Any]) -> dict[str, Any]:
    """``speed_limit_rad_s`` [rad/s], from one moving-speed tick up, and ``rate_hz`` [Hz]."""
    speed = check.number(
        "speed_limit_rad_s", data.get("speed_limit_rad_s", DEFAULT_SPEED_LIMIT_RAD_S),
        0.0, round(MAX_SPEED_RAD_S, 3), open_lo=True,
    )
    if speed < SPEED_TICK_RAD_S:
        raise check.fail("speed_limit_rad_s", _below_one_tick(speed))
    rate = check.number("rate_hz", data.get("rate_hz", 50.0), 0.0, 1000.0, open_lo=True)
    problem = frame_rate_problem(rate, speed)   # the rule play applies to --rate too
    if problem is not None:
        raise check.fail("rate_hz", problem)
    return {"speed_limit": speed, "rate_hz": rate}


def _servo_settings(check: _Checker, data: Mapping[str, Any]) -> dict[str, Any]:
    """``return_delay_us`` [us, even], ``read_every``, ``on_stop``, ``retries``, ``timeout_s`` [s]."""
    delay = data.get("return_delay_us")
    if delay is not None:
        delay = check.integer("return_delay_us", delay, 0, 508)
        if delay % 2:
            raise check.fail("return_delay_us", f"the AX-12 counts in steps of 2 us, got {delay}")

    read_every = check.integer("read_every", data.get("read_every", 1), 1, 1_000_000)
    on_stop = data.get("on_stop", "hold")
    if on_stop not in ("hold", "torque_off"):
        raise check.fail("on_stop", f"must be 'hold' or 'torque_off', got {short_repr(on_stop)}")
    retries = check.integer("retries", data.get("retries", 3), 0, 100)
    timeout = check.number("timeout_s", data.get("timeout_s", 0.05), 0.0, 10.0, open_lo=True)
    return {"return_delay_us": delay, "read_every": read_every, "on_stop": on_stop, "retries": retries,
            "timeout_s": timeout}


def _joint_limits(check: _Checker, value: Any, n: int) -> tuple[tuple[float, float], ...]:
    """``joint_limits_deg``: a scalar L (all joints +-L), or per joint a scalar or [min, max]."""
    key = "joint_limits_deg"

    def one(k: str, v: Any) -> tuple[float, float]:
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            half = check.number(k, v, 0.0, 180.0, open_lo=True)
            return (-math.radians(half), math.radians(half))
        pair = check.sequence(k, v, None)
        if len(pair) != 2:
            raise check.fail(k, f"must be a number L (meaning +-L) or a pair [min, max], got {short_repr(v)}")
        lo = check.number(f"{k}[0]", pair[0], -180.0, 180.0)
        hi = check.number(f"{k}[1]", pair[1], -180.0, 180.0)
        if not lo < hi:
            raise check.fail(k, f"min must be below max, got [{lo:g}, {hi:g}]")
        return (math.radians(lo), math.radians(hi))

    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return (one(key, value),) * n
    raw = check.sequence(key, value, n)
    return tuple(one(f"{key}[{i}]", v) for i, v in enumerate(raw))


def _below_one_tick(speed: float) -> str:
    return (f"must be at least one moving-speed register tick ({SPEED_TICK_RAD_S:.4f} rad/s: the AX-12 cannot "
            f"be asked for less, and 0 means full speed), got {speed:g}")


def load_rig_config(path: str | Path) -> RigConfig:
    """Read and validate a rig YAML file.

    Raises:
        ConfigError: The file does not exist, is not YAML (or YAML the loader refuses: too
            large, too deep, an alias bomb, a key given twice), or a key is invalid.
    """
    return rig_config_from_mapping(read_yaml_file(path, "rig config"), path)
