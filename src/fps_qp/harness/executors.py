"""Where the runs execute: a local pool of processes, or a Dask distributed cluster.

Every run gets its own process, killed when it outlives its deadline (the wall-time budget
of the IK loop plus a margin for start-up and planning), so that nothing hangs and a run
that overruns counts as a failure, as in the paper.

* :class:`LocalExecutor`: at most ``jobs`` processes at once, forked from a forkserver that
  has imported fps-qp already (spawned where there is no forkserver).
* :class:`DaskExecutor`: the same runs submitted to a ``distributed`` scheduler; each Dask
  task runs ``python -m fps_qp.harness.worker`` in a subprocess with the same deadline.
  The workers need fps-qp importable and the output directory on a shared filesystem.
"""

from __future__ import annotations

import json
import multiprocessing
import multiprocessing.connection
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Callable, Protocol

from ..errors import FpsQpError
from .plan import RunTask
from .worker import error_row, execute_task, killed_row, redirect_output

__all__ = ["Executor", "LocalExecutor", "DaskExecutor", "run_in_subprocess", "default_jobs"]

Done = Callable[[RunTask, dict[str, Any]], None]


def default_jobs() -> int:
    """The number of cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


class Executor(Protocol):
    """Runs tasks and reports each row as it completes."""

    name: str
    jobs: int

    def run(self, tasks: list[RunTask], done: Done) -> None:
        """Execute every task; call ``done(task, row)`` once per task, in completion order."""

    def close(self) -> None:
        """Release what the executor holds."""


def _child(task: RunTask, conn) -> None:
    try:
        redirect_output(Path(task.run_dir))
        conn.send(execute_task(task))
    finally:
        conn.close()


class LocalExecutor:
    """At most ``jobs`` runs at once, each in its own process with a hard deadline."""

    name = "local"

    def __init__(self, jobs: int) -> None:
        self.jobs = max(1, int(jobs))
        methods = multiprocessing.get_all_start_methods()
        if "forkserver" in methods:
            self._context = multiprocessing.get_context("forkserver")
            self._context.set_forkserver_preload(["fps_qp.harness.worker"])
        else:
            self._context = multiprocessing.get_context("spawn")

    def run(self, tasks: list[RunTask], done: Done) -> None:
        pending = list(reversed(tasks))
        running: dict[Any, tuple[RunTask, Any, float]] = {}   # connection -> (task, process, start)
        try:
            while pending or running:
                while pending and len(running) < self.jobs:
                    task = pending.pop()
                    receiver, sender = self._context.Pipe(duplex=False)
                    process = self._context.Process(target=_child, args=(task, sender), daemon=True,
                                                    name=f"fps-qp run {task.run_id}")
                    process.start()
                    sender.close()
                    running[receiver] = (task, process, time.monotonic())
                now = time.monotonic()
                next_deadline = min(start + task.deadline_s for task, _, start in running.values())
                ready = multiprocessing.connection.wait(list(running), timeout=max(0.0, next_deadline - now))
                for conn in ready:
                    task, process, start = running.pop(conn)
                    try:
                        row = conn.recv()
                    except (EOFError, OSError):
                        process.join(5)
                        row = error_row(f"the run's process died (exit code {process.exitcode})",
                                        time.monotonic() - start, code="exception")
                    conn.close()
                    process.join()
                    done(task, row)
                now = time.monotonic()
                for conn, (task, process, start) in list(running.items()):
                    if now - start >= task.deadline_s:
                        process.kill()
                        process.join()
                        conn.close()
                        del running[conn]
                        done(task, killed_row(task, now - start))
        finally:
            for conn, (_, process, _) in running.items():   # interrupted: leave nothing behind
                process.kill()
                process.join()
                conn.close()

    def close(self) -> None:
        pass


def run_in_subprocess(task_data: dict[str, Any]) -> dict[str, Any]:
    """Run one task in a fresh ``python -m fps_qp.harness.worker``, killed at its deadline.

    What a Dask worker executes (a daemonic worker may not fork multiprocessing children).
    """
    task = RunTask.from_dict(task_data)
    # The child imports the fps_qp this worker runs (an installed one, or a checkout's src/).
    package_root = str(Path(__file__).resolve().parents[2])
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (package_root, env.get("PYTHONPATH")) if p)
    start = time.monotonic()
    try:
        proc = subprocess.run([sys.executable, "-m", "fps_qp.harness.worker"], input=json.dumps(task_data),
                              capture_output=True, text=True, timeout=task.deadline_s, env=env)
    except subprocess.TimeoutExpired:
        return killed_row(task, time.monotonic() - start)
    lines = [line for line in proc.stdout.splitlines() if line.strip()]
    if proc.returncode != 0 or not lines:
        tail = (proc.stderr.strip().splitlines() or ["no output"])[-1]
        return error_row(f"worker exited with code {proc.returncode}: {tail}", time.monotonic() - start,
                         code="exception")
    return json.loads(lines[-1])


class DaskExecutor:
    """The runs as tasks of a Dask distributed cluster (optional extra ``fps-qp[dask]``)."""

    name = "dask"

    def __init__(self, address: str) -> None:
        try:
            from distributed import Client
        except ImportError as err:
            raise FpsQpError("--executor dask needs the optional dependency dask[distributed]: "
                             "pip install 'fps-qp[dask]'") from err
        try:
            self.client = Client(address, timeout=20)
        except (OSError, TimeoutError) as err:
            raise FpsQpError(f"cannot reach the Dask scheduler at {address!r}: {err}") from err
        self.address = address
        self.jobs = max(1, sum(self.client.nthreads().values()))

    def run(self, tasks: list[RunTask], done: Done) -> None:
        from distributed import as_completed

        futures = {}
        for task in tasks:
            future = self.client.submit(run_in_subprocess, task.to_dict(), pure=False,
                                        key=f"fps-qp-{task.key}-{task.repeat}-{time.time_ns()}")
            futures[future] = task
        for future in as_completed(futures):
            task = futures[future]
            try:
                row = future.result()
            except Exception as err:  # a lost worker, a cancelled task: record, go on
                row = error_row(f"Dask task failed: {type(err).__name__}: {err}", 0.0, code="exception")
            done(task, row)

    def close(self) -> None:
        self.client.close()
