"""``fps-qp view``: the scene of a replayed run, its slider and plots, the recording."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("viser")
pytest.importorskip("trimesh")

from fps_qp.viz.bodies import arm_bodies
from fps_qp.viz.replay import Replay, ReplayData


@pytest.fixture
def replay(cs2_run):
    viewer = Replay(cs2_run, port=0)
    yield viewer
    viewer.close()


def node_names(server) -> set[str]:
    return set(server.scene._handle_from_node_name)


def test_the_scene_has_the_robot_each_obstacle_the_path_and_the_goal(replay) -> None:
    data = replay.data
    names = node_names(replay.server)
    assert {f"/robot/link{k}" for k in range(1, 6)} <= names
    for k in range(len(data.scene.obstacles)):
        assert {f"/world/obstacles/{k}", f"/world/obstacles/{k}/influence"} <= names
    assert {"/world/path", "/world/goal", "/trace", "/world/floor"} <= names
    # The path is the run's own, lifted into z = 0: segment k joins waypoints k and k + 1.
    segments = np.asarray(replay.handles["/world/path"].points)
    path = data.record.path_position
    np.testing.assert_allclose(segments[:, 0, :2], path[:-1], atol=1e-6)
    np.testing.assert_allclose(segments[:, 1, :2], path[1:], atol=1e-6)
    np.testing.assert_allclose(segments[:, :, 2], 0.0)
    # Obstacles to scale: a cylinder of the scene's radius at its axis.
    mesh = replay.handles["/world/obstacles/0"]
    radius = np.max(np.linalg.norm(np.asarray(mesh.vertices)[:, :2], axis=1))
    assert radius == pytest.approx(data.scene.obstacles[0].radius, rel=1e-6)
    np.testing.assert_allclose(np.asarray(mesh.position)[:2], data.scene.obstacles[0].center, atol=1e-9)


def test_a_browser_receives_the_scene_and_the_slider(replay, viser_client) -> None:
    messages = viser_client(replay.server.get_port())
    names = {m.get("name") for m in messages}
    data = replay.data
    assert {f"/robot/link{k}" for k in range(1, 6)} <= names
    assert {f"/world/obstacles/{k}" for k in range(len(data.scene.obstacles))} <= names
    assert {"/world/path", "/world/goal", "/trace"} <= names
    sliders = [m for m in messages if m["type"] == "GuiSliderMessage"]
    assert [s["props"]["label"] for s in sliders] == ["time [s]"]
    assert sliders[0]["props"]["max"] == pytest.approx(float(data.record.t[-1]))
    plots = [m["props"]["title"] for m in messages if m["type"] == "GuiUplotMessage"]
    assert plots[:3] == ["joint angles [deg]", "tip error to the goal [mm]", "min clearance [mm]"]
    assert plots[3].startswith("FPS weight scale")
    assert any(m["type"] == "GuiButtonMessage" and m["props"]["label"] == "Play" for m in messages)


def test_the_slider_puts_the_arm_at_that_time_and_marks_the_plots(replay) -> None:
    record = replay.data.record
    k = len(record.t) // 2
    replay.slider.value = float(record.t[k])
    assert replay.index == k
    # Each link's capsule spans the joint points of the run's q at that time (an independent
    # reading: the capsule's axis end points from its pose and length).
    points = replay.data.robot.state(record.q[k]).joint_points
    for link, handle in enumerate(replay.arm.handles, start=1):
        axis = _z_axis(np.asarray(handle.wxyz))
        half = np.linalg.norm(points[link] - points[link - 1]) / 2
        np.testing.assert_allclose(np.asarray(handle.position) + half * axis, points[link], atol=1e-9)
        np.testing.assert_allclose(np.asarray(handle.position) - half * axis, points[link - 1], atol=1e-9)
    # The mark of every plot is a vertical line at that time.
    for plot in replay.plots:
        t, *_, mark = plot.handle.data
        line = np.flatnonzero(mark)
        assert len(line) == 1 and t[line[0]] == pytest.approx(record.t[k])


def test_the_clearance_and_fps_scale_are_the_runs(replay) -> None:
    data = replay.data
    doc = data.record.doc
    # The smallest clearance over the sampled frames is no smaller than the run's (all frames).
    assert np.nanmin(data.clearance_m) >= doc["min_clearance_m"] - 1e-12
    # The scale in force at a frame: that of the last change at or before its iteration.
    dt = data.config.controller.dt
    for k, frame in enumerate(data.frames):
        iteration = round(data.record.t[frame] / dt)
        earlier = [scale for it, _, scale in data.record.fps_weights if it <= iteration]
        assert data.fps_scale[k] == (earlier[-1] if earlier else 1.0)


def test_play_reaches_the_end(cs2_run) -> None:
    viewer = Replay(cs2_run, port=0)
    try:
        viewer.speed.value = "4"
        viewer.slider.value = float(viewer.data.record.t[-1]) - 0.3
        viewer.play()
        assert viewer._player.is_alive()
        for _ in range(200):          # at most 10 s; no assertion on how long it takes
            if viewer.index == len(viewer.data.record.t) - 1:
                break
            viewer._closed.wait(0.05)
        assert viewer.index == len(viewer.data.record.t) - 1
        assert viewer.play_button.label == "Play"    # paused at the end
    finally:
        viewer.close()


def test_save_writes_a_recording(replay, tmp_path) -> None:
    out = replay.save(tmp_path / "run.viser", fps=10)
    blob = out.read_bytes()
    assert len(blob) > 1000
    assert replay.index == 0


def test_panda_is_drawn_from_its_meshes() -> None:
    from fps_qp.robot import Robot

    robot = Robot.from_example_robot_data("panda")
    q = np.radians([0, -45, 0, -135, 0, 90, 45])
    bodies = arm_bodies(robot, np.zeros(3), q)
    assert bodies.kind == "meshes"
    names = [b.name for b in bodies.bodies]
    assert "panda_link3_0" in names and "panda_hand_0" in names
    # A link's visual frame is its joint's: its position is the joint origin the IK uses.
    poses = dict(zip(names, bodies.poses(q)))
    points = robot.state(q).joint_points
    for k in (1, 3, 5):
        np.testing.assert_allclose(poses[f"panda_link{k + 1}_0"][0], points[k], atol=1e-9)


def test_not_a_run_folder_is_one_line(tmp_path) -> None:
    from fps_qp.errors import FpsQpError

    with pytest.raises(FpsQpError, match="no such run folder"):
        ReplayData.read(tmp_path / "missing")
    with pytest.raises(FpsQpError, match="no result.json"):
        ReplayData.read(tmp_path)


def _z_axis(wxyz: np.ndarray) -> np.ndarray:
    w, x, y, z = wxyz
    return np.array([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)])
