"""Command-line subcommands of the rig: ``play``, ``rig scan``, ``rig set-id``, ``virtual-rig``.

:func:`add_subcommands` registers them on the main parser's subparsers; each sets
``func=handler`` with ``handler(args) -> int``:

- 0: success (a one-line summary on stdout);
- 1: the stream was stopped mid-run by a fault, Ctrl-C, SIGTERM or SIGHUP (``on_stop``
  applied, log written, one line on stderr);
- input problems found before anything moves raise :class:`~fps_qp.errors.FpsQpError`,
  which the main program turns into exit code 2.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
from typing import Any

from fps_qp.errors import ConfigError
from fps_qp.rig.commissioning import scan_bus, set_servo_id
from fps_qp.rig.config import AX12_BAUD_RATES, baud_register_value, load_rig_config
from fps_qp.rig.player import check_rate, play
from fps_qp.rig.signals import interruption_text
from fps_qp.rig.protocol import MAX_SERVO_ID
from fps_qp.rig.virtual import VirtualRig

__all__ = ["add_subcommands", "cmd_play", "cmd_scan", "cmd_set_id", "cmd_virtual_rig"]


def _integer(text: str, what: str) -> int:
    """``text`` as an int, else the argparse error ``not an <what>: 'text'``."""
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an {what}: {text!r}") from None


def _baud(text: str) -> int:
    value = _integer(text, "integer bit rate")
    if baud_register_value(value) is None:
        raise argparse.ArgumentTypeError(
            f"{value} is not an AX-12 rate; common: {', '.join(map(str, AX12_BAUD_RATES))}")
    return value


def _servo_id(text: str) -> int:
    value = _integer(text, "integer ID")
    if not 0 <= value <= MAX_SERVO_ID:
        raise argparse.ArgumentTypeError(f"ID must be 0..{MAX_SERVO_ID}, got {value}")
    return value


def _count(text: str) -> int:
    value = _integer(text, "integer")
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {value}")
    return value


def add_subcommands(subparsers: Any) -> None:
    """Register ``play``, ``rig`` (``scan``, ``set-id``) and ``virtual-rig``.

    Args:
        subparsers: The object returned by ``ArgumentParser.add_subparsers()``.
    """
    p = subparsers.add_parser(
        "play", help="play a run's trajectory on the AX-12 rig",
        description="Stream RUN_DIR/trajectory.csv to the servos; write rig_log.csv and "
                    "rig_commanded_vs_measured.png into RUN_DIR.")
    p.add_argument("run_dir", metavar="RUN_DIR", help="run directory holding trajectory.csv")
    p.add_argument("--rig", required=True, metavar="RIG_YAML",
                   help="rig config (experiments/rig.yaml)")
    p.add_argument("--port", help="serial device; overrides the config's port")
    p.add_argument("--rate", type=float, metavar="HZ",
                   help="frame rate [Hz], 1..1000 and slow enough for a frame to move one tick; "
                        "overrides rate_hz")
    p.add_argument("--dry-run", metavar="FILE",
                   help="write every packet as a hex line to FILE and open no port")
    p.set_defaults(func=cmd_play)

    rig = subparsers.add_parser("rig", help="servo bus tools (scan, set-id)")
    rig_sub = rig.add_subparsers(dest="rig_command", metavar="{scan,set-id}")
    rig_sub.required = True
    s = rig_sub.add_parser("scan", help="which IDs answer at which baud rates")
    s.add_argument("--port", required=True, help="serial device")
    s.add_argument("--baud", type=_baud, action="append",
                   help="rate to try [bit/s] (repeatable); default: the AX-12 table")
    s.add_argument("--max-id", type=_servo_id, default=MAX_SERVO_ID,
                   help=f"highest ID to ping (default {MAX_SERVO_ID})")
    s.add_argument("--timeout", type=float, help="reply timeout per PING [s]")
    s.set_defaults(func=cmd_scan)
    i = rig_sub.add_parser("set-id", help="renumber one servo (connect it alone)")
    i.add_argument("--port", required=True, help="serial device")
    i.add_argument("old_id", metavar="OLD", type=_servo_id, help="current ID (new AX-12s: 1)")
    i.add_argument("new_id", metavar="NEW", type=_servo_id, help="ID to give it")
    i.add_argument("--baud", type=_baud, default=1_000_000,
                   help="bus rate [bit/s] (default 1000000)")
    i.set_defaults(func=cmd_set_id)

    v = subparsers.add_parser("virtual-rig", help="serve a virtual AX-12 chain on a pty")
    v.add_argument("--ids", type=_servo_id, nargs="+", default=[1, 2, 3, 4, 5], help="servo IDs")
    v.add_argument("--baud", type=_baud, default=1_000_000, help="servo rate [bit/s]")
    v.add_argument("--missing-id", type=_servo_id, action="append", default=[],
                   help="leave this ID off the chain (repeatable)")
    v.add_argument("--corrupt-after", type=_count, metavar="N",
                   help="damage the first reply after N received packets")
    v.add_argument("--overload-after", type=_count, metavar="N",
                   help="first servo reports OVERLOAD after N received packets")
    v.set_defaults(func=cmd_virtual_rig)


def cmd_play(args: argparse.Namespace) -> int:
    """``fps-qp play``."""
    rig = load_rig_config(args.rig)
    if args.rate is not None:
        check_rate(args.rate, rig, "--rate")
    try:
        result = play(args.run_dir, rig, port=args.port, rate_hz=args.rate, dry_run=args.dry_run)
    except KeyboardInterrupt as err:   # Ctrl-C, SIGTERM or SIGHUP before the stream began
        print(f"fps-qp play: {interruption_text(err)} while preparing the servos, before streaming",
              file=sys.stderr)
        return 1
    if result.completed:
        extra = f"; packets in {result.dry_run_path}" if result.dry_run_path else ""
        print(f"{result.message}; log {result.log_path}{extra}")
        return 0
    print(f"fps-qp play: {result.message}; log {result.log_path}", file=sys.stderr)
    return 1


def cmd_scan(args: argparse.Namespace) -> int:
    """``fps-qp rig scan``."""
    if args.timeout is not None and not args.timeout > 0:
        raise ConfigError("timeout", f"must be > 0, got {args.timeout}")
    found = scan_bus(args.port, args.baud, range(args.max_id + 1), args.timeout)
    total = 0
    for rate, ids in found.items():
        if ids:
            print(f"{rate} bit/s: ID {', '.join(map(str, ids))}")
            total += len(ids)
    rates = ", ".join(map(str, found))
    print(f"scan of {args.port}: {total} servo(s) answered (IDs 0..{args.max_id} at {rates} bit/s)")
    return 0


def cmd_set_id(args: argparse.Namespace) -> int:
    """``fps-qp rig set-id``."""
    set_servo_id(args.port, args.old_id, args.new_id, baud_rate=args.baud)
    print(f"servo {args.old_id} is now ID {args.new_id} on {args.port} (checked by PING)")
    return 0


def cmd_virtual_rig(args: argparse.Namespace, stop_event: threading.Event | None = None) -> int:
    """``fps-qp virtual-rig``: print the device path, serve until Ctrl-C (or SIGTERM).

    Args:
        args: Parsed arguments.
        stop_event: Set it to stop serving (for embedding and tests).
    """
    rig = VirtualRig(args.ids, args.baud, missing_ids=args.missing_id,
                     corrupt_after=args.corrupt_after, overload_after=args.overload_after)
    stop = threading.Event() if stop_event is None else stop_event
    previous: dict[signal.Signals, Any] = {}
    if threading.current_thread() is threading.main_thread():
        # Also when started in the background, where a shell leaves SIGINT ignored.
        for signum in (signal.SIGINT, signal.SIGTERM):
            previous[signum] = signal.signal(signum, lambda *_: stop.set())
    path = rig.start()
    try:
        present = [i for i in args.ids if i not in set(args.missing_id)]
        print(path, flush=True)
        print(f"virtual AX-12 chain, IDs {present} at {args.baud} bit/s; Ctrl-C to stop",
              file=sys.stderr, flush=True)
        while not stop.wait(0.2):
            pass
    except KeyboardInterrupt:
        pass
    finally:
        rig.stop()
        for signum, handler in previous.items():
            signal.signal(signum, handler)
    print(f"virtual rig on {path} stopped after {len(rig.received)} packet(s)", file=sys.stderr)
    return 0
