"""``runs.csv``, the per-run ``row.json`` and ``sessions.json`` of a comparison directory.

``runs.csv`` has one row per (cell, repeat): the cell's axis values, ``control`` (the
control's name or empty), ``repeat``, the run's outcome and metrics, and where its files
are. ``row.json`` beside each run's ``result.json`` holds the same fields, so that an
interrupted comparison resumes from what completed. ``sessions.json`` records each
invocation: when, on what machine, with how many runs at once.
"""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path
from typing import Any, Iterable, Mapping

from .worker import RESULT_FIELDS

__all__ = ["run_columns", "write_runs_csv", "read_runs_csv", "read_row_json", "write_row_json",
           "load_sessions", "save_sessions", "FLOAT_FIELDS", "INT_FIELDS", "COMPLETE"]

COMPLETE = ("reached", "failed")   # statuses that count as done on resume
INT_FIELDS = ("repeat", "iterations", "waypoints", "waypoints_reached", "fps_weight_changes")
FLOAT_FIELDS = ("wall_time_s", "time_per_iteration_s", "final_error_m", "min_clearance_m",
                "max_joint_limit_excess_rad", "iterations_per_waypoint_median", "iterations_per_waypoint_max",
                "fps_final_scale", "control_scale", "process_time_s", "cpu_time_s")


def run_columns(axis_names: Iterable[str]) -> list[str]:
    """The columns of ``runs.csv`` for a spec with these axes."""
    return ["cell", *axis_names, "control", "control_scale", "repeat", *RESULT_FIELDS, "run_key", "run_dir",
            "session"]


def _text(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else ""
    return str(value)


def write_text_atomically(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file renamed into place: a reader (or a
    full disk) never leaves a half-written file in place of a whole one."""
    tmp = path.with_name(path.name + ".tmp")
    try:
        tmp.write_text(text)
        tmp.replace(path)
    finally:
        tmp.unlink(missing_ok=True)


def write_runs_csv(path: Path, columns: list[str], rows: list[Mapping[str, Any]]) -> None:
    """Write ``runs.csv`` (atomically)."""
    out = io.StringIO(newline="")
    writer = csv.writer(out)
    writer.writerow(columns)
    for row in rows:
        writer.writerow([_text(row.get(c)) for c in columns])
    write_text_atomically(path, out.getvalue())


def _parse(key: str, text: str) -> Any:
    if text == "":
        return None
    if key in INT_FIELDS:
        return int(float(text))
    if key in FLOAT_FIELDS:
        return float(text)
    return text


def read_runs_csv(path: Path) -> list[dict[str, Any]]:
    """The rows of a ``runs.csv``, numbers parsed, empty cells as None."""
    with open(path, newline="") as fh:
        return [{k: _parse(k, v) for k, v in row.items()} for row in csv.DictReader(fh)]


def write_row_json(run_dir: Path, row: Mapping[str, Any]) -> None:
    run_dir.mkdir(parents=True, exist_ok=True)
    write_text_atomically(run_dir / "row.json", json.dumps(dict(row), indent=1) + "\n")


def read_row_json(run_dir: Path) -> dict[str, Any] | None:
    try:
        return json.loads((run_dir / "row.json").read_text())
    except (OSError, ValueError):
        return None


def load_sessions(out_dir: Path) -> dict[str, Any]:
    try:
        return json.loads((out_dir / "sessions.json").read_text())
    except (OSError, ValueError):
        return {}


def save_sessions(out_dir: Path, sessions: Mapping[str, Any]) -> None:
    write_text_atomically(out_dir / "sessions.json", json.dumps(dict(sessions), indent=1) + "\n")
