"""Shared fixtures of the rig tests: trajectories, rig configs, a virtual rig, a CLI harness."""

from __future__ import annotations

import argparse
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

import numpy as np
import pytest

from fps_qp.rig.cli import add_subcommands
from fps_qp.rig.config import RigConfig
from fps_qp.rig.virtual import VirtualRig

JOINTS = ("q1", "q2", "q3", "q4", "q5")


def write_trajectory(run_dir: Path, t: Sequence[float] | np.ndarray, q: np.ndarray,
                     names: Sequence[str] = JOINTS) -> Path:
    """Write ``run_dir/trajectory.csv`` in the loop's format and return ``run_dir``."""
    run_dir.mkdir(parents=True, exist_ok=True)
    q = np.atleast_2d(np.asarray(q, dtype=float))
    lines = ["iteration,t,waypoint," + ",".join(names) + ",ee_x,ee_y"]
    for k, (tk, row) in enumerate(zip(t, q)):
        joints = ",".join(repr(float(v)) for v in row)
        lines.append(f"{k},{float(tk)!r},{k // 10},{joints},0.1,0.2")
    (run_dir / "trajectory.csv").write_text("\n".join(lines) + "\n", encoding="utf-8")
    return run_dir


def sine_trajectory(duration: float = 0.25, rows: int = 26, amplitude: float = 0.2,
                    n: int = 5) -> tuple[np.ndarray, np.ndarray]:
    """A short smooth trajectory from zero: joint j swings +-amplitude*(j+1)/n [rad]."""
    t = np.linspace(0.0, duration, rows)
    scale = amplitude * (np.arange(n) + 1) / n
    q = np.sin(np.pi * t / duration)[:, None] * scale[None, :]
    return t, q


@pytest.fixture
def trajectory_writer() -> Callable[..., Path]:
    """:func:`write_trajectory` as a fixture (test modules do not import conftest)."""
    return write_trajectory


@pytest.fixture
def sine() -> Callable[..., tuple[np.ndarray, np.ndarray]]:
    """:func:`sine_trajectory` as a fixture."""
    return sine_trajectory


@pytest.fixture
def run_dir(tmp_path: Path) -> Path:
    """A run directory with a short sine trajectory (starts and ends at zero)."""
    t, q = sine_trajectory()
    return write_trajectory(tmp_path / "run", t, q)


@pytest.fixture
def fast_rig() -> RigConfig:
    """Rig settings for quick tests: 200 Hz, no return delay, short timeout."""
    return RigConfig(rate_hz=200.0, return_delay_us=0, timeout_s=0.02, retries=2)


@pytest.fixture
def virtual_rig() -> Iterator[VirtualRig]:
    """A running five-servo virtual rig at 1 Mbit/s."""
    with VirtualRig() as rig:
        yield rig


@pytest.fixture
def make_rig() -> Iterator[Callable[..., VirtualRig]]:
    """Factory of started virtual rigs (with faults), stopped at teardown."""
    rigs: list[VirtualRig] = []

    def make(**kwargs: object) -> VirtualRig:
        rig = VirtualRig(**kwargs)  # type: ignore[arg-type]
        rig.start()
        rigs.append(rig)
        return rig

    yield make
    for rig in rigs:
        rig.stop()


def build_parser() -> argparse.ArgumentParser:
    """Throwaway stand-in for the lead's ``fps_qp.cli`` parser."""
    parser = argparse.ArgumentParser(prog="fps-qp")
    sub = parser.add_subparsers(dest="command", required=True)
    add_subcommands(sub)
    return parser


@pytest.fixture
def rig_parser() -> Callable[[], argparse.ArgumentParser]:
    """:func:`build_parser` as a fixture."""
    return build_parser


@pytest.fixture
def rig_cli() -> Callable[[Sequence[str]], int]:
    """Parse argv with the rig subcommands and run the handler; returns its exit code."""

    def run(argv: Sequence[str]) -> int:
        args = build_parser().parse_args(list(argv))
        return int(args.func(args))

    return run

