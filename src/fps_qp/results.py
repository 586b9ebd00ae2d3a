"""The result of one run and its folder: ``result.json``, ``trajectory.csv``, ``path.csv``.

This module owns the result schema; the names of the files in a run folder and the rules
of writing one live in :mod:`fps_qp.run_folder` and are re-exported here. ``fps-qp run``,
:func:`fps_qp.run` and the comparison harness all write a run through
:meth:`RunResult.write`; the figures (and anyone else) read one back through
:func:`read_run`. It imports neither the rig (pyserial) nor matplotlib: the figures and the
rig import the file names from here, not the reverse.

A run folder:

* ``result.json``: :meth:`RunResult.to_json` (schema version :data:`SCHEMA_VERSION`);
* ``trajectory.csv``: ``iteration, t, waypoint``, one column per joint [rad], then the
  task's stored values (``ee_x, ee_y`` planar; ``ee_z`` in 3-D; ``ee_qx..ee_qw`` for a pose);
* ``path.csv``: the planned waypoints, the same task columns without ``ee_``;
* ``fps_weights.csv``: ``iteration, waypoint, scale`` of each FPS weight change, for a run
  with an FPS scheduler only;
* ``.fps-qp-files`` (:data:`MANIFEST`): the names of the files fps-qp wrote there (these,
  the figures, the rig's log), one a line.

Writing (:func:`~fps_qp.run_folder.write_files`) never leaves a file that claims more than the
others hold, and removes only what an earlier fps-qp run wrote.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import FpsQpError
from .run_folder import (DERIVED_FILES, FPS_WEIGHTS_CSV, MANIFEST, PATH_CSV, RESULT_JSON, RIG_LOG_CSV,
                         RIG_PLOT_PNG, RUN_FIGURES, RUN_FIGURES_3D, RUN_FILES, TRAJECTORY_CSV, OutputError,
                         check_output_dir, is_folder_name, named_folder, record_files, write_files,
                         written_files)
from .task_space import TaskSpace

__all__ = [
    "RunResult", "RunRecord", "read_run", "REASON_CODES", "SCHEMA_VERSION",
    "RESULT_JSON", "TRAJECTORY_CSV", "PATH_CSV", "FPS_WEIGHTS_CSV", "RUN_FIGURES", "RUN_FIGURES_3D",
    "RIG_LOG_CSV", "RIG_PLOT_PNG", "DERIVED_FILES", "RUN_FILES", "MANIFEST", "OutputError",
    "write_files", "record_files", "written_files", "check_output_dir", "named_folder", "is_folder_name",
]

SCHEMA_VERSION = 1
REASON_CODES = ("budget", "collision", "self_collision", "non_finite", "solver_failed", "goal_unreachable",
                "goal_in_obstacle", "start_in_collision", "planner_stalled", "no_path")

@dataclass
class RunResult:
    """The outcome of one run, as written to ``result.json`` (plus the arrays).

    ``fps_weight_changes`` is None for a run without an FPS scheduler, else the list
    (possibly empty) of its ``(iteration, waypoint, scale)`` changes: it alone decides whether
    ``fps_weights.csv`` and the ``"fps"`` block of ``result.json`` are written.
    """

    status: str
    reason: str | None
    reason_code: str | None
    method: str
    solver: str
    joint_names: list[str]
    iterations: int
    waypoints: int
    waypoints_reached: int
    wall_time_s: float
    final_error_m: float
    min_clearance_m: float | None
    max_joint_limit_excess_rad: float
    config: dict
    trajectory_q: np.ndarray = field(repr=False)
    trajectory_tip: np.ndarray = field(repr=False)
    trajectory_waypoint: np.ndarray = field(repr=False)
    path: np.ndarray = field(repr=False)
    dt: float = 0.01
    fps_weight_changes: list[tuple[int, int, float]] | None = field(default=None, repr=False)
    iterations_per_waypoint: list[int] = field(default_factory=list, repr=False)
    task_space: str = "planar"
    final_orientation_error_rad: float | None = None

    @property
    def reached(self) -> bool:
        return self.status == "reached"

    def to_json(self) -> dict[str, Any]:
        """The ``result.json`` document (schema version 1): finite numbers or null only."""
        per_wp = np.asarray(self.iterations_per_waypoint, dtype=float)
        changes = self.fps_weight_changes
        doc = {
            "schema_version": SCHEMA_VERSION,
            "status": self.status,
            "reason": self.reason,
            "reason_code": self.reason_code,
            "method": self.method,
            "solver": self.solver,
            "task_space": self.task_space,
            "joint_names": self.joint_names,
            "iterations": self.iterations,
            "waypoints": self.waypoints,
            "waypoints_reached": self.waypoints_reached,
            "wall_time_s": self.wall_time_s,
            "time_per_iteration_s": self.wall_time_s / self.iterations if self.iterations else None,
            "final_error_m": self.final_error_m,
            "final_orientation_error_rad": self.final_orientation_error_rad,
            "min_clearance_m": self.min_clearance_m,
            "max_joint_limit_excess_rad": self.max_joint_limit_excess_rad,
            "iterations_per_waypoint": {
                "median": float(np.median(per_wp)) if per_wp.size else None,
                "max": float(per_wp.max()) if per_wp.size else None,
            },
            "fps": None if changes is None else {"weight_changes": len(changes),
                                                 "final_scale": changes[-1][2] if changes else 1.0},
            "config": self.config,
        }
        return _finite(doc)

    def write(self, out_dir: str | Path, *, trajectory: bool = True) -> Path:
        """Write the run folder (module docstring) through :func:`write_files` and return its path.

        Files of an earlier fps-qp run in the folder that this run does not write (its
        trajectory, FPS weights, figures, rig log; listed in :data:`MANIFEST`) are removed,
        so that nothing in it describes another run; files fps-qp did not write stay.

        Args:
            out_dir: The run folder; created when missing.
            trajectory: Write ``trajectory.csv`` (a comparison may leave it out: it takes
                hundreds of MB for a run that spends its whole budget).

        Raises:
            OutputError: A file cannot be written; the folder is left as it was.
        """
        out = Path(out_dir)
        task = TaskSpace(self.task_space)
        writers: dict[str, Callable[[Path], None]] = {}
        if trajectory:
            header = ["iteration", "t", "waypoint", *self.joint_names, *task.columns]
            rows = ([k, repr(k * self.dt), int(wp), *_reprs(q), *_reprs(tip[:task.width])]
                    for k, (q, tip, wp) in enumerate(zip(self.trajectory_q, self.trajectory_tip,
                                                         self.trajectory_waypoint)))
            writers[TRAJECTORY_CSV] = lambda path: _write_csv(path, header, rows)
        writers[PATH_CSV] = lambda path: _write_csv(path, task.path_columns,
                                                    (_reprs(p[:task.width]) for p in self.path))
        if self.fps_weight_changes is not None:
            writers[FPS_WEIGHTS_CSV] = lambda path: _write_csv(
                path, ["iteration", "waypoint", "scale"], ([i, wp, repr(s)] for i, wp, s in self.fps_weight_changes))
        text = json.dumps(self.to_json(), indent=2, allow_nan=False) + "\n"
        writers[RESULT_JSON] = lambda path: path.write_text(text)
        try:
            write_files(out, writers, new_run=True)
        except OutputError as err:
            raise OutputError(err.path, f"{err.why}; the run finished ({self.status}) but none of its files "
                              "were kept") from err
        return out

    def summary(self) -> str:
        """One line for the terminal."""
        head = (f"{self.status}: {self.method}/{self.solver}, {self.iterations} iterations, "
                f"{self.waypoints_reached}/{self.waypoints} waypoints, {self.wall_time_s:.3f} s, "
                f"final error {self.final_error_m * 1000:.2f} mm")
        if self.min_clearance_m is not None:
            clear = self.min_clearance_m * 1000
            head += f", min clearance {clear:.2f} mm" if abs(clear) >= 0.01 else f", min clearance {clear * 1000:.1f} um"
        if self.final_orientation_error_rad is not None:
            head = head.replace(" mm,", f" mm / {math.degrees(self.final_orientation_error_rad):.2f} deg,", 1)
        return head + (f" ({self.reason_code}: {self.reason})" if self.reason_code else "")


@dataclass(frozen=True)
class RunRecord:
    """A run folder read back by :func:`read_run`: the ``result.json`` document and the arrays.

    Attributes:
        directory: The run folder.
        doc: The ``result.json`` document (:meth:`RunResult.to_json`).
        t: Time of each stored iteration [s], shape (k,).
        waypoint: Index of the waypoint each iteration tracked, shape (k,).
        q: Joint angles [rad], shape (k, n), columns in ``joint_names`` order.
        tip: The task's stored values per iteration, shape (k, w): tip position [m]
            (2 planar, 3 in 3-D), then the quaternion ``(x, y, z, w)`` for a pose.
        path: The planned waypoints, shape (p, w), same columns as ``tip``.
        fps_weights: ``(iteration, waypoint, scale)`` per FPS weight change, shape (c, 3);
            None for a run without an FPS scheduler.
    """

    directory: Path
    doc: dict[str, Any]
    t: np.ndarray
    waypoint: np.ndarray
    q: np.ndarray
    tip: np.ndarray
    path: np.ndarray
    fps_weights: np.ndarray | None

    @property
    def joint_names(self) -> list[str]:
        return list(self.doc["joint_names"])

    @property
    def task_space(self) -> TaskSpace:
        return TaskSpace(self.doc.get("task_space", "planar"))

    @property
    def dim(self) -> int:
        """Coordinates of the tip position: 2 planar, 3 otherwise."""
        return len(self.task_space.rows)

    @property
    def tip_position(self) -> np.ndarray:
        """Tip position per iteration [m], shape (k, dim)."""
        return self.tip[:, :self.dim]

    @property
    def path_position(self) -> np.ndarray:
        """Waypoint positions [m], shape (p, dim)."""
        return self.path[:, :self.dim]


def read_run(run_dir: str | Path, *, trajectory: bool = True) -> RunRecord:
    """Read a run folder written by :meth:`RunResult.write`.

    Args:
        run_dir: The folder.
        trajectory: Require ``trajectory.csv``; when False and it is missing (a comparison
            run without ``--keep-trajectories``) the trajectory arrays are empty.

    Raises:
        FpsQpError: No ``result.json``, a schema version this code does not read, or a
            required ``trajectory.csv`` missing.
    """
    run_dir = Path(run_dir)
    result_path = run_dir / RESULT_JSON
    if not result_path.is_file():
        raise FpsQpError(f"{run_dir}: no {RESULT_JSON} (is this a run directory?)")
    doc = json.loads(result_path.read_text())
    if doc.get("schema_version") != SCHEMA_VERSION:
        raise FpsQpError(f"{result_path}: schema version {doc.get('schema_version')!r}, this fps-qp reads "
                         f"version {SCHEMA_VERSION}")
    task = TaskSpace(doc.get("task_space", "planar"))
    joints = list(doc["joint_names"])
    traj_path = run_dir / TRAJECTORY_CSV
    if traj_path.is_file():
        traj = _read_csv(traj_path, ["t", "waypoint", *joints, *task.columns])
    elif trajectory:
        raise FpsQpError(f"{run_dir}: no {TRAJECTORY_CSV} (a compare run without --keep-trajectories?)")
    else:
        traj = np.zeros((0, 2 + len(joints) + task.width))
    path_file, fps_file = run_dir / PATH_CSV, run_dir / FPS_WEIGHTS_CSV
    path = _read_csv(path_file, task.path_columns) if path_file.is_file() else np.zeros((0, task.width))
    fps = _read_csv(fps_file, ["iteration", "waypoint", "scale"]) if fps_file.is_file() else None
    n = len(joints)
    return RunRecord(directory=run_dir, doc=doc, t=traj[:, 0], waypoint=traj[:, 1].astype(int),
                     q=traj[:, 2:2 + n], tip=traj[:, 2 + n:], path=path, fps_weights=fps)


def _reprs(values: Iterable[float]) -> list[str]:
    """Each value at full precision: ``float(repr(x)) == x``."""
    return [repr(float(v)) for v in values]


def _write_csv(path: Path, header: list[str], rows: Iterable[list]) -> None:
    with open(path, "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(header)
        writer.writerows(rows)


def _read_csv(path: Path, columns: list[str]) -> np.ndarray:
    """The named columns of a CSV file of numbers, in that order, shape (rows, len(columns))."""
    with open(path, newline="") as fh:
        reader = csv.reader(fh)
        header = next(reader, [])
        missing = [c for c in columns if c not in header]
        if missing:
            raise FpsQpError(f"{path}: no column {', '.join(missing)} (header: {', '.join(header)})")
        index = [header.index(c) for c in columns]
        data = [[float(row[i]) for i in index] for row in reader if row]
    return np.array(data, dtype=float).reshape(-1, len(columns))


def _finite(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    if isinstance(obj, (float, np.floating)):
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, np.integer):
        return int(obj)
    return obj
