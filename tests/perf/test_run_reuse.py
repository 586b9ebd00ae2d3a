"""The local pool reuses a run process for the next run (issue 12: compare's per-run cost)
and still kills a run at its deadline, replacing its process; reuse changes no result."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

from fps_qp.config import config_to_dict, load_config
from fps_qp.harness.executors import LocalExecutor
from fps_qp.harness.plan import RunTask

from ..reliability.helpers import SPINNING_BASE, forkserver_children

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")


def _task(tmp_path: Path, name: str, tolerance: str, deadline_s: float) -> RunTask:
    path = tmp_path / f"{name}.yaml"
    path.write_text(SPINNING_BASE % tolerance)
    return RunTask(key=name, repeat=1, run_dir=str(tmp_path / "runs" / name), config=config_to_dict(load_config(path)),
                   deadline_s=deadline_s)




def test_a_reused_process_gives_the_same_rows_and_a_killed_one_is_replaced(tmp_path: Path) -> None:
    quick = [_task(tmp_path, f"quick{k}", "0.005", 60.0) for k in range(3)]
    spin = _task(tmp_path, "spin", "1.0e-300", 1.5)       # never converges: killed at its deadline
    rows: dict[str, dict] = {}
    LocalExecutor(1).run([quick[0], quick[1], spin, quick[2]], lambda task, row: rows.setdefault(task.key, row))
    assert (rows["spin"]["status"], rows["spin"]["reason_code"]) == ("failed", "budget")
    for task in quick:
        assert rows[task.key]["status"] == "reached", rows[task.key]["reason"]
        for field in ("iterations", "q_final_rad", "final_error_m", "min_clearance_m", "waypoints_reached"):
            assert rows[task.key][field] == rows["quick0"][field], field
        assert (Path(task.run_dir) / "log.txt").exists()   # each run's output in its own log
    assert not forkserver_children()   # the pool's processes end with run()


def test_what_a_run_changes_of_its_process_is_restored_for_the_next(tmp_path, monkeypatch) -> None:
    """A reused process serves the next run as a fresh one would: environment, working
    folder, numpy's error handling and the SIGINT/SIGTERM handlers as before the run."""
    import signal

    import numpy as np

    from fps_qp.harness.executors import _process_state_kept

    monkeypatch.delenv("FPS_QP_LEAK", raising=False)
    before = (os.getcwd(), np.geterr(), signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM))
    with _process_state_kept():
        os.environ["FPS_QP_LEAK"] = "yes"
        os.chdir(tmp_path)
        np.seterr(all="raise")
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
    assert "FPS_QP_LEAK" not in os.environ
    assert (os.getcwd(), np.geterr(), signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)) == before
