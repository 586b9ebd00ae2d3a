"""One run of a comparison, as its own process executes it.

:func:`execute_task` rebuilds the config, calls :func:`fps_qp.run` (the code path of
``fps-qp run``), writes the run's files through :meth:`fps_qp.results.RunResult.write` (the
writer of ``fps-qp run``; ``trajectory.csv`` only when the spec keeps trajectories) and
returns its ``runs.csv`` fields. It never raises: input the run rejects becomes a row with
status ``error``.

``python -m fps_qp.harness.worker`` reads one task (JSON) on stdin and prints its row
(JSON) on stdout: how Dask workers run a task in a process they can kill.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
import traceback
from pathlib import Path
from typing import Any

from ..config import config_from_dict
from ..errors import FpsQpError
from ..results import RunResult
from ..runner import run
from .plan import RunTask

__all__ = ["execute_task", "row_from_result", "killed_row", "error_row", "redirect_output", "RESULT_FIELDS"]

RESULT_FIELDS = (
    "status", "reason_code", "reason", "iterations", "waypoints", "waypoints_reached", "wall_time_s",
    "time_per_iteration_s", "final_error_m", "min_clearance_m", "max_joint_limit_excess_rad",
    "iterations_per_waypoint_median", "iterations_per_waypoint_max", "fps_weight_changes",
    "fps_final_scale", "q_final_rad", "process_time_s", "cpu_time_s",
)


def row_from_result(result: RunResult) -> dict[str, Any]:
    """The ``runs.csv`` fields of one run, from its ``result.json`` document."""
    doc = result.to_json()
    fps = doc.get("fps") or {}
    per_wp = doc.get("iterations_per_waypoint") or {}
    q_final = result.trajectory_q[-1] if len(result.trajectory_q) else []
    return {
        "status": doc["status"], "reason_code": doc["reason_code"], "reason": doc["reason"],
        "iterations": doc["iterations"], "waypoints": doc["waypoints"],
        "waypoints_reached": doc["waypoints_reached"], "wall_time_s": doc["wall_time_s"],
        "time_per_iteration_s": doc["time_per_iteration_s"], "final_error_m": doc["final_error_m"],
        "min_clearance_m": doc["min_clearance_m"],
        "max_joint_limit_excess_rad": doc["max_joint_limit_excess_rad"],
        "iterations_per_waypoint_median": per_wp.get("median"),
        "iterations_per_waypoint_max": per_wp.get("max"),
        "fps_weight_changes": fps.get("weight_changes"), "fps_final_scale": fps.get("final_scale"),
        "q_final_rad": " ".join(repr(float(v)) for v in q_final if math.isfinite(v)),
    }


def _blank_row(status: str, code: str, reason: str, elapsed: float) -> dict[str, Any]:
    row = {k: None for k in RESULT_FIELDS}
    row.update(status=status, reason_code=code, reason=reason, process_time_s=elapsed, q_final_rad="")
    return row


def killed_row(task: RunTask, elapsed: float) -> dict[str, Any]:
    """A run whose process outlived its budget and was killed: a failure, as in the paper."""
    budget = task.config["controller"]["max_wall_time_s"]
    row = _blank_row("failed", "budget", f"killed after {elapsed:.1f} s: the process outlived its "
                     f"wall-time budget of {budget:g} s plus the kill margin", elapsed)
    row["wall_time_s"] = elapsed
    return row


def error_row(reason: str, elapsed: float, code: str = "error") -> dict[str, Any]:
    """A run that could not run (rejected input, or a bug); re-run on the next invocation."""
    return _blank_row("error", code, reason, elapsed)


def execute_task(task: RunTask) -> dict[str, Any]:
    """Run one task in this process; return its row (module docstring)."""
    start = time.perf_counter()
    cpu_start = time.process_time()
    out = Path(task.run_dir)
    try:
        config = config_from_dict(task.config, task.source or None)
        result = run(config)
        cpu = time.process_time() - cpu_start   # planning + IK loop, this process only
        result.write(out, trajectory=task.keep_trajectories)
        row = row_from_result(result)
        row["process_time_s"] = time.perf_counter() - start
        row["cpu_time_s"] = cpu
        return row
    except FpsQpError as err:
        return error_row(str(err), time.perf_counter() - start)
    except Exception as err:  # a bug in one run must not lose the sweep: record it, show it
        out.mkdir(parents=True, exist_ok=True)
        (out / "error.txt").write_text(traceback.format_exc())
        return error_row(f"{type(err).__name__}: {err} (traceback in {out / 'error.txt'})",
                         time.perf_counter() - start, code="exception")


def redirect_output(run_dir: Path) -> None:
    """Send this process's stdout and stderr (file descriptors too: QP backends print from C)
    to ``run_dir/log.txt``, so that parallel runs do not write over the progress bar."""
    run_dir.mkdir(parents=True, exist_ok=True)
    sys.stdout.flush()
    sys.stderr.flush()
    log = os.open(run_dir / "log.txt", os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
    os.dup2(log, 1)
    os.dup2(log, 2)
    os.close(log)
    sys.stdout = open(1, "w", closefd=False, buffering=1)
    sys.stderr = open(2, "w", closefd=False, buffering=1)


def main() -> int:
    """``python -m fps_qp.harness.worker``: task JSON on stdin, row JSON as the last stdout line."""
    task = RunTask.from_dict(json.loads(sys.stdin.read()))
    result_fd = os.dup(1)
    redirect_output(Path(task.run_dir))
    row = execute_task(task)
    with open(result_fd, "w") as out:
        out.write("\n" + json.dumps(row) + "\n")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
