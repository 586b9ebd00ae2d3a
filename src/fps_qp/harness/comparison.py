"""``fps-qp compare``: run a spec's cells, resumably, and write runs.csv, summary.md, charts.

::

    from fps_qp.harness import compare, load_spec
    outcome = compare(load_spec("experiments/case_studies.yaml"), "experiments/results/case_studies")

Two stages: the spec's cells, then the controls of its FPS cells (their weights come from
the FPS runs). A run already in the output directory (``row.json`` or ``runs.csv``, same
key and repeat, status reached or failed) is not run again unless ``force``; runs that
ended in ``error`` (input the run rejected, or a bug) are.

One comparison at a time per output directory: ``compare`` holds an exclusive lock
(``fcntl.flock``) on ``OUT/.compare.lock`` while it runs, and a second one on the same
directory stops at once with a :class:`~fps_qp.errors.FpsQpError` naming the holder. The
kernel drops the lock when its holder dies, however it dies.
"""

from __future__ import annotations

import datetime as _dt
import fcntl
import json
import os
import socket
import sys
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from ..errors import FpsQpError
from .executors import DaskExecutor, Executor, LocalExecutor, default_jobs
from .machine import machine_info, versions
from .plan import Cell, RunTask, build_cells, control_cell, control_sources, tasks_for
from .records import (COMPLETE, load_sessions, write_text_atomically, read_row_json, read_runs_csv, run_columns, save_sessions,
                      write_row_json, write_runs_csv)
from .spec import CompareSpec
from .summary import fail_limit_excess, render_summary, undo_limit_failure

__all__ = ["compare", "CompareOutcome", "make_executor", "LOCK_NAME"]

LOCK_NAME = ".compare.lock"
"""The lock file of a comparison in its output directory (removed when it ends)."""


@dataclass
class CompareOutcome:
    """What a comparison did.

    Attributes:
        out_dir: The output directory.
        rows: The rows of ``runs.csv``.
        ran: Runs executed by this invocation.
        skipped: Runs found complete in ``out_dir`` and not run again.
        summary: Path of ``summary.md``.
        charts: The bar charts written.
    """

    out_dir: Path
    rows: list[dict[str, Any]]
    ran: int
    skipped: int
    summary: Path
    charts: list[Path] = field(default_factory=list)

    def count(self, status: str) -> int:
        return sum(r["status"] == status for r in self.rows)


def make_executor(kind: str, jobs: int | None, scheduler: str | None) -> Executor:
    """``local`` (a process pool of ``jobs``) or ``dask`` (the cluster at ``scheduler``)."""
    if kind == "dask":
        if not scheduler:
            from ..errors import ConfigError
            raise ConfigError("--scheduler", "--executor dask needs --scheduler ADDRESS (tcp://host:8786)")
        return DaskExecutor(scheduler)
    return LocalExecutor(jobs or default_jobs())


class _Progress:
    """A tqdm bar: done/total, failures so far, ETA (on stderr)."""

    def __init__(self, total: int, initial: int, name: str, enabled: bool) -> None:
        from tqdm import tqdm
        self.failed = 0
        self.errors = 0
        self.bar = tqdm(total=total, initial=initial, unit="run", desc=name, file=sys.stderr,
                        disable=not enabled, dynamic_ncols=True, smoothing=0.1)

    def grow(self, extra: int) -> None:
        self.bar.total += extra
        self.bar.refresh()

    def update(self, row: Mapping[str, Any]) -> None:
        if row["status"] == "failed":
            self.failed += 1
        elif row["status"] == "error":
            self.errors += 1
        self.bar.set_postfix_str(f"failed {self.failed}" + (f", errors {self.errors}" if self.errors else ""),
                                 refresh=False)
        self.bar.update(1)

    def close(self) -> None:
        self.bar.close()


def _existing(out_dir: Path, force: bool) -> dict[tuple[str, int], dict[str, Any]]:
    """Complete runs already in ``out_dir``, by (key, repeat)."""
    if force:
        return {}
    found: dict[tuple[str, int], dict[str, Any]] = {}
    csv_path = out_dir / "runs.csv"
    if csv_path.is_file():
        try:
            for row in read_runs_csv(csv_path):
                row = undo_limit_failure(row)   # the run's own outcome, not this spec's scoring
                if row.get("run_key") and row.get("status") in COMPLETE:
                    found[(row["run_key"], int(row["repeat"]))] = row
        except (OSError, ValueError, KeyError):
            pass  # an unreadable runs.csv: the row.json files still say what completed
    runs = out_dir / "runs"
    if runs.is_dir():
        for path in runs.glob("*/*/row.json"):
            row = read_row_json(path.parent)
            if row and row.get("status") in COMPLETE and row.get("run_key"):
                found[(row["run_key"], int(row["repeat"]))] = row
    return found


def compare(spec: CompareSpec, out_dir: str | Path | None = None, *, jobs: int | None = None,
            cli_overrides: Mapping[str, Any] | None = None, force: bool = False,
            executor: Executor | None = None, repeats: int | None = None,
            keep_trajectories: bool | None = None, progress: bool = False, command: str = "",
            charts: bool = True) -> CompareOutcome:
    """Run a comparison (module docstring).

    Args:
        spec: The validated spec.
        out_dir: Output directory; default ``runs/compare/<spec name>``.
        jobs: Runs at once for the local executor; default the spec's ``jobs``, else the cores.
        cli_overrides: ``--set`` overrides for every cell (may not touch a swept key).
        force: Re-run runs already present.
        executor: Where to run; default a :class:`LocalExecutor`.
        repeats: Overrides the spec's ``repeats``.
        keep_trajectories: Overrides the spec's ``keep_trajectories``.
        progress: Show a progress bar.
        command: The command line, recorded in ``summary.md``.
        charts: Write the bar charts.

    Raises:
        ConfigError: The spec's cells do not resolve to valid, runnable configs.
    """
    # Like `fps-qp run`, a default under runs/: the committed results in
    # experiments/results/ are written only when asked for by --out.
    out = Path(out_dir) if out_dir is not None else Path("runs") / "compare" / spec.name
    repeats = repeats or spec.repeats
    keep = spec.keep_trajectories if keep_trajectories is None else keep_trajectories
    cells = build_cells(spec, cli_overrides)
    out.mkdir(parents=True, exist_ok=True)
    with _OutputLock(out, command):
        own_executor = executor is None
        if executor is None:
            executor = LocalExecutor(jobs or spec.jobs or default_jobs())
        try:
            return _run_cells(spec, cells, out, executor, repeats, keep, force, progress, command, charts)
        finally:
            if own_executor:
                executor.close()


def _run_cells(spec: CompareSpec, cells: list[Cell], out: Path, executor: Executor, repeats: int, keep: bool,
               force: bool, progress: bool, command: str, charts: bool) -> CompareOutcome:
    """:func:`compare` once its output directory is locked: both stages, then the outputs."""
    session = _dt.datetime.now().strftime("%Y%m%dT%H%M%S")
    sessions = load_sessions(out)
    sessions[session] = {"machine": machine_info(), "versions": versions(), "jobs": executor.jobs,
                         "executor": executor.name, "command": command}
    save_sessions(out, sessions)

    results = _existing(out, force)
    before = set(results)
    stage1 = tasks_for(cells, spec, out, repeats, keep)
    todo = [t for t in stage1 if (t.key, t.repeat) not in results]
    n_controls = sum(len(control_sources(c, cells)) for c in spec.controls) * repeats
    bar = _Progress(len(stage1) + n_controls, len(stage1) - len(todo), spec.name, progress)
    recorder = _Recorder(session, results, bar)
    try:
        executor.run(todo, recorder.done)
        controls = _control_cells(spec, cells, results, repeats, bar)
        stage2 = tasks_for(controls, spec, out, repeats, keep)
        stage2_keys = {(t.key, t.repeat) for t in stage2}
        already = sum(k in results for k in stage2_keys)
        bar.grow(len(stage2) - n_controls)
        bar.bar.update(already)
        executor.run([t for t in stage2 if (t.key, t.repeat) not in results], recorder.done)
    finally:
        bar.close()

    rows, summary, chart_paths = _write_outputs(spec, out, _rows([*cells, *controls], results, repeats),
                                                sessions, command, repeats, charts)
    kept = sum((t.key, t.repeat) in before for t in [*stage1, *stage2])
    return CompareOutcome(out, rows, recorder.ran, kept, summary, chart_paths)


class _OutputLock:
    """``OUT/.compare.lock``, held exclusively (``fcntl.flock``) while a comparison runs.

    The file names its holder (pid, host, start, command) for the message a second
    comparison gets. The holder removes it before releasing the lock; whoever locked a file
    that was removed meanwhile opens the new one and tries again.
    """

    def __init__(self, out: Path, command: str) -> None:
        self.path = out / LOCK_NAME
        self.command = command
        self._fd: int | None = None

    def __enter__(self) -> "_OutputLock":
        while True:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = _lock_holder(fd)
                os.close(fd)
                raise FpsQpError(f"{self.path.parent} is in use by another fps-qp compare ({holder}); wait "
                                 "for it to finish, or write to another --out") from None
            try:
                current = os.stat(self.path).st_ino
            except FileNotFoundError:
                current = None
            if current == os.fstat(fd).st_ino:
                break
            os.close(fd)   # its holder removed it between our open and our lock: take the new one
        holder = {"pid": os.getpid(), "host": socket.gethostname(),
                  "started": _dt.datetime.now().isoformat(timespec="seconds"), "command": self.command}
        os.ftruncate(fd, 0)   # a lock file left by a holder that was killed
        os.write(fd, json.dumps(holder).encode())
        self._fd = fd
        return self

    def __exit__(self, *exc: object) -> None:
        if self._fd is None:
            return
        try:
            os.unlink(self.path)
        except OSError:
            pass
        os.close(self._fd)
        self._fd = None


def _lock_holder(fd: int) -> str:
    """The holder a lock file names, in words."""
    try:
        data = json.loads(os.pread(fd, 4096, 0).decode() or "{}")
    except (OSError, ValueError, UnicodeDecodeError):
        data = {}
    if not isinstance(data, dict) or "pid" not in data:
        return "holder unknown"
    command = f", {data['command']}" if data.get("command") else ""
    return f"pid {data['pid']} on {data.get('host', '?')}, started {data.get('started', '?')}{command}"


@dataclass
class _Recorder:
    """Takes each finished run's row: stamps it with its key, repeat and session, writes its
    ``row.json`` (so that an interrupted comparison resumes) and counts it."""

    session: str
    results: dict[tuple[str, int], dict[str, Any]]
    bar: _Progress
    ran: int = 0

    def done(self, task: RunTask, row: dict[str, Any]) -> None:
        self.ran += 1
        row = {**row, "run_key": task.key, "repeat": task.repeat, "session": self.session}
        write_row_json(Path(task.run_dir), row)
        self.results[(task.key, task.repeat)] = row
        self.bar.update(row)


def _control_cells(spec: CompareSpec, cells: list[Cell], results: Mapping[tuple[str, int], dict[str, Any]],
                   repeats: int, bar: _Progress) -> list[Cell]:
    """The controls of the FPS cells, each at the median final scale of its FPS runs."""
    controls: list[Cell] = []
    for control in spec.controls:
        for source in control_sources(control, cells):
            scales = [results[(source.key, r)].get("fps_final_scale") for r in range(1, repeats + 1)
                      if (source.key, r) in results]
            scales = [s for s in scales if s is not None]
            if not scales:
                warnings.warn(f"control {control.name!r} of {source.title}: its FPS runs recorded no final "
                              "scale (killed?); no control run", stacklevel=3)
                bar.grow(-repeats)
                continue
            controls.append(control_cell(spec, control, source, float(np.median(scales))))
    return controls


def _rows(cells: list[Cell], results: Mapping[tuple[str, int], dict[str, Any]], repeats: int) -> list[dict[str, Any]]:
    """One row of ``runs.csv`` per (cell, repeat) that has a result: the cell's labels, then the run's row."""
    rows = []
    for cell in cells:
        for repeat in range(1, repeats + 1):
            result = results.get((cell.key, repeat))
            if result is None:
                continue
            row = {"cell": cell.key, **cell.labels, "control": cell.control, "control_scale": cell.control_scale,
                   "repeat": repeat}
            row.update({k: v for k, v in result.items() if k not in row})
            row["run_dir"] = f"runs/{cell.key}/{repeat}"
            rows.append(row)
    return rows


def _write_outputs(spec: CompareSpec, out: Path, rows: list[dict[str, Any]], sessions: dict, command: str,
                   repeats: int, charts: bool) -> tuple[list[dict[str, Any]], Path, list[Path]]:
    """Write ``runs.csv``, ``summary.md`` and the charts; return the rows as ``runs.csv`` reads back."""
    columns = run_columns([a.name for a in spec.axes])
    if spec.limit_excess_fails:
        rows = [fail_limit_excess(r) for r in rows]
    write_runs_csv(out / "runs.csv", columns, rows)
    rows = read_runs_csv(out / "runs.csv")   # the summary is computed from what runs.csv says
    summary = out / "summary.md"
    write_text_atomically(summary, render_summary(spec, rows, sessions, command, repeats) + "\n")
    chart_paths: list[Path] = []
    if charts:
        from ..plots import plot_comparison
        chart_paths = plot_comparison(spec, rows, out)
    return rows, summary, chart_paths
