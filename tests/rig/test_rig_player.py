"""The player against the virtual rig: following, faults, limits, dry run, Ctrl-C."""

from __future__ import annotations

import csv
import dataclasses
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from fps_qp.errors import CommError, ConfigError, ServoError
from fps_qp.rig.config import RigConfig
from fps_qp.rig.errors import PortError
from fps_qp.rig.player import LOG_NAME, PLOT_NAME, StopReason, play
from fps_qp.rig.protocol import (
    BROADCAST_ID,
    Instruction,
    Register,
    from_hex,
    parse_packet,
    write_packet,
)
from fps_qp.rig.units import TICK_RAD, ticks_per_frame
from fps_qp.rig.virtual import VirtualRig

TORQUE_OFF = write_packet(BROADCAST_ID, Register.TORQUE_ENABLE, b"\x00")
# Preparation: 5 PING, 5 return delay, 5 READ, 5 moving speed, 1 SYNC WRITE, 5 torque on.
PREP_PACKETS = 26


def read_log(run_dir: Path) -> tuple[list[str], list[dict[str, str]]]:
    with (run_dir / LOG_NAME).open(newline="") as fh:
        reader = csv.DictReader(fh)
        rows = list(reader)
        return list(reader.fieldnames or []), rows


def instructions(packets: list[bytes]) -> list[int]:
    return [parse_packet(p).code for p in packets]


def test_plays_and_measured_follows_commanded(run_dir: Path, fast_rig: RigConfig,
                                              virtual_rig: VirtualRig) -> None:
    result = play(run_dir, fast_rig, port=virtual_rig.device_path)
    assert virtual_rig.drain()
    assert result.completed, result.message
    assert result.frames_sent == result.frames_planned > 40
    assert result.ramp_frames == 0
    header, rows = read_log(run_dir)
    assert header == ["t"] + [f"{k}_q{j}" for j in range(1, 6) for k in ("cmd", "meas")]
    assert len(rows) == result.frames_planned + math.ceil(0.2 * fast_rig.rate_hz)
    last = rows[-1]
    for j in range(1, 6):
        assert abs(float(last[f"meas_q{j}"]) - float(last[f"cmd_q{j}"])) <= 2 * TICK_RAD
    # Along the way the servos lag by at most about one frame of motion.
    lag = max(abs(float(r[f"meas_q{j}"]) - float(r[f"cmd_q{j}"]))
              for r in rows for j in range(1, 6))
    assert lag <= fast_rig.speed_limit / fast_rig.rate_hz + 3 * TICK_RAD
    assert result.final_error_rad is not None and result.final_error_rad <= 2 * TICK_RAD
    png = run_dir / PLOT_NAME
    assert result.plot_path == png and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # The stream: one SYNC WRITE and five READs per frame, nothing else.
    stream = virtual_rig.received[PREP_PACKETS:]
    assert instructions(stream[:6]) == [Instruction.SYNC_WRITE] + [Instruction.READ] * 5
    speed = [parse_packet(p) for p in virtual_rig.received
             if parse_packet(p).code == Instruction.WRITE and parse_packet(p).params[0] == 32]
    assert len(speed) == 5 and all(int.from_bytes(f.params[1:], "little") > 0 for f in speed)


def test_ramp_from_where_the_servos_stand(run_dir: Path, fast_rig: RigConfig,
                                          make_rig: Callable[..., VirtualRig]) -> None:
    rig = make_rig(initial_ticks={1: 300, 2: 700})  # ~62 deg off: a ramp at the speed limit
    result = play(run_dir, fast_rig, port=rig.device_path, plot=False)
    assert rig.drain()
    assert result.completed, result.message
    # 5.9 rad/s at 200 Hz allows 5.76 ticks a frame: whole ticks, so 5 (ticks_per_frame).
    per_frame = ticks_per_frame(fast_rig.speed_limit, fast_rig.rate_hz)
    assert per_frame == 5
    assert result.ramp_frames == math.ceil(212 / per_frame)
    _, rows = read_log(run_dir)
    first = [float(rows[0][f"cmd_q{j}"]) for j in (1, 2)]
    assert first == pytest.approx([-212 * TICK_RAD, 188 * TICK_RAD], abs=1e-6)
    steps = np.abs(np.diff([[float(r[f"cmd_q{j}"]) for j in range(1, 6)] for r in rows], axis=0))
    assert steps.max() <= fast_rig.speed_limit / fast_rig.rate_hz + 1e-6   # the log's 6 decimals


def test_speed_limit_stretches_time(tmp_path: Path, fast_rig: RigConfig,
                                    trajectory_writer: Callable[..., Path],
                                    virtual_rig: VirtualRig) -> None:
    # 0.5 rad in 10 ms is 50 rad/s. At 5 rad/s and 200 Hz a frame may move 4.89 ticks,
    # so 4 whole ticks: 0.5 rad = 97.7 ticks take 25 frames (24.4 rounded up), plus the first.
    q = np.zeros((2, 5))
    q[1, 4] = 0.5
    run = trajectory_writer(tmp_path / "fast", [0.0, 0.01], q)
    rig = dataclasses.replace(fast_rig, speed_limit=5.0)
    result = play(run, rig, port=virtual_rig.device_path, plot=False, settle_s=0.0)
    assert virtual_rig.drain()
    assert result.completed and result.frames_planned == 26
    _, rows = read_log(run)
    steps = np.abs(np.diff([float(r["cmd_q5"]) for r in rows]))
    assert steps.max() <= 5.0 / 200.0 and steps.max() == pytest.approx(4 * TICK_RAD, abs=1e-6)


def test_read_every(run_dir: Path, fast_rig: RigConfig, virtual_rig: VirtualRig) -> None:
    rig = dataclasses.replace(fast_rig, read_every=4)
    result = play(run_dir, rig, port=virtual_rig.device_path, plot=False, settle_s=0.0)
    assert virtual_rig.drain()
    assert result.completed
    _, rows = read_log(run_dir)
    read_rows = [i for i, r in enumerate(rows) if r["meas_q1"] != ""]
    assert read_rows == list(range(0, len(rows), 4))
    reads = instructions(virtual_rig.received[PREP_PACKETS:]).count(Instruction.READ)
    assert reads == 5 * len(read_rows)


def test_out_of_limit_refused_before_first_packet(tmp_path: Path, fast_rig: RigConfig,
                                                  trajectory_writer: Callable[..., Path],
                                                  virtual_rig: VirtualRig) -> None:
    q = np.zeros((30, 5))
    q[-1, 1] = math.radians(-100.5)  # only the very last row is bad
    run = trajectory_writer(tmp_path / "bad", np.arange(30) * 0.01, q)
    with pytest.raises(ConfigError) as err:
        play(run, fast_rig, port=virtual_rig.device_path)
    assert virtual_rig.drain()
    text = str(err.value)
    assert "'q2'" in text and "row 30" in text and "-100.50 deg" in text
    assert virtual_rig.received == []
    assert not (run / LOG_NAME).exists()


def test_joint_count_mismatch(tmp_path: Path, fast_rig: RigConfig,
                              trajectory_writer: Callable[..., Path],
                              virtual_rig: VirtualRig) -> None:
    run = trajectory_writer(tmp_path / "three", [0.0], np.zeros((1, 3)), names=("a", "b", "c"))
    with pytest.raises(ConfigError) as err:
        play(run, fast_rig, port=virtual_rig.device_path)
    assert virtual_rig.drain()
    assert err.value.key == "ids"
    assert virtual_rig.received == []


def test_missing_servo_is_a_comm_error_before_anything_moves(
        run_dir: Path, fast_rig: RigConfig, make_rig: Callable[..., VirtualRig]) -> None:
    rig = make_rig(missing_ids=[4])
    with pytest.raises(CommError) as err:
        play(run_dir, fast_rig, port=rig.device_path)
    assert rig.drain()
    assert "servo(s) 4 do not answer" in str(err.value)
    codes = instructions(rig.received)
    assert set(codes) == {Instruction.PING}  # nothing but PINGs was ever sent
    assert sum(parse_packet(p).servo_id == 4 for p in rig.received) == 1 + fast_rig.retries
    assert not (run_dir / LOG_NAME).exists()


def _assert_nothing_after_fault(rig: VirtualRig, kind: str) -> None:
    received = rig.replies
    faulty = [r for r in received if (r.corrupted if kind == "corrupt" else r.packet[4] & 0x20)]
    assert faulty, "the fault never fired"
    assert faulty[0].request_index == len(rig.received) - 1, "packets were sent after the fault"


@pytest.mark.parametrize("after", [PREP_PACKETS + 6 * 5 + 3, PREP_PACKETS + 6 * 12])
def test_corrupted_reply_stops_at_once(run_dir: Path, fast_rig: RigConfig,
                                       make_rig: Callable[..., VirtualRig], after: int) -> None:
    rig = make_rig(corrupt_after=after)
    result = play(run_dir, fast_rig, port=rig.device_path, plot=False)
    assert rig.drain()
    assert result.reason is StopReason.CHECKSUM_ERROR
    assert "bad checksum" in result.message and "servos holding" in result.message
    _assert_nothing_after_fault(rig, "corrupt")
    _, rows = read_log(run_dir)
    assert len(rows) == result.frames_sent  # the interrupted frame: commanded, no measured
    assert rows[-1]["meas_q1"] == "" and rows[-1]["cmd_q1"] != "" and rows[-2]["meas_q1"] != ""


def test_overload_stops_at_once(run_dir: Path, fast_rig: RigConfig,
                                make_rig: Callable[..., VirtualRig]) -> None:
    rig = make_rig(overload_after=PREP_PACKETS + 6 * 8 + 2, overload_id=3)
    result = play(run_dir, fast_rig, port=rig.device_path, plot=False)
    assert rig.drain()
    assert result.reason is StopReason.SERVO_ERROR
    assert "servo 3" in result.message and "overload" in result.message
    _assert_nothing_after_fault(rig, "overload")
    assert 0 < result.frames_sent < result.frames_planned


def test_fault_during_preparation_raises(run_dir: Path, fast_rig: RigConfig,
                                         make_rig: Callable[..., VirtualRig]) -> None:
    rig = make_rig(overload_after=0)  # already overloaded at the first PING
    with pytest.raises(ServoError) as err:
        play(run_dir, fast_rig, port=rig.device_path)
    assert rig.drain()
    assert "overload" in str(err.value)
    assert len(rig.received) == 1


def test_lost_status_is_retried_then_stops(run_dir: Path, fast_rig: RigConfig,
                                           make_rig: Callable[..., VirtualRig]) -> None:
    after = PREP_PACKETS + 6 * 4 + 2  # a READ in the fifth frame
    rig = make_rig(drop_after=after, drop_count=fast_rig.retries + 1)
    result = play(run_dir, fast_rig, port=rig.device_path, plot=False)
    assert rig.drain()
    assert result.reason is StopReason.NO_REPLY
    received = rig.received
    assert received[after:] == [received[after]] * (fast_rig.retries + 1)


def test_lost_status_within_retries_is_harmless(run_dir: Path, fast_rig: RigConfig,
                                                make_rig: Callable[..., VirtualRig]) -> None:
    after = PREP_PACKETS + 6 * 4 + 2
    rig = make_rig(drop_after=after, drop_count=fast_rig.retries)
    result = play(run_dir, fast_rig, port=rig.device_path, plot=False)
    assert rig.drain()
    assert result.completed, result.message


def test_torque_off_on_stop(run_dir: Path, fast_rig: RigConfig,
                            make_rig: Callable[..., VirtualRig]) -> None:
    rig = make_rig(corrupt_after=PREP_PACKETS + 20)
    config = dataclasses.replace(fast_rig, on_stop="torque_off")
    result = play(run_dir, config, port=rig.device_path, plot=False)
    assert rig.drain()
    assert result.reason is StopReason.CHECKSUM_ERROR and "torque off" in result.message
    received = rig.received
    corrupted = next(r for r in rig.replies if r.corrupted)
    assert received[corrupted.request_index + 1:] == [TORQUE_OFF]  # the only packet after
    assert all(rig.register(i, Register.TORQUE_ENABLE) == 0 for i in range(1, 6))


def test_ctrl_c_flushes_the_log(run_dir: Path, fast_rig: RigConfig,
                                virtual_rig: VirtualRig) -> None:
    sent_before: list[int] = []

    def interrupt(frame: int) -> None:
        if frame == 10:
            sent_before.append(len(virtual_rig.received))
            raise KeyboardInterrupt

    result = play(run_dir, fast_rig, port=virtual_rig.device_path, on_frame=interrupt)
    assert virtual_rig.drain()
    assert result.reason is StopReason.INTERRUPTED and "Ctrl-C" in result.message
    assert result.frames_sent == 10
    _, rows = read_log(run_dir)
    assert len(rows) == 10 and all(r["meas_q5"] for r in rows)
    assert len(virtual_rig.received) == sent_before[0]  # nothing sent after Ctrl-C
    assert (run_dir / PLOT_NAME).exists()


def test_dry_run_equals_what_the_rig_receives(run_dir: Path, fast_rig: RigConfig,
                                              tmp_path: Path, virtual_rig: VirtualRig) -> None:
    dump = tmp_path / "packets.txt"
    dry = play(run_dir, fast_rig, dry_run=dump, plot=False)
    assert dry.completed and dry.dry_run_path == dump
    lines = dump.read_text().splitlines()
    assert lines[0] == "FF FF 01 02 01 FB"
    _, rows = read_log(run_dir)
    assert all(r["meas_q1"] == "" for r in rows)  # nothing is read back in a dry run
    real = play(run_dir, fast_rig, port=virtual_rig.device_path, plot=False)
    assert virtual_rig.drain(packets=len(lines))     # all of them handed over, on a loaded machine too
    assert real.completed
    assert [from_hex(line) for line in lines] == virtual_rig.received
    assert real.frames_planned == dry.frames_planned


def test_dry_run_opens_no_port(run_dir: Path, tmp_path: Path) -> None:
    rig = RigConfig(port="/dev/does-not-exist", rate_hz=100.0)
    result = play(run_dir, rig, dry_run=tmp_path / "dump.txt", plot=False)
    assert result.completed


def test_port_that_does_not_open(run_dir: Path, fast_rig: RigConfig) -> None:
    with pytest.raises(PortError):
        play(run_dir, fast_rig, port="/dev/does-not-exist")


def test_no_port_at_all(run_dir: Path, fast_rig: RigConfig) -> None:
    with pytest.raises(ConfigError) as err:
        play(run_dir, fast_rig)
    assert err.value.key == "port"


def test_rate_override_is_checked(run_dir: Path, fast_rig: RigConfig, tmp_path: Path) -> None:
    with pytest.raises(ConfigError):
        play(run_dir, fast_rig, rate_hz=0.0, dry_run=tmp_path / "d.txt")
