"""``fps-qp live``: the gizmo drives the Controller; against the virtual rig in closed loop."""

from __future__ import annotations

import time

import numpy as np
import pytest

pytest.importorskip("viser")
pytest.importorskip("trimesh")

from fps_qp.rig.config import rig_config_from_mapping
from fps_qp.rig.protocol import BROADCAST_ID, Instruction, Register, parse_packet, write_packet
from fps_qp.rig.units import ticks_per_frame
from fps_qp.rig.virtual import VirtualRig
from fps_qp.viz.live import LiveSession


@pytest.fixture
def session(cs2_config):
    live = LiveSession(cs2_config, port=0)
    yield live
    live.close()


def tip(live: LiveSession) -> np.ndarray:
    return live.controller.evaluate(live.q).state.tip


def ticks_now(live: LiveSession, ticks: int):
    """``run`` without waiting between ticks (the loop's logic, not its clock; no rig)."""
    return live.run(ticks=ticks, sleep=lambda seconds: None)


def test_scene_and_gizmo(session, viser_client) -> None:
    names = {m.get("name") for m in viser_client(session.server.get_port())}
    assert {f"/robot/link{k}" for k in range(1, 6)} <= names
    assert {f"/world/obstacles/{k}" for k in range(5)} <= names
    assert "/target" in names and "/world/goal" in names
    # The target starts on the tip: nothing moves until it is dragged.
    np.testing.assert_allclose(session.gizmo.position, tip(session), atol=1e-12)
    ticks_now(session, 5)
    np.testing.assert_allclose(session.q, session.controller.q0, atol=1e-9)


def test_a_dragged_target_is_followed(session, viser_client) -> None:
    """The gizmo moved by a client's messages (as a browser drag sends them), one step at a
    time along a line, the arm following for a few ticks after each."""
    port = session.server.get_port()
    start = tip(session)
    goal = start + np.array([-0.06, 0.08, 0.0])
    for fraction in np.linspace(0.25, 1.0, 4):
        where = start + fraction * (goal - start)
        drag = {"type": "TransformControlsUpdateMessage", "name": "/target", "wxyz": [1.0, 0.0, 0.0, 0.0],
                "position": [float(v) for v in where], "owner": ""}
        viser_client(port, send=[drag], until=lambda: np.allclose(session.gizmo.position, where, rtol=0, atol=1e-12))
        np.testing.assert_allclose(session.gizmo.position, where, atol=1e-12)
        before = session.ticks
        ticks_now(session, before + 40)
        assert session.ticks == before + 40
        assert np.linalg.norm(tip(session)[:2] - where[:2]) <= session.controller.tolerance
    assert session.panel.text(session.last_step, session.ticks).startswith(f"tick {session.ticks}")


def test_a_target_inside_an_obstacle_keeps_the_arm_clear(session) -> None:
    obstacle = session.controller.scene.obstacles[4]
    session.move_target(obstacle.center)
    ticks_now(session, 150)
    assert min(session.log.clearance) > 0.0          # the obstacle task holds the arm off
    assert np.linalg.norm(tip(session)[:2] - obstacle.center) > obstacle.radius


def test_panda_follows_in_3d(tmp_path) -> None:
    from fps_qp.config import load_config

    from .conftest import ROOT

    config = load_config(ROOT / "experiments" / "panda_spheres.yaml")
    live = LiveSession(config, port=0, tick_log=tmp_path / "t.csv", meshes=False)   # meshes: test_replay
    try:
        where = tip(live) + np.array([0.0, 0.05, -0.05])
        live.move_target(where)
        summary = ticks_now(live, 100)
        assert np.linalg.norm(tip(live) - where) <= 2 * live.controller.tolerance
        assert summary.ticks == 100 and summary.faults == 0
        rows = (tmp_path / "t.csv").read_text().splitlines()
        assert rows[0].startswith("tick,due_s,start_s,late_ms") and len(rows) == 101
    finally:
        live.close()


def test_live_against_the_virtual_rig(cs2_config) -> None:
    """Closed loop: every tick one SYNC WRITE within the speed limit's step, five READs whose
    positions are the Controller's next q; the end applies on_stop (torque off)."""
    with VirtualRig((1, 2, 3, 4, 5)) as rig:
        config = rig_config_from_mapping({"port": rig.device_path, "return_delay_us": 0, "on_stop": "torque_off",
                                          "speed_limit_rad_s": 2.0, "timeout_s": 1.0})
        live = LiveSession(cs2_config, port=0, rig=config)
        try:
            where = tip(live) + np.array([-0.04, 0.06, 0.0])
            live.move_target(where)
            summary = live.run(ticks=60)
            assert rig.drain()
            assert summary.ok and summary.ticks == 60, summary.line()
            last_reads = [parse_packet(r.packet) for r in rig.replies[-5:]]
        finally:
            live.close()
    frames = [parse_packet(p) for p in rig.received]
    syncs = [f for f in frames if f.code == Instruction.SYNC_WRITE]
    assert len(syncs) == 1 + 60                          # the first goal before torque on, then one a tick
    goals = np.array([[int.from_bytes(f.params[3 + 3 * j:5 + 3 * j], "little") for j in range(5)] for f in syncs])
    assert np.all((0 <= goals) & (goals <= 1023))
    assert np.max(np.abs(np.diff(goals, axis=0))) <= ticks_per_frame(2.0, 50.0)
    speeds = [f for f in frames if f.code == Instruction.WRITE and f.params[0] == Register.MOVING_SPEED]
    assert len(speeds) == 5 and all(int.from_bytes(f.params[1:], "little") > 0 for f in speeds)
    reads = [f for f in frames if f.code == Instruction.READ and f.params[0] == Register.PRESENT_POSITION]
    # Five READs in prepare, after the start and at the start of each later tick (a lost reply
    # would add a re-send).
    assert len(reads) >= 5 * (1 + 1 + 59)
    assert [f.servo_id for f in reads[-5:]] == [1, 2, 3, 4, 5]
    assert rig.received[-1] == write_packet(BROADCAST_ID, Register.TORQUE_ENABLE, b"\x00")
    # The loop's q is what the servos last reported (the replies to the last five READs).
    assert [r.servo_id for r in last_reads] == [1, 2, 3, 4, 5]
    measured = [int.from_bytes(r.params, "little") for r in last_reads]
    np.testing.assert_allclose(live.q, config.joint_map.to_radians(measured), atol=1e-12)
    assert np.linalg.norm(tip(live)[:2] - where[:2]) < 0.01


def test_a_goal_outside_the_rig_limits_stops_the_stream(cs2_config) -> None:
    with VirtualRig((1, 2, 3, 4, 5)) as rig:
        config = rig_config_from_mapping({"port": rig.device_path, "return_delay_us": 0, "on_stop": "torque_off",
                                          "joint_limits_deg": 10})
        live = LiveSession(cs2_config, port=0, rig=config)
        try:
            live.move_target(tip(live) + np.array([-0.15, 0.15, 0.0]))
            summary = live.run(ticks=400)
            assert rig.drain()
        finally:
            live.close()
    assert not summary.ok and "outside the joint limits" in summary.stopped
    assert summary.ticks < 400
    assert "torque off" in summary.rig
    assert rig.received[-1] == write_packet(BROADCAST_ID, Register.TORQUE_ENABLE, b"\x00")


def test_ctrl_c_ends_the_session_and_applies_on_stop(cs2_config) -> None:
    with VirtualRig((1, 2, 3, 4, 5)) as rig:
        config = rig_config_from_mapping({"port": rig.device_path, "return_delay_us": 0, "on_stop": "torque_off"})
        live = LiveSession(cs2_config, port=0, rig=config)
        calls = []

        def clock() -> float:     # Ctrl-C once, a few ticks in, wherever the loop reads the clock
            calls.append(None)
            if len(calls) == 30:
                raise KeyboardInterrupt
            return time.perf_counter()

        try:
            summary = live.run(ticks=1000, clock=clock)
            assert rig.drain()
        finally:
            live.close()
    assert summary.ok and summary.interrupted == "interrupted (Ctrl-C)" and summary.ticks < 1000
    assert "torque off" in summary.rig
    assert rig.received[-1] == write_packet(BROADCAST_ID, Register.TORQUE_ENABLE, b"\x00")


def _rig_session(cs2_config, rig):
    config = rig_config_from_mapping({"port": rig.device_path, "return_delay_us": 0, "on_stop": "torque_off"})
    return LiveSession(cs2_config, port=0, rig=config)


def test_a_viewer_that_dies_stops_the_stream_with_on_stop(cs2_config) -> None:
    """The display thread raising (viser gone) is a stop like a rig fault: the servos get
    their torque-off, and the summary says why, instead of streaming blind."""
    import threading

    with VirtualRig((1, 2, 3, 4, 5)) as rig:
        live = _rig_session(cs2_config, rig)

        def draw(frame=None):
            if threading.current_thread().name == "fps-qp-live-display":
                raise RuntimeError("viser went away")

        live.draw = draw
        try:
            live.move_target(tip(live) + np.array([-0.04, 0.06, 0.0]))
            summary = live.run(ticks=500)
            assert rig.drain()
        finally:
            live.close()
    assert not summary.ok and "the viewer failed" in summary.stopped and summary.ticks < 500
    assert "torque off" in summary.rig
    assert rig.received[-1] == write_packet(BROADCAST_ID, Register.TORQUE_ENABLE, b"\x00")


def test_an_error_in_the_loop_applies_on_stop_and_is_not_an_ordinary_end(cs2_config) -> None:
    with VirtualRig((1, 2, 3, 4, 5)) as rig:
        live = _rig_session(cs2_config, rig)
        step, calls = live.controller.step, []

        def failing(q, dt):
            calls.append(None)
            if len(calls) == 20:
                raise ValueError("boom")
            return step(q, dt)

        live.controller.step = failing
        try:
            with pytest.raises(ValueError, match="boom"):
                live.run(ticks=100)
            assert rig.drain()
        finally:
            live.close()
        assert live.rig.stop_reason.startswith("rig: stopped: boom")
    assert rig.received[-1] == write_packet(BROADCAST_ID, Register.TORQUE_ENABLE, b"\x00")


def test_exact_shapes_are_drawn_from_their_surfaces() -> None:
    """A box among the paper's shapes: drawn from the triangles the exact distances use."""
    shapes = pytest.importorskip("fps_qp.shapes")
    from fps_qp.config import load_config

    from .conftest import ROOT

    box = "{shape: box, center: [0.5, -0.3, 0.2], size: [0.1, 0.2, 0.3]}"
    sphere = "{shape: sphere, center: [0.42, 0.17, 0.40], radius: 0.05}"
    config = load_config(ROOT / "experiments" / "panda_spheres.yaml", [f"scene.obstacles=[{sphere}, {box}]"])
    live = LiveSession(config, port=0, meshes=False)
    try:
        names = set(live.server.scene._handle_from_node_name)
        assert {"/world/obstacles/0", "/world/obstacles/exact1"} <= names
        vertices = np.asarray(live.server.scene._handle_from_node_name["/world/obstacles/exact1"].vertices)
        expected = shapes.surface_triangles(live.controller.scene.obstacles[1]).reshape(-1, 3)
        np.testing.assert_allclose(vertices, expected, atol=1e-6)
        np.testing.assert_allclose(vertices.min(axis=0), [0.45, -0.4, 0.05], atol=1e-6)
    finally:
        live.close()


def test_a_pose_task_follows_the_gizmo_orientation() -> None:
    import pinocchio as pin

    from fps_qp.config import load_config

    from .conftest import ROOT

    config = load_config(ROOT / "experiments" / "panda_spheres.yaml", ["controller.task=pose"])
    live = LiveSession(config, port=0, meshes=False)
    try:
        w, x, y, z = live.gizmo.wxyz
        turned = pin.Quaternion(pin.AngleAxis(np.radians(20.0), np.array([0.0, 0.0, 1.0]))) * pin.Quaternion(w, x, y, z)
        live.move_target(live.gizmo.position, (turned.w, turned.x, turned.y, turned.z))
        ticks_now(live, 200)
        rotation = live.controller.evaluate(live.q).state.tip_rotation
        angle = np.degrees(np.linalg.norm(pin.log3(turned.toRotationMatrix() @ rotation.T)))
        assert angle <= np.degrees(live.controller.space.orientation_tolerance)
        assert live.last_step.fault is None
    finally:
        live.close()
