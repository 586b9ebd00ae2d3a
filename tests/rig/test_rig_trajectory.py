"""trajectory.csv: reading, whole-trajectory limit checks, speed-limited resampling."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from fps_qp.errors import ConfigError
from fps_qp.rig.config import RigConfig
from fps_qp.rig.errors import TrajectoryError
from fps_qp.rig.trajectory import (MAX_FRAMES, check_trajectory, frame_rate_problem, read_trajectory, resample,
                                   stretch_times)
from fps_qp.rig.units import JointMap, TICK_RAD, ticks_per_frame


def test_read_joint_columns_between_waypoint_and_ee(
    tmp_path: Path, trajectory_writer: Callable[..., Path]
) -> None:
    t = [0.0, 0.1, 0.2]
    q = np.array([[0.0, 0.1, 0.2], [0.1, 0.2, 0.3], [0.2, 0.3, 0.4]])
    trajectory_writer(tmp_path, t, q, names=("shoulder", "elbow", "wrist"))
    trajectory = read_trajectory(tmp_path / "trajectory.csv")
    assert trajectory.joint_names == ("shoulder", "elbow", "wrist")
    assert np.allclose(trajectory.q, q) and np.allclose(trajectory.t, t)


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ("", "empty"),
        ("iteration,t,waypoint,ee_x,ee_y\n0,0,0,0,0\n", "header"),
        ("t,iteration,waypoint,q1,ee_x,ee_y\n0,0,0,0,0,0\n", "header"),
        ("iteration,t,waypoint,q1,ee_x,ee_y\n", "no data rows"),
        ("iteration,t,waypoint,q1,ee_x,ee_y\n0,0,0,abc,0,0\n", "not a number"),
        ("iteration,t,waypoint,q1,ee_x,ee_y\n0,0,0,0,0\n", "fields"),
        ("iteration,t,waypoint,q1,ee_x,ee_y\n0,0,0,nan,0,0\n", "non-finite"),
        ("iteration,t,waypoint,q1,ee_x,ee_y\n0,1,0,0,0,0\n1,0.5,0,0,0,0\n", "backwards"),
        ("iteration,t,waypoint,q1,q1,ee_x,ee_y\n0,0,0,0,0,0,0\n", "duplicate"),
    ],
)
def test_malformed_trajectories(tmp_path: Path, text: str, fragment: str) -> None:
    path = tmp_path / "trajectory.csv"
    path.write_text(text)
    with pytest.raises(TrajectoryError) as err:
        read_trajectory(path)
    assert fragment in str(err.value)


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(TrajectoryError):
        read_trajectory(tmp_path / "trajectory.csv")


def test_joint_count_must_match_ids(
    tmp_path: Path, trajectory_writer: Callable[..., Path]
) -> None:
    trajectory_writer(tmp_path, [0.0], np.zeros((1, 4)), names=("a", "b", "c", "d"))
    with pytest.raises(ConfigError) as err:
        check_trajectory(read_trajectory(tmp_path / "trajectory.csv"), RigConfig())
    assert "4 joint column" in str(err.value) and "5 servo ID" in str(err.value)


def test_out_of_limit_angle_names_joint_row_and_angle(
    tmp_path: Path, trajectory_writer: Callable[..., Path]
) -> None:
    q = np.zeros((6, 5))
    q[3, 2] = math.radians(101.0)
    q[4, 2] = math.radians(102.0)
    trajectory_writer(tmp_path, np.arange(6) * 0.1, q)
    with pytest.raises(ConfigError) as err:
        check_trajectory(read_trajectory(tmp_path / "trajectory.csv"), RigConfig())
    text = str(err.value)
    assert err.value.key == "joint_limits_deg"
    assert "'q3'" in text and "row 4" in text and "101.00 deg" in text and "1 more" in text


def test_angle_outside_ticks_is_refused(
    tmp_path: Path, trajectory_writer: Callable[..., Path]
) -> None:
    # Limits allow +-170 deg, but with a 30 deg offset 130 deg lands beyond tick 1023.
    rig = RigConfig(offsets=(math.radians(30.0),) + (0.0,) * 4,
                    joint_limits=((-math.radians(170), math.radians(170)),) * 5)
    q = np.zeros((2, 5))
    q[1, 0] = math.radians(130.0)
    trajectory_writer(tmp_path, [0.0, 1.0], q)
    with pytest.raises(ConfigError) as err:
        check_trajectory(read_trajectory(tmp_path / "trajectory.csv"), rig)
    assert "outside 0..1023" in str(err.value) and "row 2" in str(err.value)


def test_stretch_only_where_too_fast() -> None:
    t = np.array([0.0, 1.0, 1.1])
    q = np.array([[0.0], [0.5], [1.5]])  # 0.5 rad/s, then 10 rad/s
    assert np.allclose(stretch_times(t, q, 2.0), [0.0, 1.0, 1.5])


def test_resample_keeps_endpoints_and_rate() -> None:
    t = np.array([0.0, 0.1, 0.205])
    q = np.array([[0.0, 0.0], [0.1, -0.1], [0.2, 0.0]])
    times, frames = resample(t, q, 100.0, 5.0)
    assert np.allclose(frames[0], q[0]) and np.allclose(frames[-1], q[-1])
    assert np.allclose(np.diff(times)[:-1], 0.01)
    assert times[-1] == pytest.approx(0.205)


@settings(max_examples=100, deadline=None)
@given(
    st.lists(st.tuples(st.floats(0.0, 0.2), st.floats(-1.5, 1.5), st.floats(-1.5, 1.5)),
             min_size=1, max_size=30),
    st.floats(5.0, 500.0),
    st.floats(0.2, 11.0),
)
def test_resampled_frames_respect_speed_limit(rows: list[tuple[float, float, float]],
                                              rate: float, speed: float) -> None:
    assume(frame_rate_problem(rate, speed) is None)
    t = np.cumsum([r[0] for r in rows])
    q = np.array([[r[1], r[2]] for r in rows])
    times, frames = resample(t, q, rate, speed)
    steps = np.abs(np.diff(frames, axis=0))
    assert np.all(steps <= speed / rate * (1 + 1e-9) + 1e-12)
    assert np.allclose(frames[-1], q[-1]) and np.allclose(frames[0], q[0])
    assert np.all(np.diff(times) > 0)


@settings(max_examples=150, deadline=None)
@given(
    st.lists(st.tuples(st.floats(0.0, 0.2), st.floats(-1.5, 1.5), st.floats(-1.5, 1.5)),
             min_size=2, max_size=30),
    st.floats(1.0, 1000.0),
    st.floats(0.0117, 11.0),
    st.floats(-0.3, 0.3),
    st.sampled_from([-1, 1]),
)
def test_rounded_goals_respect_speed_limit(rows: list[tuple[float, float, float]], rate: float,
                                           speed: float, offset: float, sign: int) -> None:
    """The ticks actually sent, not just the angles, stay within the limit: consecutive
    goals differ by at most floor(limit / rate / tick) ticks, whatever the offset."""
    assume(frame_rate_problem(rate, speed) is None)
    t = np.cumsum([r[0] for r in rows])
    q = np.array([[r[1], r[2]] for r in rows])
    _, frames = resample(t, q, rate, speed)
    joint_map = JointMap((1, 2), (sign, 1), (offset, -offset))
    ticks = np.rint(joint_map.ticks_float(frames))
    steps = np.abs(np.diff(ticks, axis=0))
    assert np.all(steps <= ticks_per_frame(speed, rate))
    assert np.all(steps * TICK_RAD <= speed / rate)


@pytest.mark.parametrize("rate, speed", [(0.0, 5.9), (1e-300, 5.9), (0.5, 5.9), (1000.5, 5.9), (math.inf, 5.9),
                                         (math.nan, 5.9), (-50.0, 5.9), (196.0, 1.0), (50.0, 0.2), (2.3, 0.0116)])
def test_rates_that_cannot_stream_are_refused(rate: float, speed: float) -> None:
    assert frame_rate_problem(rate, speed) is not None
    with pytest.raises(ConfigError) as err:
        resample(np.array([0.0, 1.0]), np.array([[0.0], [0.1]]), rate, speed)
    assert err.value.key == "rate_hz" and "\n" not in str(err.value)


@pytest.mark.parametrize("last_t", [1e7, 1e300, 1.7e308, 7300.0])
def test_a_trajectory_too_long_to_play_is_refused_without_allocating(last_t: float) -> None:
    with pytest.raises(TrajectoryError) as err:
        resample(np.array([0.0, last_t]), np.zeros((2, 5)), 50.0, 5.9, file="run/trajectory.csv")
    text = str(err.value)
    assert text.startswith("run/trajectory.csv: ") and f"{MAX_FRAMES:,}" in text and "\n" not in text


def test_the_longest_trajectory_plays() -> None:
    times, frames = resample(np.array([0.0, (MAX_FRAMES - 2) / 50.0]), np.zeros((2, 1)), 50.0, 5.9)
    assert len(frames) == MAX_FRAMES - 1
