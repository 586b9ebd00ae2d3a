"""``fps-qp compare``: the command line of the comparison harness."""

from __future__ import annotations

import argparse
import shlex

__all__ = ["add_subcommands"]


def _cmd_compare(args: argparse.Namespace) -> int:
    from ..config import parse_overrides
    from ..errors import ConfigError
    from ..results import check_output_dir, named_folder
    from .comparison import compare, make_executor
    from .spec import MAX_JOBS, MAX_REPEATS, load_spec

    spec = load_spec(args.spec)
    for option, value, most in (("--jobs", args.jobs, MAX_JOBS), ("--repeats", args.repeats, MAX_REPEATS)):
        if value is not None and not 1 <= value <= most:
            raise ConfigError(option, f"must be in 1..{most:,}, got {value}")
    if args.executor == "local" and args.scheduler:
        raise ConfigError("--scheduler", "only with --executor dask")
    overrides = parse_overrides(args.set or [])
    if args.out is not None:
        out = check_output_dir(args.out, "--out")
    else:   # spec validation made the name one folder name
        out = check_output_dir(named_folder("runs/compare", spec.name, f"spec {args.spec}"), "results folder")
    executor = make_executor(args.executor, args.jobs or spec.jobs, args.scheduler)
    command = _command_line(args)
    try:
        outcome = compare(spec, out, cli_overrides=overrides, force=args.force, executor=executor,
                          repeats=args.repeats, keep_trajectories=args.keep_trajectories or None,
                          progress=not args.quiet, command=command, charts=not args.no_charts)
    finally:
        executor.close()
    errors = outcome.count("error")
    print(f"{len(outcome.rows)} rows ({outcome.count('reached')} reached, {outcome.count('failed')} failed"
          + (f", {errors} errors" if errors else "") + f"); ran {outcome.ran}, kept {outcome.skipped} from "
          f"before -> {outcome.summary}")
    return 1 if errors else 0


def _command_line(args: argparse.Namespace) -> str:
    """The invocation, rebuilt from the parsed arguments (for summary.md)."""
    parts = ["fps-qp", "compare", args.spec]
    for name in ("out", "jobs", "repeats"):
        if getattr(args, name) is not None:
            parts += [f"--{name}", str(getattr(args, name))]
    for item in args.set or []:
        parts += ["--set", item]
    if args.executor != "local":
        parts += ["--executor", args.executor, "--scheduler", str(args.scheduler)]
    parts += [f"--{flag.replace('_', '-')}" for flag in ("force", "keep_trajectories", "no_charts")
              if getattr(args, flag)]
    return " ".join(shlex.quote(p) for p in parts)


def add_subcommands(subparsers) -> None:
    """Register ``compare`` on the ``fps-qp`` parser."""
    p = subparsers.add_parser(
        "compare", help="run a comparison spec (methods x arms x d0 ...) and tabulate it",
        description="Run every cell of a comparison spec, each run in its own process under a wall-time "
                    "budget; write runs.csv, summary.md and bar charts. Runs already in the output "
                    "directory are kept (resumable) unless --force.")
    p.add_argument("spec", help="comparison spec (YAML)")
    p.add_argument("--out", help="output directory (default runs/compare/<spec name>)")
    p.add_argument("--jobs", type=int, default=None,
                   help="runs at once (default: the spec's jobs, else the number of cores)")
    p.add_argument("--repeats", type=int, default=None, help="repeats per cell (default: the spec's)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override a config key in every cell, value parsed as YAML (repeatable)")
    p.add_argument("--force", action="store_true", help="re-run runs already in the output directory")
    p.add_argument("--executor", choices=("local", "dask"), default="local",
                   help="local process pool (default) or a Dask distributed cluster")
    p.add_argument("--scheduler", metavar="ADDRESS", help="Dask scheduler address, with --executor dask")
    p.add_argument("--keep-trajectories", action="store_true", help="keep each run's trajectory.csv")
    p.add_argument("--no-charts", action="store_true", help="skip the bar charts")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_compare)
