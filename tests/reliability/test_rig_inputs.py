"""Classes 8 and 9 of issue 13, generated variants run in-process (fast, deterministic).

Beside the processes of ``test_rig_stops.py``: ``fps-qp play`` through the CLI's ``main``
on an in-process virtual rig for input that must be refused before the first packet, and
:func:`~fps_qp.rig.player.play` with a hook that raises a signal, or a log that fills up,
at every kind of moment of the stream.
"""

from __future__ import annotations

import dataclasses
import errno
import math
import os
import signal
from pathlib import Path

import numpy as np
import pytest

import fps_qp.rig.player as player_module
from fps_qp.rig.config import RigConfig
from fps_qp.rig.log import RigLog
from fps_qp.rig.player import StopReason, play
from fps_qp.rig.protocol import Instruction, from_hex, parse_packet
from fps_qp.rig.trajectory import MAX_FRAMES, resample
from fps_qp.rig.units import TICK_RAD
from fps_qp.rig.virtual import VirtualRig

from .helpers import cli
from .rig_batch import TORQUE_OFF, PlayOutcome, swing, syncs, write_trajectory

RIG = RigConfig(rate_hz=200.0, return_delay_us=0, timeout_s=0.2, retries=1, on_stop="torque_off")
FRAMES = len(resample(*swing(), RIG.rate_hz, RIG.speed_limit)[1])
SETTLE = math.ceil(0.2 * RIG.rate_hz)


@pytest.fixture
def rig():
    with VirtualRig() as virtual:
        yield virtual


@pytest.fixture
def run_dir(tmp_path: Path) -> Path:
    return write_trajectory(tmp_path / "run", *swing())


def _play_cli(run_dir: Path, rig: VirtualRig, tmp_path: Path, *argv: str, rig_yaml: str = "") -> tuple:
    path = tmp_path / "rig.yaml"
    path.write_text(rig_yaml or "rate_hz: 200\nreturn_delay_us: 0\ntimeout_s: 0.2\nretries: 1\non_stop: torque_off\n")
    code, out, err = cli(["play", str(run_dir), "--rig", str(path), "--port", rig.device_path, *argv])
    rig.drain()
    return code, out, err


def _refused(code: int, err: str, *fragments: str) -> str:
    lines = err.strip().splitlines()
    assert code == 2 and "Traceback" not in err and len(lines) == 1, (code, err)
    assert lines[0].startswith("fps-qp: error: ")
    for fragment in fragments:
        assert fragment in lines[0], (fragment, lines[0])
    return lines[0]


UNWRITABLE = {
    "log-is-a-directory": lambda d: (d / "rig_log.csv").mkdir(),
    "log-to-dev-full": lambda d: (d / "rig_log.csv").symlink_to("/dev/full"),
    "log-in-a-missing-dir": lambda d: (d / "rig_log.csv").symlink_to(d / "gone" / "rig_log.csv"),
}


@pytest.mark.parametrize("name", list(UNWRITABLE))
def test_an_unwritable_log_stops_before_the_first_packet(name: str, run_dir: Path, rig: VirtualRig,
                                                         tmp_path: Path) -> None:
    UNWRITABLE[name](run_dir)
    code, _, err = _play_cli(run_dir, rig, tmp_path)
    _refused(code, err, "cannot write", "rig_log.csv")
    assert rig.received == []


@pytest.mark.parametrize("last_t", [1e7, 1e9, 1e300, 1.7e308, MAX_FRAMES / 200.0 + 1.0])
def test_a_trajectory_too_long_is_refused_before_the_first_packet(last_t: float, tmp_path: Path,
                                                                  rig: VirtualRig) -> None:
    t, q = swing()
    run_dir = write_trajectory(tmp_path / "long", np.append(t, last_t), np.vstack([q, q[-1]]))
    code, _, err = _play_cli(run_dir, rig, tmp_path)
    _refused(code, err, "trajectory.csv", f"at most {MAX_FRAMES:,} frames can be played")
    assert rig.received == []


@pytest.mark.parametrize("rate", ["0", "-50", "1e-300", "0.5", "1000.5", "1e300", "inf", "nan", "300"])
def test_a_rate_that_makes_no_sense_is_refused(rate: str, run_dir: Path, rig: VirtualRig, tmp_path: Path) -> None:
    # 300 Hz is refused for the 1 rad/s limit of this rig.yaml: a frame could not move one tick
    rig_yaml = "speed_limit_rad_s: 1.0\nreturn_delay_us: 0\n"
    code, _, err = _play_cli(run_dir, rig, tmp_path, "--rate", rate, rig_yaml=rig_yaml)
    line = _refused(code, err, "--rate")
    assert ("less than one tick" in line) if rate == "300" else ("must be in [1, 1000] Hz" in line)
    assert rig.received == []


def test_a_rate_in_rig_yaml_that_makes_no_sense_is_refused(run_dir: Path, rig: VirtualRig, tmp_path: Path) -> None:
    code, _, err = _play_cli(run_dir, rig, tmp_path, rig_yaml="rate_hz: 1.0e-300\nreturn_delay_us: 0\n")
    _refused(code, err, "rig.yaml", "rate_hz")
    assert rig.received == []


def test_a_dump_that_cannot_be_written_is_one_line(run_dir: Path, tmp_path: Path) -> None:
    (tmp_path / "rig.yaml").write_text("rate_hz: 200\n")
    code, _, err = cli(["play", str(run_dir), "--rig", str(tmp_path / "rig.yaml"), "--dry-run", "/dev/full"])
    assert code in (1, 2) and "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    assert "cannot write the packet dump" in err


def test_a_figure_that_cannot_be_written_does_not_fail_the_play(run_dir: Path, rig: VirtualRig,
                                                                tmp_path: Path) -> None:
    (run_dir / "rig_commanded_vs_measured.png").mkdir()
    code, out, err = _play_cli(run_dir, rig, tmp_path)
    assert code == 0 and err == "" and "played" in out


def test_a_completed_stream_applies_on_stop(run_dir: Path, rig: VirtualRig, tmp_path: Path) -> None:
    code, out, err = _play_cli(run_dir, rig, tmp_path)
    assert code == 0 and err == "" and "torque off" in out
    assert rig.received[-1] == TORQUE_OFF and rig.received.count(TORQUE_OFF) == 1
    outcome = PlayOutcome(code, out, err, rig.received, None, [], run_dir)
    assert syncs(rig.received) - 1 == FRAMES and len(outcome.log_rows()) == FRAMES + SETTLE


def _no_wait(seconds: float) -> None:
    """Frames as fast as the bus goes: the stops do not depend on the pacing."""


# frame index at which the signal arrives: first frame, early, the last goal, settling, the last read
MOMENTS = [0, 1, 17, FRAMES - 1, FRAMES, FRAMES + SETTLE - 1]


@pytest.mark.parametrize("on_stop", ["torque_off", "hold"])
@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGHUP, signal.SIGINT])
@pytest.mark.parametrize("moment", MOMENTS)
def test_a_signal_at_any_moment_applies_on_stop_and_keeps_the_log(moment: int, signum: int, on_stop: str,
                                                                  run_dir: Path, rig: VirtualRig) -> None:
    def send(frame: int) -> None:
        if frame == moment:
            # never send a signal the player does not handle: it would end the test run
            assert signal.getsignal(signum).__qualname__ == "StopSignals._handle"
            os.kill(os.getpid(), signum)

    result = play(run_dir, dataclasses.replace(RIG, on_stop=on_stop), port=rig.device_path, plot=False,
                  on_frame=send, sleep=_no_wait)
    rig.drain()
    name = "Ctrl-C" if signum == signal.SIGINT else signal.Signals(signum).name
    assert result.reason is StopReason.INTERRUPTED and f"interrupted ({name})" in result.message
    assert result.frames_sent == min(moment, FRAMES) == syncs(rig.received) - 1
    assert (rig.received[-1] == TORQUE_OFF) == (on_stop == "torque_off")
    assert rig.received.count(TORQUE_OFF) == (on_stop == "torque_off")
    rows = PlayOutcome(0, "", "", [], None, [], run_dir).log_rows()
    assert len(rows) == moment and all(r[2] for r in rows)   # one whole row per frame, each read back
    assert signal.getsignal(signum) in (signal.SIG_DFL, signal.default_int_handler)   # restored


class _FullAfter:
    """A file that takes ``room`` bytes, writes part of the next write, then is full."""

    def __init__(self, fh, room: int) -> None:
        self._fh, self.room = fh, room

    def write(self, data) -> int:
        if self.room <= 0:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        part = bytes(data[:self.room])
        self.room -= len(part)
        return self._fh.write(part)

    def __getattr__(self, name: str):
        return getattr(self._fh, name)


ROW_BYTES = 11 + 10 * 10   # about: t and ten angles of "-0.123456," each


@pytest.mark.parametrize("rows_that_fit", [0, 1, 20, FRAMES - 1, FRAMES + 3])
def test_a_full_disk_stops_the_stream_with_one_line(rows_that_fit: int, run_dir: Path, rig: VirtualRig,
                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    header = len("t," + ",".join(f"cmd_q{j},meas_q{j}" for j in range(1, 6)) + "\r\n")

    class FillingLog(RigLog):
        def __init__(self, path, names) -> None:
            super().__init__(path, names)
            self._fh = _FullAfter(self._fh, rows_that_fit * ROW_BYTES + ROW_BYTES // 2)

    monkeypatch.setattr(player_module, "RigLog", FillingLog)
    result = play(run_dir, RIG, port=rig.device_path, plot=False, sleep=_no_wait)
    rig.drain()
    assert result.reason is StopReason.LOG_ERROR and "\n" not in result.message
    assert "cannot write" in result.message and "No space left on device" in result.message
    assert rig.received[-1] == TORQUE_OFF and rig.received.count(TORQUE_OFF) == 1
    rows = PlayOutcome(0, "", "", [], None, [], run_dir).log_rows()   # whole rows only
    assert (run_dir / "rig_log.csv").stat().st_size == header + sum(len(",".join(r)) + 2 for r in rows)
    assert result.frames_sent == min(len(rows) + 1, FRAMES)
    assert result.frames_sent == syncs(rig.received) - 1


@pytest.mark.parametrize("speed, rate", [(5.9, 50.0), (5.9, 1000.0), (1.0, 50.0), (1.0, 195.0), (0.0117, 2.0),
                                         (11.0, 7.0)])
def test_sent_goals_never_outrun_the_speed_limit(speed: float, rate: float, tmp_path: Path,
                                                 rig: VirtualRig) -> None:
    """The ticks on the wire, read back from the packets the rig received."""
    t = np.array([0.0, 0.01, 0.02])
    q = np.array([[0.0] * 5, [0.03, -0.02, 0.01, 0.0, 0.025], [0.0] * 5])
    run_dir = write_trajectory(tmp_path / "fast", t, q)
    config = dataclasses.replace(RIG, speed_limit=speed, rate_hz=rate)
    result = play(run_dir, config, dry_run=tmp_path / "dump.txt", plot=False)
    assert result.completed
    goals = []
    for line in (tmp_path / "dump.txt").read_text().splitlines():
        packet = parse_packet(from_hex(line))
        if packet.code == Instruction.SYNC_WRITE:
            data = packet.params[2:]
            goals.append([int.from_bytes(data[k + 1:k + 3], "little") for k in range(0, len(data), 3)])
    steps = np.abs(np.diff(np.array(goals), axis=0))
    assert steps.max() * TICK_RAD <= speed / rate


def test_a_signal_the_program_ignores_is_left_alone(run_dir: Path, rig: VirtualRig) -> None:
    """``nohup`` ignores SIGHUP: a hang-up must then not stop the stream."""
    seen = []
    previous = signal.signal(signal.SIGHUP, signal.SIG_IGN)
    try:
        def hang_up(frame: int) -> None:
            if frame == 5:
                seen.append(signal.getsignal(signal.SIGHUP))
                os.kill(os.getpid(), signal.SIGHUP)

        result = play(run_dir, RIG, port=rig.device_path, plot=False, on_frame=hang_up, sleep=_no_wait)
    finally:
        signal.signal(signal.SIGHUP, previous)
    assert seen == [signal.SIG_IGN] and result.completed
