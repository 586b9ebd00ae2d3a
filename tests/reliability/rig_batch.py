"""``fps-qp play`` as processes against virtual rigs, many at once, every packet captured.

A :class:`PlayCase` is one run directory, one rig config, one :class:`VirtualRig` (with its
injected faults) and optionally a signal to send when a condition on the packets received
holds. :func:`run_batch` starts every case's rig and process together (the processes are
independent, so the batch takes about as long as its slowest case), fires the signals,
and returns a :class:`PlayOutcome` per case.
"""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from fps_qp.rig.protocol import BROADCAST_ID, Instruction, Register, write_packet
from fps_qp.rig.virtual import VirtualRig

TORQUE_OFF = write_packet(BROADCAST_ID, Register.TORQUE_ENABLE, b"\x00")
JOINTS = ("q1", "q2", "q3", "q4", "q5")
# Preparation with return_delay_us set: 5 PING, 5 return delay, 5 READ, 5 moving speed,
# 1 SYNC WRITE (the first goal), 5 torque on.
FIRST_READ, FIRST_SPEED, FIRST_TORQUE, PREP_PACKETS = 10, 15, 21, 26


def write_trajectory(run_dir: Path, t: np.ndarray, q: np.ndarray) -> Path:
    """``run_dir/trajectory.csv`` in the loop's format."""
    run_dir.mkdir(parents=True, exist_ok=True)
    lines = ["iteration,t,waypoint," + ",".join(JOINTS) + ",ee_x,ee_y"]
    for k, (tk, row) in enumerate(zip(t, q)):
        lines.append(f"{k},{float(tk)!r},0," + ",".join(repr(float(v)) for v in row) + ",0.1,0.2")
    (run_dir / "trajectory.csv").write_text("\n".join(lines) + "\n")
    return run_dir


def swing(duration: float = 0.5, rows: int = 26, amplitude: float = 0.3) -> tuple[np.ndarray, np.ndarray]:
    """A smooth swing out and back [rad] over ``duration`` [s], slow enough to keep its timing."""
    t = np.linspace(0.0, duration, rows)
    q = np.sin(np.pi * t / duration)[:, None] * (amplitude * np.arange(1, 6) / 5)[None, :]
    return t, q


def syncs(packets: list[bytes]) -> int:
    """SYNC WRITEs among ``packets`` (goal frames; the first one of a play is the first goal)."""
    return sum(len(p) > 4 and p[4] == Instruction.SYNC_WRITE for p in packets)


@dataclass
class PlayCase:
    """One ``fps-qp play`` process.

    Attributes:
        rig: Extra keys of ``rig.yaml`` (``on_stop``, ``timeout_s``...).
        faults: Keyword arguments of :class:`VirtualRig`.
        argv: Extra command-line arguments.
        signum: Signal to send to the process when ``when(received packets)`` holds.
        prepare: Called with the run directory before the start (make it unwritable...).
        preexec: Run in the child before it executes (resource limits).
        trajectory: ``(t, q)``; default :func:`swing`.
        run_dir: Where the run directory goes; default under the batch's root.
        skip: Why the case cannot run on this machine (its test then skips).
    """

    rig: dict[str, Any] = field(default_factory=dict)
    faults: dict[str, Any] = field(default_factory=dict)
    argv: list[str] = field(default_factory=list)
    signum: int | None = None
    when: Callable[[list[bytes]], bool] | None = None
    prepare: Callable[[Path], None] | None = None
    preexec: Callable[[], None] | None = None
    trajectory: tuple[np.ndarray, np.ndarray] | None = None
    run_dir: Path | None = None
    skip: str | None = None


@dataclass
class PlayOutcome:
    """What a case did: exit code, output, every packet, and when the signal went."""

    code: int
    stdout: str
    stderr: str
    received: list[bytes]
    signalled_at: int | None
    torque: list[int]
    run_dir: Path

    def log_rows(self) -> list[list[str]]:
        """The data rows of ``rig_log.csv`` (each checked to be a whole row)."""
        with (self.run_dir / "rig_log.csv").open(newline="") as fh:
            rows = list(csv.reader(fh))
        assert rows and rows[0][0] == "t" and all(len(r) == 1 + 2 * len(JOINTS) for r in rows), "a torn row"
        return rows[1:]

    @property
    def after_signal(self) -> list[bytes]:
        return self.received[self.signalled_at:] if self.signalled_at is not None else []


def run_batch(cases: dict[str, PlayCase], root: Path, timeout_s: float = 45.0) -> dict[str, PlayOutcome]:
    """Run every case at once (module docstring); a case still running at ``timeout_s`` is killed."""
    running: dict[str, dict[str, Any]] = {}
    try:
        for name, case in cases.items():
            if case.skip is None:
                running[name] = _start(name, case, root)
        _supervise(running, timeout_s)
        return {name: _outcome(state) for name, state in running.items()}
    finally:
        for state in running.values():
            if state["proc"].poll() is None:
                state["proc"].kill()
                state["proc"].communicate()
            state["rig"].stop()


def _start(name: str, case: PlayCase, root: Path) -> dict[str, Any]:
    run_dir = case.run_dir or root / name
    write_trajectory(run_dir, *(case.trajectory or swing()))
    rig = VirtualRig(**case.faults)
    rig.start()
    settings = {"ids": [1, 2, 3, 4, 5], "rate_hz": 200, "return_delay_us": 0, "timeout_s": 0.5, "retries": 2,
                "on_stop": "torque_off", **case.rig}
    rig_yaml = root / f"{name}.rig.yaml"
    rig_yaml.write_text(yaml.safe_dump(settings))
    if case.prepare is not None:
        case.prepare(run_dir)
    argv = [sys.executable, "-m", "fps_qp.cli", "play", str(run_dir), "--rig", str(rig_yaml),
            "--port", rig.device_path, *case.argv]
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=case.preexec)
    return dict(case=case, rig=rig, proc=proc, run_dir=run_dir, signalled_at=None, output=None)


def _supervise(running: dict[str, dict[str, Any]], timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        busy = False
        for state in running.values():
            case, proc = state["case"], state["proc"]
            if proc.poll() is not None:
                continue
            busy = True
            if case.signum is not None and state["signalled_at"] is None:
                received = state["rig"].received
                if case.when is None or case.when(received):
                    state["signalled_at"] = len(received)
                    os.kill(proc.pid, case.signum)
        if not busy:
            return
        time.sleep(0.001)


def _outcome(state: dict[str, Any]) -> PlayOutcome:
    proc, rig = state["proc"], state["rig"]
    stdout, stderr = proc.communicate(timeout=10)
    rig.drain()
    torque = [rig.register(i, Register.TORQUE_ENABLE) for i in (1, 2, 3, 4, 5)]
    return PlayOutcome(proc.returncode, stdout, stderr, rig.received, state["signalled_at"], torque,
                       state["run_dir"])


def one_line(outcome: PlayOutcome, code: int) -> str:
    """Assert exit ``code``, one line on stderr, no traceback; return the line."""
    lines = outcome.stderr.strip().splitlines()
    assert outcome.code == code, (outcome.code, outcome.stderr)
    assert "Traceback" not in outcome.stderr and len(lines) == 1, outcome.stderr
    return lines[0]


def signal_name(signum: int) -> str:
    return signal.Signals(signum).name
