"""Where the runs execute: a local pool of processes, or a Dask distributed cluster.

Every run executes in a run process, killed when the run outlives its deadline (the run's
wall-time budget, which covers planning and the IK loop, plus a margin for start-up), so
that nothing hangs and a run that overruns counts as a failure, as in the paper. A run
process leads its own process group (the kill takes the group) and cannot outlive
``compare``, even one killed with ``kill -9``: the kernel's parent-death signal, a lifeline
pipe and an alarm at each run's deadline end it (:func:`~fps_qp.harness.worker.guard_run_process`).

* :class:`LocalExecutor`: at most ``jobs`` run processes at once, forked from a forkserver
  that has imported fps-qp and loaded its compiled kernels already (:mod:`fps_qp.warmup`;
  spawned where there is no forkserver). A process that sent its row takes the next run
  (forking, and the first touch of the forkserver's memory, cost more than a small run); one
  killed at a run's deadline is replaced by a fresh one.
* :class:`DaskExecutor`: the same runs submitted to a ``distributed`` scheduler; each Dask
  task runs ``python -m fps_qp.harness.worker`` in a subprocess with the same deadline.
  The workers need fps-qp importable and the output directory on a shared filesystem.
"""

from __future__ import annotations

import contextlib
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

import numpy as np

from ..errors import FpsQpError
from .plan import RunTask
from .worker import arm_deadline, error_row, execute_task, guard_run_process, kill_group, killed_row, redirect_output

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


def _serve(tasks, results, lifeline) -> None:
    """A run process: runs from ``tasks``, one after the other, each row sent on ``results``.

    Guarded once (its own group, the parent-death signal, the lifeline), with each run's
    alarm armed at its own deadline (:func:`~fps_qp.harness.worker.arm_deadline`); ends when
    the pool closes ``tasks``.
    """
    guard_run_process(None, lifeline)
    while True:
        try:
            task = tasks.recv()
        except (EOFError, OSError):
            return
        arm_deadline(task.deadline_s)
        redirect_output(Path(task.run_dir))
        with _process_state_kept():
            row = execute_task(task)
        arm_deadline(None)
        results.send(row)


@contextlib.contextmanager
def _process_state_kept():
    """What one run may change of its process (environment, working folder, numpy's error
    handling, the SIGINT/SIGTERM handlers) is restored before the next run it serves."""
    environ, cwd, errors = dict(os.environ), os.getcwd(), np.geterr()
    handlers = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        os.environ.clear()
        os.environ.update(environ)
        os.chdir(cwd)
        np.seterr(**errors)
        for sig, handler in handlers.items():
            signal.signal(sig, handler)


@dataclass
class _RunProcess:
    """A run process as the pool holds it: its task and result pipes, its lifeline, the run
    it is on and when that run started.

    A process is reused for the next run once it has sent a row; the kill rule reads only
    :attr:`deadline` (the current run's start plus its budget), never the process's age, and
    :meth:`kill` takes the process's whole group: a run past its deadline is killed with its
    process, which the pool replaces by a fresh one.

    Attributes:
        tasks: Sends the process its next run.
        results: Receives each run's row.
        lifeline: The only write end of the process's lifeline pipe; closing it (or dying)
            tells the process's watchdog to kill it (:func:`guard_run_process`).
        task: The run it is on (None while idle).
        started: ``time.monotonic()`` when that run was handed to the process [s].
    """

    process: Any
    tasks: Any
    results: Any
    lifeline: Any
    task: RunTask | None = None
    started: float = 0.0

    @classmethod
    def start(cls, context: Any) -> "_RunProcess":
        task_r, task_w = context.Pipe(duplex=False)
        receiver, sender = context.Pipe(duplex=False)
        life_r, life_w = context.Pipe(duplex=False)
        process = context.Process(target=_serve, args=(task_r, sender, life_r), daemon=True, name="fps-qp run")
        process.start()
        for end in (task_r, sender, life_r):
            end.close()
        return cls(process, task_w, receiver, life_w)

    def assign(self, task: RunTask) -> None:
        """Hand the process its next run (its clock starts now)."""
        self.task, self.started = task, time.monotonic()
        self.tasks.send(task)

    @property
    def deadline(self) -> float:
        """When the current run is killed (``time.monotonic()`` [s])."""
        return self.started + self.task.deadline_s

    def collect(self) -> tuple[dict[str, Any], bool]:
        """``(row, reusable)`` of a run whose result pipe is ready: its row, or the row of a
        process that died (end of file); a dead process is reaped and not reused."""
        try:
            return self.results.recv(), True
        except (EOFError, OSError):
            self.process.join(5)
            elapsed = time.monotonic() - self.started
            if self.process.exitcode == -signal.SIGALRM:   # it ended itself at its deadline
                row = killed_row(self.task, elapsed)
            else:
                row = error_row(f"the run's process died (exit code {self.process.exitcode})", elapsed,
                                code="exception")
            self.kill()
            return row, False

    def kill(self) -> dict[str, Any]:
        """Kill the process (the run at its deadline); the run's row."""
        kill_group(self.process.pid)
        self.process.kill()
        self.process.join()
        self._close()
        return killed_row(self.task, time.monotonic() - self.started)

    def stop(self) -> None:
        """End an idle process: it returns when its task pipe closes; killed if it does not."""
        self.tasks.close()
        self.process.join(5)
        if self.process.is_alive():
            self.kill()
        self._close()

    def _close(self) -> None:
        for end in (self.tasks, self.results, self.lifeline):
            end.close()


class LocalExecutor:
    """At most ``jobs`` runs at once, each under a hard deadline, in reused processes."""

    name = "local"

    def __init__(self, jobs: int) -> None:
        self.jobs = max(1, int(jobs))
        methods = multiprocessing.get_all_start_methods()
        if "forkserver" in methods:
            self._context = multiprocessing.get_context("forkserver")
            # fps_qp.warmup runs one tiny experiment per method in the forkserver: every run
            # then forks with numba's registries and the kernels loaded (~0.7 s a run otherwise).
            self._context.set_forkserver_preload(["fps_qp.harness.worker", "fps_qp.warmup"])
        else:
            self._context = multiprocessing.get_context("spawn")

    def run(self, tasks: list[RunTask], done: Done) -> None:
        pending = list(reversed(tasks))
        running: dict[Any, _RunProcess] = {}   # result connection -> its process
        idle: list[_RunProcess] = []
        try:
            while pending or running:
                while pending and len(running) < self.jobs:
                    worker = idle.pop() if idle else _RunProcess.start(self._context)
                    worker.assign(pending.pop())
                    running[worker.results] = worker
                next_deadline = min(worker.deadline for worker in running.values())
                timeout = max(0.0, next_deadline - time.monotonic())
                for conn in multiprocessing.connection.wait(list(running), timeout=timeout):
                    worker = running.pop(conn)
                    row, reusable = worker.collect()
                    if reusable:                  # before done(): if it raises, close() still ends it
                        idle.append(worker)
                    done(worker.task, row)
                now = time.monotonic()
                for conn, worker in list(running.items()):
                    if now >= worker.deadline:
                        del running[conn]
                        done(worker.task, worker.kill())
        finally:
            for worker in running.values():   # interrupted: leave nothing behind
                worker.kill()
            for worker in idle:
                worker.stop()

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
