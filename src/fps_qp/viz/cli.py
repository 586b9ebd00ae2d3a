"""The ``fps-qp view`` and ``fps-qp live`` subcommands.

:func:`add_subcommands` registers them on the main parser. Nothing here imports viser when
the parser is built (``fps-qp --help`` works without the extra): each command does, and
without it stops with one line, exit code 2 (:func:`fps_qp.viz.require_viser`). Every input
problem (a missing run folder, a bad port or rate, a rig config that does not fit) is an
:class:`~fps_qp.errors.FpsQpError`: one line, exit code 2.
"""

from __future__ import annotations

import argparse
import math
import threading
from typing import Any

from ..errors import FpsQpError

__all__ = ["add_subcommands", "cmd_view", "cmd_live"]


def port_number(text: str | int, option: str = "--port") -> int:
    """A TCP port 0..65535 (0: any free one).

    Raises:
        FpsQpError: Not an integer in that range (one line, naming ``option``).
    """
    try:
        value = int(text)
    except (TypeError, ValueError):
        raise FpsQpError(f"{option}: not a port number: {str(text)[:40]!r}") from None
    if not 0 <= value <= 65535:
        raise FpsQpError(f"{option}: a port is 0..65535 (0: any free one), got {value}")
    return value


def positive(text: str | float | None, option: str, unit: str, zero: bool = False) -> float | None:
    """A finite number > 0 (>= 0 with ``zero``); None stays None.

    Raises:
        FpsQpError: Anything else (one line, naming ``option``).
    """
    if text is None:
        return None
    try:
        value = float(text)
    except (TypeError, ValueError):
        raise FpsQpError(f"{option}: not a number of {unit}: {str(text)[:40]!r}") from None
    if not (math.isfinite(value) and (value >= 0 if zero else value > 0)):
        raise FpsQpError(f"{option}: must be a finite number of {unit} {'>=' if zero else '>'} 0, got {text}")
    return value


def add_subcommands(subparsers: Any) -> None:
    """Register ``view`` and ``live`` on ``subparsers`` (what ``ArgumentParser.add_subparsers()`` returns)."""
    v = subparsers.add_parser(
        "view", help="replay a run in the browser (needs the viz extra)",
        description="Serve a run folder in the browser: the robot, the obstacles to scale, the planned path, the "
                    "tip trace and the goal, a time slider with play/pause, and the joint angles, tip error, minimum "
                    "clearance and FPS weights against time. Prints the URL; Ctrl-C stops.")
    v.add_argument("run_dir", metavar="RUN_DIR", help="a folder written by fps-qp run")
    v.add_argument("--port", default="8080", help="TCP port to serve on (default 8080; 0: any free one; "
                                                             "a port in use: the next free one)")
    v.add_argument("--host", default="127.0.0.1", help="address to listen on (default 127.0.0.1: this machine only)")
    v.add_argument("--at", metavar="SECONDS", default=None,
                   help="start the replay at this time of the run [s] (default: its start)")
    v.add_argument("--save", metavar="FILE", help="write viser's recording of the replay to FILE (.viser), which "
                                                  "viser's static client plays back, and exit")
    v.add_argument("--capsules", action="store_true", help="draw the links as capsules even when the URDF has meshes")
    v.set_defaults(func=cmd_view)

    p = subparsers.add_parser(
        "live", help="drive the Controller in the browser by dragging a target (needs the viz extra)",
        description="Run the config's Controller in real time toward a target you drag in the browser: obstacles, "
                    "limits, dampers and FPS active; the side panel shows the error, clearance, active constraints "
                    "and weights. With --rig each tick goes to the AX-12s and the positions read back close the "
                    "loop. Prints the URL; Ctrl-C stops.")
    p.add_argument("config", metavar="CONFIG", help="experiment YAML (its robot, scene, tasks, limits, method)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override a config key, value parsed as YAML (repeatable)")
    p.add_argument("--port", default="8080", help="TCP port to serve on (default 8080; 0: any free one; "
                                                             "a port in use: the next free one)")
    p.add_argument("--host", default="127.0.0.1", help="address to listen on (default 127.0.0.1: this machine only)")
    p.add_argument("--rate", default="50", metavar="HZ",
                   help="control rate [Hz], one Controller tick per period (default 50)")
    p.add_argument("--duration", default=None, metavar="SECONDS",
                   help="stop after this long [s] (default: until Ctrl-C)")
    p.add_argument("--tick-log", metavar="FILE", help="write one CSV row per tick (times, lateness, error, clearance)")
    p.add_argument("--rig", metavar="RIG_YAML", help="stream every tick to the AX-12 rig of this config "
                                                       "(its joints must match the config's)")
    p.add_argument("--port-serial", metavar="DEVICE", help="serial device of the rig; overrides the rig config's port")
    p.add_argument("--capsules", action="store_true", help="draw the links as capsules even when the URDF has meshes")
    p.set_defaults(func=cmd_live)


def cmd_view(args: argparse.Namespace, stop: threading.Event | None = None) -> int:
    """``fps-qp view``: serve until Ctrl-C (or ``stop``); with ``--save``, write the recording and exit."""
    from .replay import Replay

    port = port_number(args.port)
    at = positive(args.at, "--at", "seconds", zero=True)
    replay = Replay(args.run_dir, port=port, host=args.host, meshes=not args.capsules)
    try:
        if args.save:
            path = replay.save(args.save)
            print(f"wrote {path}: viser's recording of {args.run_dir} (play it with viser's static client, "
                  f"index.html?playbackPath={path.name})")
            return 0
        if at is not None:
            replay.show(replay.data.index_at(at))
            replay.slider.value = float(replay.data.record.t[replay.index])
        print(f"fps-qp view: {replay.data.title} at {replay.url} (Ctrl-C stops)", flush=True)
        _wait(stop)
    finally:
        replay.close()
    return 0


def cmd_live(args: argparse.Namespace, stop: threading.Event | None = None) -> int:
    """``fps-qp live``: run the Controller until Ctrl-C, ``--duration`` or ``stop``."""
    from ..config import load_config
    from .live import LiveSession

    port, rate = port_number(args.port), positive(args.rate, "--rate", "Hz")
    duration = positive(args.duration, "--duration", "seconds")
    if args.port_serial and not args.rig:
        raise FpsQpError("--port-serial: give --rig RIG.yaml too (the rig's IDs, limits and speed)")
    config = load_config(args.config, args.set or [])
    session = LiveSession(config, port=port, host=args.host, rate_hz=rate, meshes=not args.capsules,
                          rig=args.rig, serial_port=args.port_serial, tick_log=args.tick_log)
    try:
        session.prepare()        # a rig that cannot be opened stops here, before the URL
        print(f"fps-qp live: {session.title} at {session.url}, {rate:g} Hz (Ctrl-C stops)", flush=True)
        summary = session.run(duration_s=duration, stop=stop)
    finally:
        session.close()
    print(summary.line(), flush=True)
    return 0 if summary.ok else 1


def _wait(stop: threading.Event | None) -> None:
    """Until Ctrl-C (the way a viewer is meant to stop: not an error) or ``stop`` is set."""
    event = stop or threading.Event()
    try:
        while not event.wait(0.5):
            pass
    except KeyboardInterrupt:
        pass
