"""The result of one run and its files: ``result.json``, ``trajectory.csv``, ``path.csv``.

This module owns the result schema. ``fps-qp run``, :func:`fps_qp.run` and the comparison
harness all write a run through :meth:`RunResult.write`.
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .task_space import TaskSpace

__all__ = ["RunResult", "REASON_CODES", "SCHEMA_VERSION"]

SCHEMA_VERSION = 1
REASON_CODES = ("budget", "collision", "self_collision", "non_finite", "solver_failed", "goal_unreachable",
                "goal_in_obstacle", "start_in_collision", "planner_stalled", "no_path")


@dataclass
class RunResult:
    """The outcome of one run, as written to ``result.json`` (plus the arrays)."""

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
    fps_weight_changes: list[tuple[int, int, float]] = field(default_factory=list, repr=False)
    iterations_per_waypoint: list[int] = field(default_factory=list, repr=False)
    task_space: str = "planar"
    final_orientation_error_rad: float | None = None

    @property
    def reached(self) -> bool:
        return self.status == "reached"

    def to_json(self) -> dict[str, Any]:
        """The ``result.json`` document (schema version 1): finite numbers or null only."""
        per_wp = np.asarray(self.iterations_per_waypoint, dtype=float)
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
            "fps": {"weight_changes": len(self.fps_weight_changes),
                    "final_scale": self.fps_weight_changes[-1][2] if self.fps_weight_changes else 1.0}
            if self.method == "fps" else None,
            "config": self.config,
        }
        return _finite(doc)

    def write(self, out_dir: str | Path) -> Path:
        """Write ``result.json``, ``trajectory.csv`` and ``path.csv`` (and ``fps_weights.csv``).

        What an earlier run left in the directory (its figures, FPS weights, rig log) is
        removed first, so that nothing in it describes another run.
        """
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        from .plots import RUN_FIGURES, RUN_FIGURES_3D
        from .rig.player import LOG_NAME, PLOT_NAME
        for name in ("fps_weights.csv", *RUN_FIGURES, *RUN_FIGURES_3D, LOG_NAME, PLOT_NAME):
            (out / name).unlink(missing_ok=True)
        (out / "result.json").write_text(json.dumps(self.to_json(), indent=2, allow_nan=False) + "\n")
        task = TaskSpace(self.task_space)
        with open(out / "trajectory.csv", "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["iteration", "t", "waypoint", *self.joint_names, *task.columns])
            for k, (q, tip, wp) in enumerate(zip(self.trajectory_q, self.trajectory_tip, self.trajectory_waypoint)):
                w.writerow([k, repr(k * self.dt), int(wp), *map(repr, map(float, q)),
                            *map(repr, map(float, tip[:task.width]))])
        with open(out / "path.csv", "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(task.path_columns)
            for p in self.path:
                w.writerow([repr(float(v)) for v in p[:task.width]])
        if self.method == "fps":
            with open(out / "fps_weights.csv", "w", newline="") as fh:
                w = csv.writer(fh)
                w.writerow(["iteration", "waypoint", "scale"])
                w.writerows([[i, wp, repr(s)] for i, wp, s in self.fps_weight_changes])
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
