"""Issue 13, classes 3-5: where a run writes, what it leaves when it cannot, what it removes.

3. An output that cannot be written (``--out`` a file, under a file, read-only, a full
   disk) is one line and exit 2; a write that fails leaves the folder as it was, never a
   ``result.json`` that claims more than the other files hold.
4. A run removes only what an earlier fps-qp run wrote (``.fps-qp-files``).
5. Outputs named after files stay under ``runs/``; ``--out /`` is refused.

Disk cases mount a small tmpfs (root only) and skip elsewhere.
"""

from __future__ import annotations

import contextlib
import json
import os
import subprocess
import uuid
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fps_qp.results import (DERIVED_FILES, MANIFEST, RESULT_JSON, RUN_FILES, OutputError, RunResult, read_run,
                            record_files)

from .helpers import CS2, assert_one_line_error, cli

KNOWN = sorted(set(RUN_FILES) | set(DERIVED_FILES))


@contextlib.contextmanager
def tmpfs(where: Path, size: str, read_only: bool = False):
    """A tmpfs of ``size`` mounted at ``where`` for the block; the test skips if it cannot."""
    where.mkdir(parents=True, exist_ok=True)
    options = f"size={size}" + (",ro" if read_only else "")
    proc = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(where)], capture_output=True)
    if proc.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {proc.stderr.decode(errors='replace').strip()}")
    try:
        yield where
    finally:
        subprocess.run(["umount", "-l", str(where)], check=False)


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file()} if folder.is_dir() else {}


def _result(steps: int, changes=None) -> RunResult:
    rng = np.random.default_rng(steps)
    return RunResult(
        status="reached", reason=None, reason_code=None, method="wln", solver="daqp", joint_names=["a", "b"],
        iterations=steps - 1, waypoints=3, waypoints_reached=3, wall_time_s=0.1, final_error_m=0.001,
        min_clearance_m=None, max_joint_limit_excess_rad=0.0, config={"steps": steps},
        trajectory_q=rng.normal(size=(steps, 2)), trajectory_tip=rng.normal(size=(steps, 2)),
        trajectory_waypoint=np.zeros(steps, int), path=rng.normal(size=(3, 2)), fps_weight_changes=changes)


def _consistent(folder: Path) -> None:
    """``result.json`` claims what the files hold: its iterations are the trajectory's rows."""
    record = read_run(folder)
    assert record.doc["iterations"] == len(record.t) - 1
    assert (record.fps_weights is None) == (record.doc["fps"] is None)


# -- 3. output that cannot be written --------------------------------------------------------

@pytest.mark.parametrize("make, fragment", [
    (lambda d: (d / "afile").write_text("mine") and d / "afile", "is a file, not a folder"),
    (lambda d: (d / "afile").write_text("mine") and d / "afile" / "sub", "afile is a file, not a folder"),
    (lambda d: (d / "afile").write_text("mine") and d / "afile" / "a" / "b" / "c", "afile is a file, not a folder"),
    (lambda d: Path("/"), "is the root of the file system"),
    (lambda d: Path.home(), "is your home directory"),
    (lambda d: "", "is empty"),
])
def test_an_unusable_out_is_refused_before_the_run(tmp_path, monkeypatch, make, fragment) -> None:
    monkeypatch.chdir(tmp_path)
    out = make(tmp_path)
    before = _snapshot(tmp_path)
    for command in (["run", str(CS2)], ["compare", str(CS2.parent / "case_studies.yaml")]):
        code, stdout, err = cli([*command, "--out", str(out), "--quiet"])
        assert_one_line_error(code, err, f"--out {out}: ", fragment)
        assert _snapshot(tmp_path) == before and stdout == ""


def test_a_read_only_file_system_is_refused_before_the_run(tmp_path) -> None:
    with tmpfs(tmp_path / "ro", "64k", read_only=True) as ro:
        for out in (ro, ro / "run", ro / "a" / "b"):
            code, stdout, err = cli(["run", str(CS2), "--out", str(out), "--quiet"])
            assert_one_line_error(code, err, f"--out {out}: ", "is on a read-only file system")
        code, stdout, err = cli(["plot", str(tmp_path), "--out", str(ro / "figs")])
        assert_one_line_error(code, err, "is on a read-only file system")


def test_a_full_disk_during_the_run_is_one_line_and_leaves_nothing(tmp_path) -> None:
    with tmpfs(tmp_path / "full", "64k") as full:        # the trajectory takes ~120 kB
        out = full / "a" / "run"
        code, stdout, err = cli(["run", str(CS2), "--out", str(out), "--quiet"])
        assert_one_line_error(code, err, f"{out}: cannot hold trajectory.csv (No space left on device)",
                              "the run finished (reached) but none of its files were kept")
        assert list(full.iterdir()) == []              # the folders it made are gone again


def test_a_full_disk_keeps_an_earlier_run_intact(tmp_path) -> None:
    with tmpfs(tmp_path / "full", "64k") as full:
        _result(5, [(1, 0, 0.5)]).write(full)
        before = _snapshot(full)
        code, stdout, err = cli(["run", str(CS2), "--out", str(full), "--quiet"])
        assert_one_line_error(code, err, "No space left on device")
        assert _snapshot(full) == before
        _consistent(full)


@pytest.fixture(scope="module")
def small_disk(tmp_path_factory):
    with tmpfs(tmp_path_factory.mktemp("disk") / "mnt", "512k") as where:
        yield where


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(free=st.integers(0, 60_000), steps=st.integers(1, 1500), fps=st.booleans(), trajectory=st.booleans())
def test_a_write_that_runs_out_of_space_anywhere_leaves_the_old_run_or_the_new_one(small_disk, free, steps, fps,
                                                                                    trajectory) -> None:
    """Whatever file the disk fills on (trajectory, path, weights, result, manifest), the
    folder afterwards holds the earlier run unchanged or the new one complete."""
    folder = small_disk / uuid.uuid4().hex
    _result(3, [(1, 0, 2.0)]).write(folder)
    before = _snapshot(folder)
    filler = small_disk / "filler"
    stat = os.statvfs(small_disk)
    with open(filler, "wb") as fh:
        fh.write(b"\0" * max(0, stat.f_bavail * stat.f_frsize - free))
    try:
        _result(steps, [(1, 0, 0.5)] if fps else None).write(folder, trajectory=trajectory)
    except OutputError as err:
        assert "No space left on device" in str(err) and "none of its files were kept" in str(err)
        assert _snapshot(folder) == before
    else:
        assert read_run(folder, trajectory=trajectory).doc["iterations"] == steps - 1
    finally:
        filler.unlink()
    assert not [p for p in folder.iterdir() if p.name.endswith((".tmp", ".tmp.csv", ".tmp.json"))]
    _consistent(folder) if (folder / "trajectory.csv").exists() else read_run(folder, trajectory=False)
    for p in folder.iterdir():
        p.unlink()
    folder.rmdir()


def test_files_are_renamed_into_place_result_json_last(tmp_path, monkeypatch) -> None:
    order = []
    real = os.replace
    monkeypatch.setattr(os, "replace", lambda a, b: (order.append(Path(b).name), real(a, b)))
    _result(4, []).write(tmp_path)
    assert order[-1] == RESULT_JSON and order[-2] == MANIFEST
    assert set(order[:-2]) == {"trajectory.csv", "path.csv", "fps_weights.csv"}


def test_a_writer_that_fails_leaves_no_temporary_file(tmp_path, monkeypatch) -> None:
    _result(3).write(tmp_path)
    before = _snapshot(tmp_path)
    bad = _result(4)
    bad.path = np.full((3, 2), np.nan)
    monkeypatch.setattr("fps_qp.results._reprs", lambda values: (_ for _ in ()).throw(OSError(28, "No space left")))
    with pytest.raises(OutputError, match="cannot hold trajectory.csv"):
        bad.write(tmp_path)
    assert _snapshot(tmp_path) == before and sorted(p.name for p in tmp_path.iterdir()) == sorted(before)


# -- 4. deleting only what fps-qp wrote ---------------------------------------------------------

def test_a_run_deletes_none_of_the_users_files_of_fps_qp_names(tmp_path) -> None:
    """The issue's case: joint_angles.png, rig_log.csv, fps_weights.csv ... of the user's in
    --out survive a run that writes none of them (and one that writes over a trajectory)."""
    out = tmp_path / "mine"
    out.mkdir()
    for name in DERIVED_FILES:
        if name != "trajectory.csv":
            (out / name).write_text(f"the user's {name}")
    code, stdout, err = cli(["run", str(CS2), "--out", str(out), "--quiet", "--set", "controller.method=wln"])
    assert code == 0, err
    for name in DERIVED_FILES:
        if name not in ("trajectory.csv", "fps_weights.csv"):
            assert (out / name).read_text() == f"the user's {name}"
    assert (out / "fps_weights.csv").read_text() == "the user's fps_weights.csv"   # wln writes none
    assert (out / MANIFEST).read_text().split() == ["path.csv", "result.json", "trajectory.csv"]


@settings(max_examples=40, deadline=None)
@given(users=st.sets(st.sampled_from(KNOWN)), ours=st.sets(st.sampled_from(KNOWN)), extra=st.sets(
    st.sampled_from(["notes.txt", "row.json", "log.txt", "../escape.csv", "/etc/passwd", ".fps-qp-files", ""])),
    fps=st.booleans(), trajectory=st.booleans())
def test_only_files_an_earlier_run_recorded_are_removed(tmp_path_factory, users, ours, extra, fps, trajectory) -> None:
    folder = tmp_path_factory.mktemp("run")
    for name in users - ours:
        (folder / name).write_text("the user's")
    for name in ours:
        (folder / name).write_text("fps-qp's")
    (folder / MANIFEST).write_text("".join(f"{n}\n" for n in [*ours, *extra]))   # a list fps-qp wrote (or tampered)
    (folder.parent / "escape.csv").write_text("outside")
    new = _result(3, [] if fps else None)
    new.write(folder, trajectory=trajectory)
    wrote = {"result.json", "path.csv"} | ({"trajectory.csv"} if trajectory else set()) | (
        {"fps_weights.csv"} if fps else set())
    for name in users - ours - wrote:
        assert (folder / name).read_text() == "the user's"
    for name in ours - wrote:
        assert not (folder / name).exists()
    assert (folder.parent / "escape.csv").read_text() == "outside"
    assert set((folder / MANIFEST).read_text().split()) == wrote


def test_figures_and_other_writers_add_to_the_record(tmp_path) -> None:
    _result(3).write(tmp_path)
    record_files(tmp_path, ["rig_log.csv", "tip_error.png"])
    assert (tmp_path / MANIFEST).read_text().split() == ["path.csv", "result.json", "rig_log.csv", "tip_error.png",
                                                         "trajectory.csv"]


# -- 5. output in the wrong place ---------------------------------------------------------------

@pytest.mark.parametrize("file_name", ["...yaml", "..yaml"])
def test_a_config_named_dots_does_not_write_into_the_working_directory(tmp_path, monkeypatch, file_name) -> None:
    monkeypatch.chdir(tmp_path)
    (tmp_path / file_name).write_text(CS2.read_text().replace("../urdf/", str(CS2.parent.parent / "urdf") + "/"))
    code, stdout, err = cli(["run", file_name, "--quiet"])
    assert_one_line_error(code, err, "is not a folder name", "give --out")
    assert sorted(p.name for p in tmp_path.iterdir()) == [file_name]


@pytest.mark.parametrize("name", ["/tmp/elsewhere", "..", ".", "", "a/b", "../up", "back\\slash", "nul\0byte"])
def test_a_spec_name_that_is_not_a_folder_name_is_refused(tmp_path, monkeypatch, name) -> None:
    monkeypatch.chdir(tmp_path)
    spec = tmp_path / "spec.yaml"
    spec.write_text(json.dumps({"name": name, "base": str(CS2), "axes": {"controller.method": ["wln"]}}))
    code, stdout, err = cli(["compare", str(spec), "--quiet"])
    assert_one_line_error(code, err, f"{spec}: name: ", "is not a folder name")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["spec.yaml"]
    assert not Path("/tmp/elsewhere").exists() or name != "/tmp/elsewhere"


def test_a_config_named_plainly_writes_under_runs(tmp_path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    (tmp_path / "my run.yaml").write_text(CS2.read_text().replace("../urdf/", str(CS2.parent.parent / "urdf") + "/"))
    code, stdout, err = cli(["run", "my run.yaml", "--quiet", "--set", "controller.method=wln"])
    assert code == 0, err
    assert (tmp_path / "runs" / "my run" / RESULT_JSON).is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["my run.yaml", "runs"]
