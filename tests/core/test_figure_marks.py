"""What the run figures mark: the base at the robot's root, joints counted as joints, the
tip's trace over the planned path, the FPS scale's direction in words."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from fps_qp.plots import ScaleTrace, arm_figure_2d, arm_figure_3d, tip_error_figure  # noqa: E402
from fps_qp.plots.run_figures import _fps_rule, robot_root  # noqa: E402
from fps_qp.robot import Robot  # noqa: E402
from fps_qp.scheduling.fps import FpsSettings  # noqa: E402


def test_the_base_is_the_panda_root_on_the_floor_not_its_first_joint():
    try:
        robot = Robot.from_example_robot_data("panda")
    except Exception as err:   # example-robot-data not installed
        pytest.skip(f"no Panda: {err}")
    q = np.clip(np.zeros(robot.n), robot.lower, robot.upper)
    np.testing.assert_allclose(robot_root(robot, q), [0.0, 0.0, 0.0], atol=1e-12)
    first_joint = robot.state(q).joint_points[0]
    assert first_joint[2] == pytest.approx(0.333, abs=1e-6)        # the Panda's joint 1 height


def test_the_planar_root_is_the_first_joint():
    robot = Robot.planar_chain(3, 0.1)
    q = np.array([0.3, -0.2, 0.5])
    np.testing.assert_allclose(robot_root(robot, q), robot.state(q).joint_points[0], atol=1e-12)


def _lines(ax, gid: str) -> list:
    return [a for a in ax.get_children() if a.get_gid() == gid]


def test_the_tip_trace_is_drawn_over_the_path_and_both_show():
    frames = [np.array([[0, 0, 0.3], [0.2, 0, 0.4], [0.3 + 0.01 * k, 0.1, 0.4]]) for k in range(3)]
    tip = np.array([f[-1] for f in frames])
    path = tip.copy()                                   # the trace lies on the path
    fig = arm_figure_3d(frames, path=path, trajectory_tip=tip, base=[0, 0, 0])
    fig2 = arm_figure_2d([f[:, :2] for f in frames], path=path[:, :2], trajectory_tip=tip[:, :2], base=[0, 0])
    for ax in fig.axes + fig2.axes[:1]:
        (path_line,), (trace,) = _lines(ax, "path"), _lines(ax, "tip-trajectory")
        assert trace.get_zorder() > path_line.get_zorder()
        assert path_line.get_linestyle() == "--" and trace.get_linestyle() == "-"
        assert path_line.get_linewidth() > trace.get_linewidth()   # the dashes show either side
    base = _lines(fig.axes[0], "base")[0]
    np.testing.assert_allclose(np.ravel(base.get_data_3d()), [0, 0, 0])


@pytest.mark.parametrize("when_slow, words", [("decrease", "literal rule: down when slow, up when fast"),
                                              ("increase", "raise-W rule: up when slow, down when fast")])
def test_the_fps_panel_says_which_way_the_scale_moves(when_slow, words):
    rule = _fps_rule(FpsSettings(when_slow=when_slow))
    assert rule == words
    t = np.linspace(0, 1, 50)
    fig = tip_error_figure(t, 0.1 * (1 - t) + 1e-3, fps=ScaleTrace(np.array([0.2, 0.5]), np.array([1.5, 2.25]),
                                                                   (0.05, 20.0), "note", rule))
    legend = fig.axes[1].get_legend()
    assert [text.get_text() for text in legend.get_texts()] == [f"FPS scale ({words})"]
