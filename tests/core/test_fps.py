"""The FPS scheduler changes the chosen weights as Alg. 5 says."""

from __future__ import annotations

import pytest

from fps_qp.scheduling import FpsScheduler, FpsSettings
from fps_qp.tasks import DampingTask, EndEffectorTask, ObstacleTask


def scheduler(**kw):
    tasks = [EndEffectorTask(100.0), ObstacleTask(20.0, 0.02), DampingTask(50.0)]
    return FpsScheduler(FpsSettings(**kw), tasks), tasks


def iterate(s: FpsScheduler, count: int) -> None:
    for i in range(count):
        s.on_iteration(i, 0)


def test_slow_waypoint_lowers_primary_weight_after_max_count() -> None:
    s, (primary, obstacle, damping) = scheduler(max_count=10, min_count=2, function="linear", step=0.25)
    iterate(s, 10)
    assert primary.weight == 100.0            # counter == max_count: not yet
    iterate(s, 1)
    assert primary.weight == pytest.approx(75.0)
    assert s.counter == 0                     # Alg. 5 line 7
    iterate(s, 11)
    assert primary.weight == pytest.approx(50.0)
    assert obstacle.weight == 20.0 and damping.weight == 50.0   # the others stay constant


def test_fast_waypoint_raises_the_weight_and_resets_the_counter() -> None:
    s, (primary, *_) = scheduler(max_count=10, min_count=3, function="geometric", step=2.0, scale_max=4.0)
    iterate(s, 2)
    s.on_waypoint_reached(2, 0)
    assert primary.weight == pytest.approx(200.0) and s.counter == 0
    iterate(s, 3)                              # counter == min_count: not below it
    s.on_waypoint_reached(5, 1)
    assert primary.weight == pytest.approx(200.0)
    for _ in range(5):
        s.on_waypoint_reached(5, 2)
    assert primary.weight == pytest.approx(400.0)   # capped at scale_max


def test_quadratic_steps_grow_with_consecutive_changes() -> None:
    s, (primary, *_) = scheduler(max_count=1, min_count=0, function="quadratic", step=0.01, scale_min=0.001)
    scales = []
    for _ in range(4):
        iterate(s, 2)
        scales.append(s.scale)
    steps = [1 - scales[0]] + [a - b for a, b in zip(scales, scales[1:])]
    assert steps == pytest.approx([0.01, 0.04, 0.09, 0.16])
    assert primary.weight == pytest.approx(100 * scales[-1])


def test_scale_stays_within_bounds() -> None:
    s, (primary, *_) = scheduler(max_count=1, min_count=0, function="geometric", step=3.0, scale_min=0.1)
    iterate(s, 50)
    assert s.scale == pytest.approx(0.1) and primary.weight == pytest.approx(10.0)


def test_direction_and_tasks_are_configurable() -> None:
    s, (primary, obstacle, damping) = scheduler(max_count=1, min_count=0, function="geometric", step=2.0,
                                                tasks=("obstacle", "damping"), when_slow="decrease")
    iterate(s, 2)
    assert primary.weight == 100.0 and obstacle.weight == pytest.approx(10.0) and damping.weight == pytest.approx(25.0)
    s, (primary, *_) = scheduler(max_count=1, min_count=0, function="geometric", step=2.0, when_slow="increase")
    iterate(s, 2)
    assert primary.weight == pytest.approx(200.0)


@pytest.mark.parametrize("bad", [dict(max_count=3, min_count=3), dict(function="cubic"), dict(when_slow="up"),
                                 dict(function="geometric", step=0.5), dict(scale_min=2.0)])
def test_invalid_settings_are_rejected(bad) -> None:
    with pytest.raises(ValueError):
        FpsSettings(**bad)


def test_unknown_task_name_is_rejected() -> None:
    with pytest.raises(ValueError, match="joint_limit"):
        FpsScheduler(FpsSettings(tasks=("joint_limit",)), [EndEffectorTask(1.0)])
