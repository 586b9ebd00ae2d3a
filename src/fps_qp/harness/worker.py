"""One run of a comparison, as its own process executes it.

:func:`execute_task` rebuilds the config, calls :func:`fps_qp.run` (the code path of
``fps-qp run``), writes the run's files through :meth:`fps_qp.results.RunResult.write` (the
writer of ``fps-qp run``; ``trajectory.csv`` only when the spec keeps trajectories) and
returns its ``runs.csv`` fields. It never raises: input the run rejects becomes a row with
status ``error``.

``python -m fps_qp.harness.worker`` reads one task (JSON) on stdin and prints its row
(JSON) on stdout: how Dask workers run a task in a process they can kill.

:func:`guard_run_process` is what a run's process does first, so that it can outlive
neither its parent nor its deadline (see its docstring).
"""

from __future__ import annotations

import ctypes
import json
import math
import os
import signal
import sys
import threading
import time
import traceback
from pathlib import Path
from typing import Any

from ..config import config_from_dict
from ..errors import FpsQpError
from ..results import RunResult
from ..runner import run
from .plan import RunTask

__all__ = ["execute_task", "row_from_result", "killed_row", "error_row", "redirect_output", "RESULT_FIELDS",
           "guard_run_process", "arm_deadline", "kill_group", "DEADLINE_GRACE_S"]

DEADLINE_GRACE_S = 2.0
"""A run's process ends itself this long after its deadline [s], should nobody kill it."""

_PR_SET_PDEATHSIG = 1   # <linux/prctl.h>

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


def guard_run_process(deadline_s: float | None, lifeline: Any = None) -> None:
    """Make this process (one run) unable to outlive its parent or its deadline.

    * Its own process group, so that the parent's kill at the deadline (:func:`kill_group`)
      also takes anything the run started.
    * Linux's parent-death signal (``prctl(PR_SET_PDEATHSIG, SIGKILL)``): the kernel kills
      the run when its parent dies, the forkserver (which exits when ``compare`` does, even
      after ``kill -9``) or the Dask worker.
    * With ``lifeline`` (the read end of a pipe whose only write end the comparison holds),
      a watchdog thread: end of file means the comparison is gone, and the run's group is
      killed. It covers what the parent-death signal cannot: a parent that died before the
      request took effect, and systems other than Linux.
    * ``SIGALRM`` at ``deadline_s + DEADLINE_GRACE_S`` with its default action, which the
      kernel carries out even while a compiled kernel holds the GIL: the budget holds with
      nobody left to enforce it. The parent kills at ``deadline_s``, so normally first.

    Args:
        deadline_s: The run's deadline from now [s]; None for a process that runs several
            runs one after the other, which arms each run's alarm itself (:func:`arm_deadline`).
        lifeline: A :class:`multiprocessing.connection.Connection`, or None.
    """
    try:
        os.setpgid(0, 0)
    except OSError:
        pass  # already a group leader (a Dask worker's subprocess is a new session)
    _die_with_parent()
    if lifeline is not None:
        threading.Thread(target=_watch_lifeline, args=(lifeline,), name="fps-qp lifeline", daemon=True).start()
    arm_deadline(deadline_s)


def arm_deadline(deadline_s: float | None) -> None:
    """``SIGALRM`` (default action: the process ends) at ``deadline_s + DEADLINE_GRACE_S``
    from now; None disarms it (between two runs of a reused process)."""
    if threading.current_thread() is not threading.main_thread():
        return
    signal.signal(signal.SIGALRM, signal.SIG_DFL)
    delay = 0.0 if deadline_s is None else max(deadline_s, 0.0) + DEADLINE_GRACE_S
    signal.setitimer(signal.ITIMER_REAL, delay)


def kill_group(pid: int) -> None:
    """SIGKILL the process group that ``pid`` leads (a run and whatever it started), if any."""
    try:
        os.killpg(pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass  # gone already, or not (yet) a group leader: the caller kills the process itself


def _die_with_parent() -> None:
    if not sys.platform.startswith("linux"):
        return
    parent = os.getppid()
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0) != 0:
            return
    except (OSError, AttributeError):
        return
    if os.getppid() != parent:   # the parent died before the request took effect
        os.kill(os.getpid(), signal.SIGKILL)


def _watch_lifeline(lifeline: Any) -> None:
    try:
        lifeline.recv_bytes()
    except (EOFError, OSError):
        pass
    if os.getpgrp() == os.getpid():
        os.killpg(os.getpid(), signal.SIGKILL)
    os.kill(os.getpid(), signal.SIGKILL)


def main() -> int:
    """``python -m fps_qp.harness.worker``: task JSON on stdin, row JSON as the last stdout line."""
    task = RunTask.from_dict(json.loads(sys.stdin.read()))
    guard_run_process(task.deadline_s)
    result_fd = os.dup(1)
    redirect_output(Path(task.run_dir))
    row = execute_task(task)
    with open(result_fd, "w") as out:
        out.write("\n" + json.dumps(row) + "\n")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
