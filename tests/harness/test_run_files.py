"""A run under ``fps-qp compare`` writes the files ``fps-qp run`` writes, through the same
writer: a 3-D run keeps the ``z`` column of ``path.csv`` (the harness's own copy of the
writer, used when trajectories are not kept, the default, lost it); the figures read both
folders through the one reader."""

from __future__ import annotations

import json
import textwrap
from pathlib import Path

import pytest

from fps_qp.cli import main
from fps_qp.errors import FpsQpError
from fps_qp.harness.records import read_runs_csv
from fps_qp.results import RUN_FIGURES_3D

from ..conftest import EXPERIMENTS

PANDA = EXPERIMENTS / "panda_spheres.yaml"


def _timeless(path: Path) -> dict:
    doc = json.loads(path.read_text())
    for key in ("wall_time_s", "time_per_iteration_s", "config"):   # the harness names the run after its cell
        doc.pop(key)
    return doc


@pytest.fixture(scope="module")
def both(tmp_path_factory) -> tuple[Path, Path]:
    """The Panda experiment (FPS) run once by each: (fps-qp run folder, compare
    run folder, trajectories not kept)."""
    root = tmp_path_factory.mktemp("panda_files")
    spec = root / "spec.yaml"
    spec.write_text(textwrap.dedent(f"""\
        base: {PANDA}
        repeats: 1
        jobs: 1
        budget_s: 60
        axes:
          method:
            FPS: {{controller.method: fps}}
        """))
    assert main(["compare", str(spec), "--out", str(root / "compare"), "--quiet", "--no-charts"]) == 0
    [row] = read_runs_csv(root / "compare" / "runs.csv")
    assert row["status"] == "reached"
    assert main(["run", str(PANDA), "--out", str(root / "run"), "--quiet", "--set", "controller.method=fps"]) == 0
    return root / "run", root / "compare" / row["run_dir"]


def test_a_3d_run_through_the_harness_writes_the_files_of_fps_qp_run(both):
    run, harness = both
    assert (harness / "path.csv").read_text().splitlines()[0] == "x,y,z"
    for name in ("path.csv", "fps_weights.csv"):
        assert (harness / name).read_bytes() == (run / name).read_bytes(), name
    assert not (harness / "trajectory.csv").exists()
    assert _timeless(harness / "result.json") == _timeless(run / "result.json")


def test_the_figures_of_a_3d_run_folder(both, tmp_path):
    from fps_qp.plots import plot_run

    run, harness = both
    paths = plot_run(run, tmp_path)
    assert [p.name for p in paths] == list(RUN_FIGURES_3D)
    assert all(p.stat().st_size > 5000 and p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in paths)
    with pytest.raises(FpsQpError, match="no trajectory.csv .a compare run without --keep-trajectories"):
        plot_run(harness, tmp_path)
