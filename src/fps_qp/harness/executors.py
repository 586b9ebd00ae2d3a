"""Where the runs execute: a local pool of processes, or a Dask distributed cluster.

Every run gets its own process, killed when it outlives its deadline (the run's wall-time
budget, which covers planning and the IK loop, plus a margin for start-up), so that nothing
hangs and a run that overruns counts as a failure, as in the paper. A run's process leads
its own process group (the kill takes the group) and cannot outlive ``compare``, even one
killed with ``kill -9``: the kernel's parent-death signal, a lifeline pipe and an alarm at
its deadline end it (:func:`~fps_qp.harness.worker.guard_run_process`).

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
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Protocol

from ..errors import FpsQpError
from .plan import RunTask
from .worker import error_row, execute_task, guard_run_process, kill_group, killed_row, redirect_output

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


def _child(task: RunTask, conn, lifeline) -> None:
    guard_run_process(task.deadline_s, lifeline)
    try:
        redirect_output(Path(task.run_dir))
        conn.send(execute_task(task))
    finally:
        conn.close()


@dataclass
class _RunProcess:
    """One run's process as the pool holds it: its result pipe, its lifeline, its clock.

    The kill rule reads only :attr:`deadline` (this run's start plus its budget), never the
    process's age, and :meth:`kill` takes the process's whole group: a worker reused for
    several runs would restart ``started`` with each run and, killed at a run's deadline,
    be replaced by a fresh one.

    Attributes:
        results: Receives the run's row.
        lifeline: The only write end of the run's lifeline pipe; closing it (or dying)
            tells the run's watchdog to kill the run (:func:`guard_run_process`).
        started: ``time.monotonic()`` when the run was handed to the process [s].
    """

    task: RunTask
    process: Any
    results: Any
    lifeline: Any
    started: float

    @classmethod
    def start(cls, context: Any, task: RunTask) -> "_RunProcess":
        receiver, sender = context.Pipe(duplex=False)
        life_r, life_w = context.Pipe(duplex=False)
        process = context.Process(target=_child, args=(task, sender, life_r), daemon=True,
                                  name=f"fps-qp run {task.run_id}")
        process.start()
        sender.close()
        life_r.close()
        return cls(task, process, receiver, life_w, time.monotonic())

    @property
    def deadline(self) -> float:
        """When the run is killed (``time.monotonic()`` [s])."""
        return self.started + self.task.deadline_s

    def collect(self) -> dict[str, Any]:
        """The row of a run whose result pipe is ready (a row, or end of file if it died)."""
        try:
            row = self.results.recv()
        except (EOFError, OSError):
            self.process.join(5)
            elapsed = time.monotonic() - self.started
            if self.process.exitcode == -signal.SIGALRM:   # it ended itself at its deadline
                row = killed_row(self.task, elapsed)
            else:
                row = error_row(f"the run's process died (exit code {self.process.exitcode})", elapsed,
                                code="exception")
        self.process.join(5)
        if self.process.is_alive():   # sent its row but does not exit
            self._kill()
        self._close()
        return row

    def kill(self) -> dict[str, Any]:
        """Kill the run at its deadline; its row."""
        self._kill()
        self._close()
        return killed_row(self.task, time.monotonic() - self.started)

    def _kill(self) -> None:
        kill_group(self.process.pid)
        self.process.kill()
        self.process.join()

    def _close(self) -> None:
        self.results.close()
        self.lifeline.close()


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
        running: dict[Any, _RunProcess] = {}   # result connection -> its run
        try:
            while pending or running:
                while pending and len(running) < self.jobs:
                    run = _RunProcess.start(self._context, pending.pop())
                    running[run.results] = run
                next_deadline = min(run.deadline for run in running.values())
                timeout = max(0.0, next_deadline - time.monotonic())
                for conn in multiprocessing.connection.wait(list(running), timeout=timeout):
                    run = running.pop(conn)
                    done(run.task, run.collect())
                now = time.monotonic()
                for conn, run in list(running.items()):
                    if now >= run.deadline:
                        del running[conn]
                        done(run.task, run.kill())
        finally:
            for run in running.values():   # interrupted: leave nothing behind
                run.kill()

    def close(self) -> None:
        pass


def run_in_subprocess(task_data: dict[str, Any]) -> dict[str, Any]:
    """Run one task in a fresh ``python -m fps_qp.harness.worker``, killed at its deadline.

    What a Dask worker executes (a daemonic worker may not fork multiprocessing children).
    The subprocess leads its own session, dies with the worker (parent-death signal) and at
    its deadline; the whole group is killed with it.
    """
    task = RunTask.from_dict(task_data)
    # The child imports the fps_qp this worker runs (an installed one, or a checkout's src/).
    package_root = str(Path(__file__).resolve().parents[2])
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (package_root, env.get("PYTHONPATH")) if p)
    start = time.monotonic()
    proc = subprocess.Popen([sys.executable, "-m", "fps_qp.harness.worker"], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                            start_new_session=True)
    try:
        stdout, stderr = proc.communicate(json.dumps(task_data), timeout=task.deadline_s)
    except BaseException as err:   # the deadline, or this worker interrupted: leave nothing behind
        kill_group(proc.pid)
        proc.kill()
        proc.communicate()
        if isinstance(err, subprocess.TimeoutExpired):
            return killed_row(task, time.monotonic() - start)
        raise
    lines = [line for line in stdout.splitlines() if line.strip()]
    if proc.returncode != 0 or not lines:
        tail = (stderr.strip().splitlines() or ["no output"])[-1]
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
