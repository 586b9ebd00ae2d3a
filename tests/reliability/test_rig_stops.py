"""Classes 8 and 9 of issue 13: every way ``play`` ends applies ``on_stop`` and keeps the log;
input that cannot be played is refused before the first packet.

The cases run as ``fps-qp play`` processes against virtual rigs, all at once
(:mod:`.rig_batch`), with every packet the rig received captured. The promises checked:

* a signal (SIGTERM, SIGHUP) mid-stream, in the settling reads or while the servos
  are prepared: exit 1 and one line; with ``on_stop: torque_off`` the broadcast torque-off
  is the last packet and every servo's torque is off, with ``hold`` nothing follows the
  frame in flight; ``rig_log.csv`` holds one whole row per goal sent;
* a disk that fills during the stream: the same stop, one line naming the log;
* a run directory that cannot be written, a trajectory too long to resample: exit 2, one
  line, and not one packet sent (their generated variants run in-process, in
  ``test_rig_inputs.py``).
"""

from __future__ import annotations

import os
import resource
import shutil
import signal
import subprocess
from pathlib import Path

import numpy as np
import pytest

from fps_qp.rig.protocol import Instruction
from fps_qp.rig.trajectory import resample

from .rig_batch import (FIRST_READ, FIRST_TORQUE, PREP_PACKETS, TORQUE_OFF, PlayCase, PlayOutcome, one_line,
                        run_batch, signal_name, swing, syncs)

FRAMES = len(resample(*swing(), 200.0, 5.9)[1])   # goal frames of the swing at 200 Hz (no ramp)
MID_STREAM = PREP_PACKETS + 6 * 30                # 30 frames in: one SYNC WRITE and five READs each
IN_SETTLE = PREP_PACKETS + 6 * FRAMES + 5 * 8     # every goal sent, 8 settling reads done


def _at(count: int):
    return lambda received: len(received) >= count


def _limit_file_size(limit: int):
    def apply() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    return apply


class _Mounts:
    """Small tmpfs mounts for the disk cases (root only; their cases skip otherwise)."""

    def __init__(self, root: Path) -> None:
        self.root, self.mounted = root, []

    def tmpfs(self, name: str, size: str) -> Path | None:
        path = self.root / name
        path.mkdir()
        if os.geteuid() != 0 or shutil.which("mount") is None:
            return None
        done = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)],
                              capture_output=True)
        if done.returncode != 0:
            return None
        self.mounted.append(path)
        return path

    def read_only(self, run_dir: Path) -> None:
        if os.geteuid() != 0:
            run_dir.chmod(0o555)
        else:
            subprocess.run(["mount", "-o", "remount,ro", str(run_dir)], check=True, capture_output=True)

    def unmount(self) -> None:
        for path in self.mounted:
            subprocess.run(["umount", "-l", str(path)], capture_output=True)
        for path in self.root.iterdir():
            if path.is_dir() and not os.access(path, os.W_OK):
                path.chmod(0o755)


def _cases(root: Path, mounts: _Mounts) -> dict[str, PlayCase]:
    cases = {}
    for signum in (signal.SIGTERM, signal.SIGHUP):   # SIGINT's variants: test_rig_inputs.py
        name = signal_name(signum).lower()
        cases[f"{name}-stream"] = PlayCase(signum=signum, when=_at(MID_STREAM))
    cases["sigterm-stream-hold"] = PlayCase(rig={"on_stop": "hold"}, signum=signal.SIGTERM, when=_at(MID_STREAM))
    cases["sighup-settle"] = PlayCase(signum=signal.SIGHUP, when=_at(IN_SETTLE))
    # A lost reply holds the player inside the preparation for timeout_s: the signal lands there.
    cases["sigterm-prep-reading"] = PlayCase(rig={"timeout_s": 1.5, "retries": 1}, signum=signal.SIGTERM,
                                             faults={"drop_after": FIRST_READ + 2}, when=_at(FIRST_READ + 3))
    cases["sighup-prep-torque-on"] = PlayCase(rig={"timeout_s": 1.5, "retries": 1}, signum=signal.SIGHUP,
                                              faults={"drop_after": FIRST_TORQUE + 1}, when=_at(FIRST_TORQUE + 2))
    cases["disk-full-fsize"] = PlayCase(preexec=_limit_file_size(6000))
    full = mounts.tmpfs("tmpfs-full", "12k")
    cases["disk-full-tmpfs"] = (PlayCase(run_dir=full / "run") if full else PlayCase(skip="no tmpfs mount here"))
    read_only = mounts.tmpfs("tmpfs-ro", "1m") if os.geteuid() == 0 else root / "ro"
    cases["read-only-run-dir"] = (PlayCase(run_dir=read_only, prepare=mounts.read_only) if read_only
                                  else PlayCase(skip="no read-only file system here"))
    t, q = swing()
    cases["last-t-1e300"] = PlayCase(trajectory=(np.append(t, 1e300), np.vstack([q, q[-1]])))
    return cases


@pytest.fixture(scope="module")
def played(tmp_path_factory) -> dict[str, PlayOutcome | str]:
    root = tmp_path_factory.mktemp("play")
    mounts = _Mounts(root)
    try:
        cases = _cases(root, mounts)
        outcomes: dict[str, PlayOutcome | str] = dict(run_batch(cases, root))
        outcomes.update({name: case.skip for name, case in cases.items() if case.skip})
        yield outcomes
    finally:
        mounts.unmount()


def _get(played: dict, name: str) -> PlayOutcome:
    outcome = played[name]
    if isinstance(outcome, str):
        pytest.skip(outcome)
    return outcome


def _torque_went_off(outcome: PlayOutcome) -> None:
    assert outcome.received[-1] == TORQUE_OFF and outcome.received.count(TORQUE_OFF) == 1
    assert outcome.torque == [0] * 5


STREAM_SIGNALS = ["sigterm-stream", "sighup-stream", "sighup-settle"]


@pytest.mark.parametrize("name", STREAM_SIGNALS)
def test_a_signal_mid_stream_turns_torque_off_and_keeps_the_log(played: dict, name: str) -> None:
    outcome = _get(played, name)
    line = one_line(outcome, 1)
    assert f"interrupted ({name.split('-')[0].upper()})" in line and "torque off" in line
    _torque_went_off(outcome)
    # the signal stops the stream within the frame in flight, plus the few frames (5 ms each)
    # that can go out while this busy test process is descheduled before it sends the signal
    assert len(outcome.after_signal) <= 1 + 6 * 5
    sent = syncs(outcome.received) - 1          # the first SYNC WRITE is the first goal
    rows = outcome.log_rows()
    if "settle" in name:
        assert sent == FRAMES and FRAMES < len(rows) < FRAMES + 40
    else:
        assert 30 <= sent < FRAMES and len(rows) == sent   # one row per goal sent
    assert all(r[2] for r in rows[:-1])         # measured in every row a fault did not cut


def test_a_signal_with_hold_sends_nothing_after(played: dict) -> None:
    outcome = _get(played, "sigterm-stream-hold")
    line = one_line(outcome, 1)
    assert "interrupted (SIGTERM)" in line and "servos holding" in line
    assert TORQUE_OFF not in outcome.received and outcome.torque == [1] * 5
    assert all(p[4] in (Instruction.SYNC_WRITE, Instruction.READ) for p in outcome.after_signal)
    assert len(outcome.after_signal) <= 6 * 5
    assert len(outcome.log_rows()) == syncs(outcome.received) - 1


def test_a_signal_before_anything_moved_sends_nothing(played: dict) -> None:
    outcome = _get(played, "sigterm-prep-reading")
    line = one_line(outcome, 1)
    assert "interrupted (SIGTERM) while preparing" in line
    assert outcome.after_signal == [] and TORQUE_OFF not in outcome.received
    assert not (outcome.run_dir / "rig_log.csv").exists()   # nothing streamed: no log


def test_a_signal_while_torque_goes_on_turns_it_off(played: dict) -> None:
    outcome = _get(played, "sighup-prep-torque-on")
    line = one_line(outcome, 1)
    assert "interrupted (SIGHUP) while preparing" in line
    assert outcome.after_signal == [TORQUE_OFF]
    _torque_went_off(outcome)


@pytest.mark.parametrize("name", ["disk-full-fsize", "disk-full-tmpfs"])
def test_a_full_disk_stops_with_one_line(played: dict, name: str) -> None:
    outcome = _get(played, name)
    line = one_line(outcome, 1)
    assert "cannot write" in line and "rig_log.csv" in line and "torque off" in line
    _torque_went_off(outcome)
    rows = outcome.log_rows()                    # whole rows only, none torn
    sent = syncs(outcome.received) - 1
    assert 10 < len(rows) and sent == len(rows) + 1 < FRAMES   # the goal whose row did not fit


def test_a_read_only_run_dir_stops_before_the_first_packet(played: dict) -> None:
    outcome = _get(played, "read-only-run-dir")
    line = one_line(outcome, 2)
    assert line.startswith("fps-qp: error: cannot write") and "rig_log.csv" in line
    assert outcome.received == []


def test_a_trajectory_too_long_to_play_is_refused_before_the_first_packet(played: dict) -> None:
    outcome = _get(played, "last-t-1e300")
    line = one_line(outcome, 2)
    assert "frames can be played" in line and "MemoryError" not in line
    assert outcome.received == []
