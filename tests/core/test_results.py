"""The results module: one writer and one reader of a run folder.

The writer's bytes are pinned by the regression set (``/work/golden``); here: a written run
reads back exactly, the FPS block follows ``fps_weight_changes`` (None or a list), the files
an earlier fps-qp run wrote go (and only those), the columns follow the task, and writing imports neither the rig
(pyserial) nor matplotlib.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from fps_qp.errors import FpsQpError
from fps_qp.results import (DERIVED_FILES, FPS_WEIGHTS_CSV, MANIFEST, RIG_LOG_CSV, RIG_PLOT_PNG, RUN_FIGURES_3D,
                            RunResult, read_run, record_files)

from ..conftest import REPO


def _result(task_space: str = "planar", method: str = "wln", changes=None, steps: int = 5) -> RunResult:
    """A hand-made result with awkward floats (no run: the writer alone is under test)."""
    width = {"planar": 2, "position": 3, "pose": 7}[task_space]
    rng = np.random.default_rng(7)
    q = rng.normal(size=(steps, 3)) / 3.0
    q[1, 0] = 1e-17
    tip = rng.normal(size=(steps, width)) / 7.0
    path = rng.normal(size=(4, width)) / 11.0
    return RunResult(
        status="reached", reason=None, reason_code=None, method=method, solver="daqp",
        joint_names=["a", "b", "c"], iterations=steps - 1, waypoints=len(path), waypoints_reached=len(path),
        wall_time_s=0.25, final_error_m=0.004, min_clearance_m=float("nan"), max_joint_limit_excess_rad=0.0,
        config={"name": "hand-made"}, trajectory_q=q, trajectory_tip=tip,
        trajectory_waypoint=np.array([0, 1, 1, 2, 3][:steps]), path=path, dt=0.01, fps_weight_changes=changes,
        iterations_per_waypoint=[1, 2, 1], task_space=task_space)


@pytest.mark.parametrize("task_space, columns", [("planar", ["x", "y"]), ("position", ["x", "y", "z"]),
                                                  ("pose", ["x", "y", "z", "qx", "qy", "qz", "qw"])])
def test_a_written_run_reads_back_exactly(tmp_path, task_space, columns):
    result = _result(task_space, "custom", [(2, 1, 1 / 3), (4, 3, 0.1)])
    result.write(tmp_path)
    assert (tmp_path / "path.csv").read_text().splitlines()[0] == ",".join(columns)
    record = read_run(tmp_path)
    assert record.doc == result.to_json()
    assert record.doc["min_clearance_m"] is None                  # NaN is written as null
    np.testing.assert_array_equal(record.q, result.trajectory_q)  # full precision: bit for bit
    np.testing.assert_array_equal(record.tip, result.trajectory_tip)
    np.testing.assert_array_equal(record.path, result.path)
    np.testing.assert_array_equal(record.waypoint, result.trajectory_waypoint)
    np.testing.assert_array_equal(record.t, np.arange(5) * 0.01)
    np.testing.assert_array_equal(record.fps_weights, [[2, 1, 1 / 3], [4, 3, 0.1]])
    dim = 2 if task_space == "planar" else 3
    np.testing.assert_array_equal(record.tip_position, result.trajectory_tip[:, :dim])
    np.testing.assert_array_equal(record.path_position, result.path[:, :dim])


def test_the_fps_block_follows_the_weight_changes_not_the_method_name(tmp_path):
    # None: no scheduler, no fps_weights.csv, "fps": null -- whatever the method is called.
    _result(method="custom", changes=None).write(tmp_path / "none")
    assert not (tmp_path / "none" / FPS_WEIGHTS_CSV).exists()
    assert read_run(tmp_path / "none").doc["fps"] is None and read_run(tmp_path / "none").fps_weights is None
    # A list, even empty: a scheduler that never changed a weight.
    _result(method="custom", changes=[]).write(tmp_path / "empty")
    assert (tmp_path / "empty" / FPS_WEIGHTS_CSV).read_text() == "iteration,waypoint,scale\n"
    assert read_run(tmp_path / "empty").doc["fps"] == {"weight_changes": 0, "final_scale": 1.0}
    assert read_run(tmp_path / "empty").fps_weights.shape == (0, 3)
    _result(method="custom", changes=[(3, 2, 2.5)]).write(tmp_path / "one")
    assert read_run(tmp_path / "one").doc["fps"] == {"weight_changes": 1, "final_scale": 2.5}


def test_writing_removes_what_an_earlier_run_wrote_and_nothing_else(tmp_path):
    _result(changes=[(1, 1, 0.5)]).write(tmp_path)                   # trajectory, path, fps weights
    (tmp_path / "tip_error.png").write_text("figure")                  # as plot_run would, recorded
    (tmp_path / RIG_LOG_CSV).write_text("log")
    record_files(tmp_path, ["tip_error.png", RIG_LOG_CSV])
    for name in ("joint_angles.png", RIG_PLOT_PNG, "log.txt", "row.json"):
        (tmp_path / name).write_text("not fps-qp's")                   # a user's, the harness's
    _result(changes=None).write(tmp_path, trajectory=False)
    left = {p.name for p in tmp_path.iterdir()}
    assert left == {"result.json", "path.csv", MANIFEST, "joint_angles.png", RIG_PLOT_PNG, "log.txt", "row.json"}
    assert (tmp_path / MANIFEST).read_text().split() == ["path.csv", "result.json"]
    with pytest.raises(FpsQpError, match="no trajectory.csv"):
        read_run(tmp_path)
    record = read_run(tmp_path, trajectory=False)
    assert record.q.shape == (0, 3) and record.tip.shape == (0, 2) and record.path.shape == (4, 2)


def test_a_folder_of_an_fps_qp_without_manifest_gives_up_its_data_files_only(tmp_path):
    _result(changes=[(1, 1, 0.5)]).write(tmp_path)
    (tmp_path / MANIFEST).unlink()                                     # as an older fps-qp left it
    (tmp_path / "tip_error.png").write_text("a figure, or a user's file: unknown")
    _result(changes=None).write(tmp_path, trajectory=False)
    assert not (tmp_path / "trajectory.csv").exists() and not (tmp_path / FPS_WEIGHTS_CSV).exists()
    assert (tmp_path / "tip_error.png").exists()


def test_the_rig_and_the_figures_name_their_files_from_here():
    from fps_qp.rig import player

    assert (player.LOG_NAME, player.PLOT_NAME) == (RIG_LOG_CSV, RIG_PLOT_PNG)
    assert set(RUN_FIGURES_3D) <= set(DERIVED_FILES) and "arm_snapshots.png" in DERIVED_FILES


def test_read_run_refuses_what_is_not_a_run(tmp_path):
    with pytest.raises(FpsQpError, match="no result.json"):
        read_run(tmp_path)
    (tmp_path / "result.json").write_text(json.dumps({"schema_version": 99}))
    with pytest.raises(FpsQpError, match="schema version 99"):
        read_run(tmp_path)


def test_writing_a_result_imports_neither_the_rig_nor_matplotlib(tmp_path):
    code = f"""
import sys
import numpy as np
from fps_qp.results import RunResult, read_run
r = RunResult("reached", None, None, "wln", "daqp", ["a"], 0, 1, 1, 0.0, 0.0, None, 0.0, {{}},
              np.zeros((1, 1)), np.zeros((1, 2)), np.zeros(1, int), np.zeros((1, 2)))
r.write({str(tmp_path)!r})
read_run({str(tmp_path)!r})
import fps_qp.harness.worker, fps_qp.plots
bad = sorted(m for m in sys.modules if m.split(".")[0] in ("serial", "matplotlib") or m.startswith("fps_qp.rig"))
print(bad)
"""
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                          cwd=REPO, env=dict(os.environ, PYTHONPATH=str(REPO / "src")))
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "[]"
