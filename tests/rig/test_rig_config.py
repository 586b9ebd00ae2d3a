"""rig.yaml validation: every key, every way of getting it wrong."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pytest

from fps_qp.errors import ConfigError
from fps_qp.rig.config import (
    DEFAULT_SPEED_LIMIT_RAD_S,
    RigConfig,
    baud_register_value,
    load_rig_config,
    rig_config_from_mapping,
)

REPO = Path(__file__).resolve().parents[2]


def test_defaults() -> None:
    rig = rig_config_from_mapping({})
    assert rig == RigConfig()
    assert rig.baud_rate == 1_000_000 and rig.ids == (1, 2, 3, 4, 5)
    assert rig.joint_limits[0] == pytest.approx((-math.radians(100), math.radians(100)))
    assert rig.speed_limit == DEFAULT_SPEED_LIMIT_RAD_S
    assert rig.rate_hz == 50 and rig.read_every == 1 and rig.retries == 3
    assert rig.timeout_s == 0.05 and rig.on_stop == "hold" and rig.port is None


def test_experiments_rig_yaml_is_valid() -> None:
    rig = load_rig_config(REPO / "experiments" / "rig.yaml")
    assert rig.n_joints == 5
    assert rig.source is not None and rig.source.endswith("rig.yaml")


def test_full_config(tmp_path: Path) -> None:
    path = tmp_path / "rig.yaml"
    path.write_text(
        "port: /dev/ttyUSB0\nbaud_rate: 200000\nids: [11, 12, 13]\nsigns: [1, -1, 1]\n"
        "offsets_deg: [0, 5.5, -10]\njoint_limits_deg: [90, [-45, 60], 100]\n"
        "speed_limit_rad_s: 2\nrate_hz: 100\nreturn_delay_us: 20\nread_every: 2\n"
        "on_stop: torque_off\nretries: 1\ntimeout_s: 0.1\n"
    )
    rig = load_rig_config(path)
    assert rig.ids == (11, 12, 13) and rig.signs == (1, -1, 1)
    assert rig.offsets[1] == pytest.approx(math.radians(5.5))
    assert rig.joint_limits[1] == pytest.approx((math.radians(-45), math.radians(60)))
    assert rig.joint_limits[0] == pytest.approx((-math.radians(90), math.radians(90)))
    assert rig.on_stop == "torque_off" and rig.return_delay_us == 20


@pytest.mark.parametrize(
    ("data", "key"),
    [
        ({"bogus": 1}, "bogus"),
        ({"port": 5}, "port"),
        ({"baud_rate": "fast"}, "baud_rate"),
        ({"baud_rate": 115200.0}, "baud_rate"),
        ({"baud_rate": 300000}, "baud_rate"),  # not 2 Mbit/(n+1)
        ({"baud_rate": True}, "baud_rate"),
        ({"ids": []}, "ids"),
        ({"ids": [1, 1]}, "ids"),
        ({"ids": [1, 254]}, "ids[1]"),
        ({"ids": "1 2 3"}, "ids"),
        ({"signs": [1, 1, 1]}, "signs"),
        ({"signs": [1, 1, 0, 1, 1]}, "signs"),
        ({"signs": [1, 1, 2, 1, 1]}, "signs[2]"),
        ({"offsets_deg": [0, 0, 0, 0, 200]}, "offsets_deg[4]"),
        ({"offsets_deg": [0, 0, "x", 0, 0]}, "offsets_deg[2]"),
        ({"joint_limits_deg": -5}, "joint_limits_deg"),
        ({"joint_limits_deg": [10, 10]}, "joint_limits_deg"),
        ({"joint_limits_deg": [10, 10, [5, -5], 10, 10]}, "joint_limits_deg[2]"),
        ({"joint_limits_deg": [10, 10, [1, 2, 3], 10, 10]}, "joint_limits_deg[2]"),
        ({"speed_limit_rad_s": 0}, "speed_limit_rad_s"),
        ({"speed_limit_rad_s": -1}, "speed_limit_rad_s"),
        ({"speed_limit_rad_s": 50}, "speed_limit_rad_s"),
        ({"speed_limit_rad_s": float("nan")}, "speed_limit_rad_s"),
        ({"rate_hz": 0}, "rate_hz"),
        ({"return_delay_us": 3}, "return_delay_us"),
        ({"return_delay_us": 1000}, "return_delay_us"),
        ({"read_every": 0}, "read_every"),
        ({"read_every": 1.5}, "read_every"),
        ({"on_stop": "relax"}, "on_stop"),
        ({"retries": -1}, "retries"),
        ({"timeout_s": 0}, "timeout_s"),
    ],
)
def test_invalid_values_name_the_key(data: dict[str, Any], key: str) -> None:
    with pytest.raises(ConfigError) as err:
        rig_config_from_mapping(data, "rig.yaml")
    assert err.value.key == key
    assert err.value.file == "rig.yaml"
    assert key in str(err.value)


def test_not_a_mapping(tmp_path: Path) -> None:
    path = tmp_path / "rig.yaml"
    path.write_text("- 1\n- 2\n")
    with pytest.raises(ConfigError) as err:
        load_rig_config(path)
    assert str(path) in str(err.value)


def test_missing_and_broken_files(tmp_path: Path) -> None:
    with pytest.raises(ConfigError):
        load_rig_config(tmp_path / "nope.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("ids: [1, 2\n")
    with pytest.raises(ConfigError):
        load_rig_config(bad)


def test_empty_file_is_all_defaults(tmp_path: Path) -> None:
    path = tmp_path / "rig.yaml"
    path.write_text("# nothing\n")
    assert load_rig_config(path) == RigConfig()


def test_direct_construction_is_checked() -> None:
    with pytest.raises(ConfigError):
        RigConfig(ids=(1, 2))
    with pytest.raises(ConfigError):
        RigConfig(speed_limit=0.0)


@pytest.mark.parametrize(("rate", "value"), [(1_000_000, 1), (500_000, 3), (400_000, 4),
                                            (250_000, 7), (200_000, 9), (117_647, 16),
                                            (57_600, 34), (9_600, 207)])
def test_baud_table(rate: int, value: int) -> None:
    assert baud_register_value(rate) == value
