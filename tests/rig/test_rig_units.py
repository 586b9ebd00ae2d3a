"""Ticks <-> radians: the one mapping, checked by round trips."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fps_qp.rig.units import (
    SPEED_TICK_RAD_S,
    TICK_RAD,
    JointMap,
    servo_angle_to_ticks,
    speed_to_ticks,
    ticks_to_servo_angle,
    ticks_to_speed,
)


def test_tick_constants() -> None:
    assert TICK_RAD == pytest.approx(math.radians(300.0 / 1023.0))
    assert servo_angle_to_ticks(0.0) == 512.0
    assert ticks_to_servo_angle(1023) == pytest.approx(math.radians(511 * 300 / 1023))
    assert ticks_to_servo_angle(0) == pytest.approx(-math.radians(512 * 300 / 1023))
    assert SPEED_TICK_RAD_S == pytest.approx(0.111 * 2 * math.pi / 60)


def test_speed_never_zero() -> None:
    assert speed_to_ticks(1e-9) == 1
    assert speed_to_ticks(1e6) == 1023
    assert speed_to_ticks(5.9) == round(5.9 / SPEED_TICK_RAD_S)
    assert ticks_to_speed(0) == ticks_to_speed(1023)
    for bad in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError):
            speed_to_ticks(bad)


maps = st.integers(1, 6).flatmap(
    lambda n: st.builds(
        JointMap,
        st.just(tuple(range(1, n + 1))),
        st.tuples(*[st.sampled_from((-1, 1))] * n),
        st.tuples(*[st.floats(-0.8, 0.8)] * n),
    )
)


@settings(max_examples=200, deadline=None)
@given(maps, st.data())
def test_ticks_to_radians_to_ticks_is_exact(joint_map: JointMap, data: st.DataObject) -> None:
    ticks = np.array(data.draw(st.lists(st.integers(0, 1023), min_size=joint_map.n_joints,
                                        max_size=joint_map.n_joints)))
    assert np.array_equal(joint_map.to_ticks(joint_map.to_radians(ticks)), ticks)


@settings(max_examples=200, deadline=None)
@given(maps, st.data())
def test_radians_round_trip_within_half_a_tick(joint_map: JointMap, data: st.DataObject) -> None:
    n = joint_map.n_joints
    q = np.array(data.draw(st.lists(st.floats(-1.7, 1.7), min_size=n, max_size=n)))
    if joint_map.out_of_range(q).any():
        with pytest.raises(ValueError):
            joint_map.to_ticks(q)
        return
    back = joint_map.to_radians(joint_map.to_ticks(q))
    assert np.all(np.abs(back - q) <= TICK_RAD / 2 + 1e-12)


def test_sign_and_offset() -> None:
    joint_map = JointMap((7, 8), (1, -1), (math.radians(30.0), 0.0))
    ticks = joint_map.to_ticks(np.array([0.0, math.radians(30.0)]))
    assert ticks[0] == 512 + round(30.0 / (300 / 1023))  # joint zero is the servo at +30 deg
    assert ticks[1] == 512 - round(30.0 / (300 / 1023))  # against the joint
    lo, hi = joint_map.representable_interval(1)
    assert lo < 0 < hi


def test_out_of_range_mask() -> None:
    joint_map = JointMap.identity([1])
    mask = joint_map.out_of_range(np.array([[math.radians(151.0)], [0.0]]))
    assert mask.tolist() == [[True], [False]]
