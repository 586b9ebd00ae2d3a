"""Class 7 of issue 13: ``compare`` leaves no process behind, and one ``--out`` has one ``compare``.

Every ``compare`` here runs as its own process in its own session, so that everything it
starts (the forkserver, the runs, whatever they start) can be found in ``/proc`` by
session id after ``compare`` itself is gone. The runs of the spinning spec never converge
(tolerance 1e-300, no stall check): they only end when killed or at their budget.
The kill cases start together and are checked together, to keep the suite short.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from fps_qp.config import config_to_dict, load_config
from fps_qp.harness.comparison import LOCK_NAME, _OutputLock
from fps_qp.harness.executors import LocalExecutor, run_in_subprocess
from fps_qp.harness.plan import RunTask
from fps_qp.harness.worker import kill_group

from .helpers import SPINNING_BASE, children_of, cli, forkserver_children

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")

SPIN, QUICK = "1.0e-300", "0.005"


def _spec(root: Path, name: str, *, jobs: int, budget: float = 60.0, tolerance: str = SPIN,
          stage2_spins: bool = False, repeats: int = 2) -> Path:
    """A spec over the spinning (or quick) base; with ``stage2_spins`` the FPS runs are quick
    and only their constant-weight controls (stage 2) spin."""
    (root / f"{name}_base.yaml").write_text(SPINNING_BASE % (QUICK if stage2_spins else tolerance))
    lines = [f"base: {name}_base.yaml", f"repeats: {repeats}", f"jobs: {jobs}", f"budget_s: {budget}",
             "kill_margin_s: 5", "axes:", "  controller.method: [fps]" if stage2_spins else "  controller.method: [wln]"]
    if stage2_spins:
        lines += ["controls:", "  - name: const", "    set: {controller.tolerance: 1.0e-300}"]
    path = root / f"{name}.yaml"
    path.write_text("\n".join(lines) + "\n")
    return path


def _compare(spec: Path, out: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "fps_qp.cli", "compare", str(spec), "--out", str(out), "--quiet"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)


def _stat(pid: str) -> tuple[str, int] | None:
    """(state, session id) of a process, None if it is gone."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = text[text.rindex(")") + 2:].split()
    return fields[0], int(fields[3])


def alive_in_session(sid: int) -> list[int]:
    """Live (not zombie) processes of session ``sid``."""
    found = []
    for pid in filter(str.isdigit, os.listdir("/proc")):
        stat = _stat(pid)
        if stat is not None and stat[1] == sid and stat[0] not in ("Z", "X"):
            found.append(int(pid))
    return found


def _runs_started(out: Path) -> int:
    return len(list(out.glob("runs/*/*/log.txt")))


def _wait(condition, timeout: float, what: str) -> float:
    start = time.monotonic()
    while not condition():
        if time.monotonic() - start > timeout:
            raise AssertionError(f"timed out after {timeout} s waiting for {what}")
        time.sleep(0.02)
    return time.monotonic() - start


# (signal sent to compare alone, spec) -> the runs that must be running when it is sent
KILLS = {
    "sigkill-2-jobs": (signal.SIGKILL, dict(jobs=2)),
    "sigkill-stage-2": (signal.SIGKILL, dict(jobs=2, stage2_spins=True)),
    "sigterm-1-job": (signal.SIGTERM, dict(jobs=1)),
}


@pytest.fixture(scope="module")
def world(tmp_path_factory) -> dict:
    """Every KILLS case, and two compares started together on one --out, all at once.

    Waits for each KILLS case's runs, then signals its compare alone and times how long its
    processes outlive it. Meanwhile one of the two racing compares gives up; the one
    holding the lock refuses the in-process compares (the same --out spelled several
    ways), then is killed with -9.
    """
    root = tmp_path_factory.mktemp("kill")
    cases = {}
    for name, (signum, kwargs) in KILLS.items():
        out = root / f"{name}_out"
        spinning = kwargs["jobs"]
        cases[name] = dict(proc=_compare(_spec(root, name, **kwargs), out), out=out, signum=signum,
                           needed=(2 + spinning) if kwargs.get("stage2_spins") else spinning)
    race_spec, race_out = _spec(root, "race", jobs=1, repeats=1), root / "race_out"
    racers = [_compare(race_spec, race_out) for _ in range(2)]
    everyone = [c["proc"] for c in cases.values()] + racers
    try:
        race = _race(racers, race_spec, race_out, root)
        for name, case in cases.items():
            _wait(lambda: _runs_started(case["out"]) >= case["needed"], 60, f"{name}'s runs to start")
        time.sleep(0.3)   # the last runs into their loops
        for case in cases.values():
            case["before"] = alive_in_session(case["proc"].pid)
            os.kill(case["proc"].pid, case["signum"])
        os.kill(race["holder"], signal.SIGKILL)
        for name, case in cases.items():
            sid = case["proc"].pid
            case["cleanup_s"] = _wait(lambda: not alive_in_session(sid), 10, f"{name}'s processes to end")
        _wait(lambda: not alive_in_session(race["holder"]), 10, "the lock holder's processes to end")
    finally:
        for proc in everyone:
            for pid in alive_in_session(proc.pid):
                os.kill(pid, signal.SIGKILL)
            if proc.poll() is None:
                proc.kill()
            proc.communicate(timeout=10)
    return dict(cases=cases, race=race)


def _race(racers: list[subprocess.Popen], spec: Path, out: Path, root: Path) -> dict:
    """All racers but one give up; the holder refuses every spelling of its --out, in-process."""
    _wait(lambda: sum(p.poll() is not None for p in racers) >= len(racers) - 1, 60, "the racers to give up")
    losers = [(p.returncode, *p.communicate()) for p in racers if p.poll() is not None]
    holder = next(p for p in racers if p.poll() is None)
    _wait(lambda: (out / LOCK_NAME).is_file() and "pid" in (out / LOCK_NAME).read_text(), 30, "the lock")
    (root / "link").symlink_to(out)
    (root / "x").mkdir()
    refused = {variant: cli(["compare", str(spec), "--out", variant, "--quiet"])
               for variant in (str(out), str(out) + "/", str(out) + "/./", str(root / "link"),
                               str(root / "x" / ".." / out.name))}
    return dict(holder=holder.pid, losers=losers, refused=refused, out=out,
                rows=len(list(out.glob("runs/*/*/row.json"))))


@pytest.mark.parametrize("name", list(KILLS))
def test_runs_die_with_compare(world: dict, name: str) -> None:
    case = world["cases"][name]
    # compare, the forkserver, the resource tracker and the spinning runs were alive
    assert len(case["before"]) >= 2 + case["needed"] - (2 if "stage-2" in name else 0)
    assert case["cleanup_s"] < 5.0, f"processes outlived compare by {case['cleanup_s']:.1f} s"


def test_compares_started_together_run_one_at_a_time(world: dict) -> None:
    race = world["race"]
    for code, _, stderr in race["losers"]:
        assert code == 2 and f"pid {race['holder']}" in stderr and len(stderr.strip().splitlines()) == 1, stderr


def test_a_second_compare_on_one_out_is_refused(world: dict) -> None:
    race = world["race"]
    for variant, (code, stdout, stderr) in race["refused"].items():
        assert code == 2, (variant, stderr)
        lines = stderr.strip().splitlines()
        assert len(lines) == 1 and "Traceback" not in stderr, stderr
        assert "in use by another fps-qp compare" in lines[0] and f"pid {race['holder']}" in lines[0], lines[0]
    assert race["rows"] == 0   # the holder's run spins; the refused ones ran nothing


def test_the_lock_of_a_killed_compare_is_free(world: dict) -> None:
    lock_file = world["race"]["out"] / LOCK_NAME
    assert lock_file.exists()          # left behind by kill -9 ...
    with _OutputLock(world["race"]["out"], "test"):   # ... but not held: the kernel dropped it
        assert f'"pid": {os.getpid()}' in lock_file.read_text()
    assert not lock_file.exists()       # removed when released


def test_runs_are_killed_at_their_deadline(tmp_path: Path) -> None:
    """The kill at a run's budget (the backstop for a run that ignores its own), by the local
    pool and by a Dask worker's subprocess, side by side."""
    config = config_to_dict(load_config(_write_base(tmp_path, SPIN)))
    local = RunTask(key="spin", repeat=1, run_dir=str(tmp_path / "runs/spin/1"), config=config, deadline_s=1.5)
    dask = RunTask(key="spin", repeat=2, run_dir=str(tmp_path / "runs/spin/2"), config=config, deadline_s=2.0)
    dask_rows: list[dict] = []
    thread = threading.Thread(target=lambda: dask_rows.append(run_in_subprocess(dask.to_dict())))
    start = time.monotonic()
    thread.start()
    rows: list[dict] = []
    LocalExecutor(1).run([local], lambda t, row: rows.append(row))
    local_s = time.monotonic() - start
    thread.join(10)
    dask_s = time.monotonic() - start
    for row in rows + dask_rows:
        assert (row["status"], row["reason_code"]) == ("failed", "budget") and "killed after" in row["reason"]
    assert len(rows) == len(dask_rows) == 1 and local_s < 5.0 and dask_s < 6.0
    assert not forkserver_children()
    assert not [pid for pid in children_of(os.getpid()) if "-m fps_qp.harness.worker" in _cmdline(pid)]


def test_kill_group_takes_what_a_run_started() -> None:
    proc = subprocess.Popen(["sh", "-c", "sleep 60 & sleep 60 & wait"], start_new_session=True)
    _wait(lambda: len(alive_in_session(proc.pid)) == 3, 10, "the sleepers")
    kill_group(proc.pid)
    proc.wait(5)
    _wait(lambda: not alive_in_session(proc.pid), 5, "the group to die")


def _write_base(directory: Path, tolerance: str) -> Path:
    path = directory / "base.yaml"
    path.write_text(SPINNING_BASE % tolerance)
    return path




def _cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
    except OSError:
        return ""


