"""Figures of a run: plot_run and ``fps-qp plot``."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import fps_qp
from fps_qp.cli import main
from fps_qp.plots import RUN_FIGURES, plot_run


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    from .conftest import BASE
    root = tmp_path_factory.mktemp("plots")
    (root / "base.yaml").write_text(BASE)
    result = fps_qp.run(fps_qp.load_config(root / "base.yaml"), out_dir=root / "run")
    assert result.reached
    return root / "run"


def test_plot_run_writes_the_four_figures(run_dir, tmp_path):
    paths = plot_run(run_dir, tmp_path)
    assert [p.name for p in paths] == list(RUN_FIGURES)
    for path in paths:
        assert path.is_file() and path.stat().st_size > 5000
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_plot_command_and_missing_trajectory(run_dir, tmp_path, capsys):
    assert main(["plot", str(run_dir), "--out", str(tmp_path / "figs")]) == 0
    assert all((tmp_path / "figs" / name).stat().st_size > 0 for name in RUN_FIGURES)
    assert main(["plot", str(tmp_path)]) == 2
    assert "no result.json" in capsys.readouterr().err


def test_titles_count_joints_and_the_base_is_the_root(run_dir):
    from fps_qp.plots.run_figures import _FIGURES, _Run, _fps_rule

    run = _Run.read(run_dir)
    assert run.label.startswith("FPS / ") and " 5 joints: reached" in run.label and "links" not in run.label
    np.testing.assert_allclose(run.root, [0.0, 0.0, 0.0])
    fig = _FIGURES["arm_snapshots.png"](run)
    assert "5 joints" in fig.axes[0].get_title()
    error = _FIGURES["tip_error.png"](run)
    scale_legend = error.axes[1].get_legend().get_texts()[0].get_text()
    assert scale_legend == f"FPS scale ({_fps_rule(run.config.fps)})"
