"""The rig subcommands through a throwaway argparse harness (the lead owns fps_qp.cli)."""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import threading
from collections.abc import Callable, Sequence
from pathlib import Path

import pytest
import serial

from fps_qp.errors import CommError, ConfigError, FpsQpError
from fps_qp.rig.cli import cmd_virtual_rig
from fps_qp.rig.errors import IdInUseError, PortError
from fps_qp.rig.player import LOG_NAME
from fps_qp.rig.protocol import Instruction, from_hex, parse_packet, ping_packet
from fps_qp.rig.virtual import VirtualRig

SRC = Path(__file__).resolve().parents[2] / "src"
CLI = Callable[[Sequence[str]], int]


@pytest.fixture
def rig_yaml(tmp_path: Path) -> Path:
    path = tmp_path / "rig.yaml"
    path.write_text("rate_hz: 200\nreturn_delay_us: 0\ntimeout_s: 0.02\nretries: 1\n")
    return path


def test_play_success(rig_cli: CLI, run_dir: Path, rig_yaml: Path, virtual_rig: VirtualRig,
                      capsys: pytest.CaptureFixture[str]) -> None:
    code = rig_cli(["play", str(run_dir), "--rig", str(rig_yaml), "--port", virtual_rig.device_path,
                    "--rate", "250"])
    out, err = capsys.readouterr()
    assert code == 0 and err == ""
    assert len(out.strip().splitlines()) == 1 and "played" in out and "frames/s" in out
    assert (run_dir / LOG_NAME).exists()


def test_play_fault_exits_1_with_one_line(rig_cli: CLI, run_dir: Path, rig_yaml: Path,
                                          make_rig: Callable[..., VirtualRig],
                                          capsys: pytest.CaptureFixture[str]) -> None:
    rig = make_rig(overload_after=60)
    code = rig_cli(["play", str(run_dir), "--rig", str(rig_yaml), "--port", rig.device_path])
    _, err = capsys.readouterr()
    assert code == 1
    assert len(err.strip().splitlines()) == 1 and "overload" in err and "log" in err


def test_play_dry_run(rig_cli: CLI, run_dir: Path, rig_yaml: Path, tmp_path: Path,
                      capsys: pytest.CaptureFixture[str]) -> None:
    dump = tmp_path / "dump.txt"
    assert rig_cli(["play", str(run_dir), "--rig", str(rig_yaml), "--dry-run", str(dump)]) == 0
    assert "dry run" in capsys.readouterr().out
    packets = [from_hex(line) for line in dump.read_text().splitlines()]
    assert packets[0] == ping_packet(1)
    assert any(parse_packet(p).code == Instruction.SYNC_WRITE for p in packets)


def test_play_input_problems_raise(rig_cli: CLI, run_dir: Path, tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("rate_hz: -3\n")
    with pytest.raises(ConfigError):
        rig_cli(["play", str(run_dir), "--rig", str(bad), "--port", "/dev/null"])
    good = tmp_path / "good.yaml"
    good.write_text("{}\n")
    with pytest.raises(PortError):
        rig_cli(["play", str(run_dir), "--rig", str(good), "--port", "/dev/no-such-tty"])
    with pytest.raises(FpsQpError):
        rig_cli(["play", str(tmp_path / "no-run"), "--rig", str(good), "--port", "/dev/null"])


def test_scan(rig_cli: CLI, make_rig: Callable[..., VirtualRig],
              capsys: pytest.CaptureFixture[str]) -> None:
    rig = make_rig(ids=[2, 5], baud_rate=57_600)
    code = rig_cli(["rig", "scan", "--port", rig.device_path, "--max-id", "6",
                    "--timeout", "0.005"])
    out = capsys.readouterr().out
    assert code == 0
    assert "57600 bit/s: ID 2, 5" in out and "2 servo(s) answered" in out
    assert "1000000 bit/s: ID" not in out


def test_scan_given_baud(rig_cli: CLI, virtual_rig: VirtualRig,
                         capsys: pytest.CaptureFixture[str]) -> None:
    code = rig_cli(["rig", "scan", "--port", virtual_rig.device_path, "--baud", "1000000",
                    "--max-id", "7", "--timeout", "0.005"])
    out = capsys.readouterr().out
    assert code == 0 and "1000000 bit/s: ID 1, 2, 3, 4, 5" in out


def test_set_id(rig_cli: CLI, make_rig: Callable[..., VirtualRig],
                capsys: pytest.CaptureFixture[str]) -> None:
    rig = make_rig(ids=[1])
    assert rig_cli(["rig", "set-id", "--port", rig.device_path, "1", "7"]) == 0
    assert rig.ids == [7]
    assert "now ID 7" in capsys.readouterr().out


def test_set_id_refuses_a_taken_id(rig_cli: CLI, make_rig: Callable[..., VirtualRig]) -> None:
    rig = make_rig(ids=[1, 2])
    with pytest.raises(IdInUseError):
        rig_cli(["rig", "set-id", "--port", rig.device_path, "1", "2"])
    assert rig.drain()
    assert {parse_packet(p).code for p in rig.received} == {Instruction.PING}
    assert rig.ids == [1, 2]


def test_set_id_old_must_answer(rig_cli: CLI, make_rig: Callable[..., VirtualRig]) -> None:
    rig = make_rig(ids=[3])
    with pytest.raises(CommError):
        rig_cli(["rig", "set-id", "--port", rig.device_path, "1", "4"])
    with pytest.raises(ConfigError):
        rig_cli(["rig", "set-id", "--port", rig.device_path, "3", "3"])


def test_virtual_rig_in_process(rig_parser: Callable[[], argparse.ArgumentParser],
                                capsys: pytest.CaptureFixture[str]) -> None:
    args = rig_parser().parse_args(["virtual-rig", "--ids", "1", "2", "--missing-id", "2"])
    stop = threading.Event()
    codes: list[int] = []
    thread = threading.Thread(target=lambda: codes.append(cmd_virtual_rig(args, stop)))
    thread.start()
    try:
        for _ in range(200):
            out = capsys.readouterr().out
            if out:
                break
            threading.Event().wait(0.01)
        path = out.strip()
        assert path.startswith("/dev/")
        with serial.Serial(path, 1_000_000, timeout=0.1) as port:
            port.write(ping_packet(1) + ping_packet(2))
            assert port.read(12) == from_hex("FF FF 01 02 00 FC")  # ID 2 is missing
    finally:
        stop.set()
        thread.join(5)
    assert codes == [0]


HARNESS = (
    "import argparse, sys\n"
    "from fps_qp.rig.cli import add_subcommands\n"
    "p = argparse.ArgumentParser(prog='fps-qp'); s = p.add_subparsers(required=True)\n"
    "add_subcommands(s); a = p.parse_args(sys.argv[1:]); sys.exit(a.func(a))\n"
)


@pytest.mark.skipif(sys.platform != "linux", reason="pty and signals as on Linux")
def test_virtual_rig_subprocess_until_ctrl_c() -> None:
    env = dict(os.environ, PYTHONPATH=str(SRC))
    proc = subprocess.Popen([sys.executable, "-c", HARNESS, "virtual-rig", "--overload-after", "1"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        assert proc.stdout is not None
        path = proc.stdout.readline().strip()
        assert path.startswith("/dev/pts/")
        with serial.Serial(path, 1_000_000, timeout=0.5) as port:
            port.write(ping_packet(3))
            assert port.read(6) == from_hex("FF FF 03 02 00 FA")  # 03+02+00 = 5 -> FA
            port.write(ping_packet(1))
            assert port.read(6) == from_hex("FF FF 01 02 20 DC")  # overloaded after 1 packet
        proc.send_signal(signal.SIGINT)
        assert proc.wait(10) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
