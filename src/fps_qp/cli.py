"""The ``fps-qp`` command line.

Exit codes (README "Exit codes and failure reasons"): 0 the run reached its goal (or the
command succeeded); 1 a run that failed for a reason found from the geometry or in the loop
(``result.json`` written); 2 input rejected, or the output folder unusable, before anything
ran, or a run whose files could not be written (one line on stderr, no run left written).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .errors import FpsQpError

__all__ = ["main", "build_parser"]


def _cmd_run(args: argparse.Namespace) -> int:
    from .config import load_config
    from .results import OutputError, check_output_dir, named_folder
    from .runner import run

    config = load_config(args.config, args.set or [])
    if args.out is not None:
        out = check_output_dir(args.out, "--out")
    else:
        out = check_output_dir(named_folder("runs", config.name, f"config file {args.config}"), "run folder")
    result = run(config, out_dir=out, progress=not args.quiet)
    if args.plots:
        from .plots import plot_run
        try:
            plot_run(out)
        except OutputError as err:
            raise OutputError(err.path, f"{err.why} (the run's own files are complete: {result.summary()})") from err
    print(f"{result.summary()} -> {out}")
    return 0 if result.reached else 1


def _cmd_urdf(args: argparse.Namespace) -> int:
    from .urdf import planar_chain_urdf

    try:
        text = planar_chain_urdf(args.links, args.link_length, args.limit_deg, args.name)
    except ValueError as err:
        raise FpsQpError(str(err)) from err
    if args.output in (None, "-"):
        sys.stdout.write(text)
    else:
        try:
            Path(args.output).write_text(text)
        except OSError as err:
            raise FpsQpError(f"-o {args.output}: cannot be written ({err.strerror or err})") from err
        print(f"wrote {args.output}: {args.links} links of {args.link_length} m, limits +/-{args.limit_deg} deg")
    return 0


def _cmd_keys(args: argparse.Namespace) -> int:
    from .config import describe_keys

    print("| key | default | unit | meaning |")
    print("|---|---|---|---|")
    for key, default, unit, doc in describe_keys():
        print(f"| `{key}` | `{default}` | {unit} | {doc} |")
    return 0


def _cmd_solvers(args: argparse.Namespace) -> int:
    from .methods.solvers import CLOSED_FORM, available_solvers

    print("\n".join([CLOSED_FORM, *available_solvers()]))
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand."""
    parser = argparse.ArgumentParser(
        prog="fps-qp",
        description="Inverse kinematics of redundant arms: weighted multi-task QP (Eq. 19), FPS scheduling, "
                    "potential-field and A* planning, Dynamixel AX-12 output.",
        epilog="Exit codes: 0 reached, 1 the run failed (result.json says why), 2 input rejected or the output "
               "not writable (one line, no run written).")
    from . import __version__
    parser.add_argument("--version", action="version", version=f"fps-qp {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("run", help="run one experiment config")
    p.add_argument("config", help="experiment YAML")
    p.add_argument("--out", help="output directory (default runs/<config name>)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override a config key, value parsed as YAML (repeatable)")
    p.add_argument("--plots", action="store_true", help="also write the figures")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_run)

    p = sub.add_parser("urdf", help="write the URDF of a planar chain")
    p.add_argument("--links", type=int, required=True, help="number of links (= revolute joints about z)")
    p.add_argument("--link-length", type=float, required=True, help="[m]")
    p.add_argument("--limit-deg", type=float, default=100.0, help="symmetric joint limit [deg]")
    p.add_argument("--name", default=None, help="the robot's name in the URDF (default planar_<links>link)")
    p.add_argument("-o", "--output", default=None, help="file (default stdout)")
    p.set_defaults(func=_cmd_urdf)

    p = sub.add_parser("config-keys", help="print every config key with its default and unit (markdown)",
                       description="Print every config key with its default, unit, meaning and choices, as the "
                                   "markdown table of experiments/README.md.")
    p.set_defaults(func=_cmd_keys)
    p = sub.add_parser("solvers", help="list the solver names controller.solver accepts here",
                       description="List the solver names controller.solver accepts on this machine: closed-form "
                                   "(Eq. 22) and the installed qpsolvers backends (Eq. 19 as a QP).")
    p.set_defaults(func=_cmd_solvers)

    for module in ("harness.cli", "plots", "rig.cli", "viz.cli"):
        try:
            mod = __import__(f"fps_qp.{module}", fromlist=["add_subcommands"])
        except ImportError:
            continue
        if hasattr(mod, "add_subcommands"):
            mod.add_subcommands(sub)
    return parser


_MESSAGE_CHARS = 2000


def _one_line(message: str) -> str:
    """The message with newlines and other unprintable characters escaped, and at most
    2000 characters: one line, always."""
    if len(message) > _MESSAGE_CHARS:
        message = message[:_MESSAGE_CHARS - 3] + "..."
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in message)


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``fps-qp`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except FpsQpError as err:
        print(f"fps-qp: error: {_one_line(str(err))}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("fps-qp: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
