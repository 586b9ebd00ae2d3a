"""Issue 13, weak spots: one YAML loader for rig.yaml and configs, ``weights.task_axes`` >= 0,
a rig speed limit of at least one register tick, ``fps_qp.run`` on a dict.

(Duplicate keys and absurd sizes are in ``test_loader_caps.py``.)
"""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import fps_qp
from fps_qp.config import load_config, yaml_load
from fps_qp.errors import ConfigError
from fps_qp.rig.config import RigConfig, load_rig_config
from fps_qp.rig.units import SPEED_TICK_RAD_S

from .helpers import CS2, assert_one_line_error, cli, write_config


@pytest.mark.parametrize("text, value", [("5e-2", 0.05), ("1e0", 1.0), ("2.5E-1", 0.25), ("+1e-1", 0.1), ("3", 3.0)])
def test_rig_yaml_reads_numbers_as_the_configs_do(tmp_path, text, value) -> None:
    rig = write_config(tmp_path, f"speed_limit_rad_s: {text}\ntimeout_s: {text}\nrate_hz: 1\n", name="rig.yaml")
    config = load_rig_config(rig)
    assert config.speed_limit == value and config.timeout_s == value
    assert yaml_load(f"x: {text}")["x"] == value
    assert load_config(CS2, [f"controller.gain={text}"]).controller.gain == value


@settings(max_examples=30, deadline=None)
@given(axes=st.lists(st.floats(-1e6, 1e6, allow_nan=False), min_size=2, max_size=2).filter(lambda a: min(a) < 0))
def test_negative_task_axis_factors_are_refused(axes) -> None:
    with pytest.raises(ConfigError) as info:
        load_config(CS2, [f"weights.task_axes=[{axes[0]!r}, {axes[1]!r}]"])
    bad = next(i for i, a in enumerate(axes) if a < 0)
    assert info.value.key == f"weights.task_axes[{bad}]" and "must be >= 0" in info.value.why


def test_zero_task_axis_factors_are_allowed() -> None:
    assert load_config(CS2, ["weights.task_axes=[1, 0]"]).weights.task_axes == (1.0, 0.0)


@pytest.mark.parametrize("speed", ["1e-9", "1e-300", "0.0116", "0.005", "5e-324"])
def test_a_speed_limit_below_one_register_tick_is_refused(tmp_path, speed) -> None:
    rig = write_config(tmp_path, f"speed_limit_rad_s: {speed}\n", name="rig.yaml")
    code, out, err = cli(["play", str(tmp_path / "no-run"), "--rig", str(rig), "--dry-run", str(tmp_path / "x.hex")])
    assert_one_line_error(code, err, f"{rig}: speed_limit_rad_s: must be at least one moving-speed register tick")
    assert not (tmp_path / "x.hex").exists()


@settings(max_examples=30, deadline=None)
@given(st.floats(0.0, SPEED_TICK_RAD_S, exclude_max=True, exclude_min=True))
def test_no_speed_limit_below_the_tick_gets_through_in_code_either(speed) -> None:
    with pytest.raises(ConfigError, match="speed_limit_rad_s: must be at least one"):
        RigConfig(speed_limit=speed)


def test_one_tick_and_above_is_accepted() -> None:
    assert RigConfig(speed_limit=SPEED_TICK_RAD_S).speed_limit == SPEED_TICK_RAD_S


def test_run_on_a_dict_says_to_call_config_from_dict() -> None:
    with pytest.raises(TypeError, match="config_from_dict"):
        fps_qp.run({"robot": {"planar_chain": {}}})
