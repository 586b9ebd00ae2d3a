"""The charts of ``fps-qp compare`` are honest: no bar on a log axis, one value range for
the panels of a chart, a value label on every mark."""

from __future__ import annotations

import pytest

pytest.importorskip("matplotlib")

from fps_qp.harness.spec import load_spec  # noqa: E402
from fps_qp.plots.comparison import LOG_SPAN, comparison_figures, plot_comparison  # noqa: E402

from .conftest import write_spec  # noqa: E402

SPEC = """\
base: base.yaml
axes:
  controller.method: [fps, wln]
  arm:
    5 links: {robot.planar_chain.links: 5}
    20 links: {robot.planar_chain.links: 20}
  d0:
    key: scene.obstacle_influence
    values: [0.01, 0.02]
    labels: [10 mm, 20 mm]
tables:
  - {title: "T", rows: controller.method, columns: arm, metrics: [iterations, wall_time_s, time_per_iteration_s]}
"""


def _rows(iterations: dict[str, float], failed: tuple = ()) -> list[dict]:
    """Two repeats per cell; ``iterations`` by arm (times per iteration differ by 1.2 at most)."""
    rows = []
    for method, factor in (("fps", 1.0), ("wln", 1.2)):
        for arm, its in iterations.items():
            for d0 in ("10 mm", "20 mm"):
                for repeat in (1, 2):
                    status = "failed" if (method, arm, d0) in failed else "reached"
                    n = its * factor + repeat
                    rows.append({"controller.method": method, "arm": arm, "d0": d0, "control": "", "repeat": repeat,
                                 "status": status, "iterations": n, "wall_time_s": n * 2e-5 * factor,
                                 "time_per_iteration_s": 2e-5 * factor})
    return rows


@pytest.fixture
def spec(workdir):
    return load_spec(write_spec(workdir, SPEC))


def _check(fig, metric: str) -> bool:
    """Assert the chart's honesty; return whether it is a log dot plot."""
    axes = fig.axes
    assert len(axes) == 2                                        # a panel per arm
    assert len({ax.get_ylim() for ax in axes}) == 1, metric       # one value range
    assert len({ax.get_yscale() for ax in axes}) == 1
    log = axes[0].get_yscale() == "log"
    marks = 0
    for ax in axes:
        assert ax.get_xscale() == "linear"
        bars = list(ax.patches)
        labels = [t for t in ax.texts if t.get_gid() == "value-label"]
        if log:
            assert bars == [], f"{metric}: a bar on a log axis"
        else:
            assert ax.get_ylim()[0] == 0.0                       # bars start at 0
            assert all(p.get_y() == 0.0 for p in bars)
            assert len(bars) == len(labels)
        marks += len(labels)
    assert marks == 2 * 2 * 2                                    # methods x arms x d0: a label each
    return log


def test_values_within_a_decade_are_bars_from_zero(spec):
    figures = dict(comparison_figures(spec, _rows({"5 links": 500, "20 links": 900})))
    assert set(figures) == {"spec_iterations", "spec_wall_time_s", "spec_time_per_iteration_s"}
    assert not any(_check(fig, metric) for metric, fig in figures.items())
    ax = figures["spec_time_per_iteration_s"].axes[0]
    texts = sorted(t.get_text() for t in ax.texts if t.get_gid() == "value-label")
    assert texts == ["0.020", "0.020", "0.024", "0.024"]          # ms, as the summary formats them


def test_values_spanning_decades_are_dots_on_a_log_axis(spec):
    figures = dict(comparison_figures(spec, _rows({"5 links": 300, "20 links": 300 * 5 * LOG_SPAN})))
    assert _check(figures["spec_iterations"], "iterations")
    assert _check(figures["spec_wall_time_s"], "wall_time_s")
    assert not _check(figures["spec_time_per_iteration_s"], "time_per_iteration_s")


def test_a_cell_where_every_run_failed_is_a_cross_at_the_foot(spec, tmp_path):
    rows = _rows({"5 links": 300, "20 links": 30000}, failed=(("wln", "20 links", "10 mm"),))
    figures = dict(comparison_figures(spec, rows))
    ax = figures["spec_iterations"].axes[1]
    crosses = [line for line in ax.lines if line.get_marker() == "x" and len(line.get_xdata())]
    assert len(crosses) == 1 and crosses[0].get_ydata()[0] == 0   # axes fraction 0: valid on a log axis
    paths = plot_comparison(spec, rows, tmp_path)
    assert sorted(p.name for p in paths) == sorted(f"{name}.png" for name in figures)
    assert all(p.stat().st_size > 5000 for p in paths)
