"""Charts of a comparison (``fps-qp compare``): per table, one figure per time metric.

One panel per column value (an arm, say), the other axes' combinations (d0) along x, one
mark per row (method): the median over the runs that reached the goal, with a whisker for
the spread of the summary and its value written above it; a red cross marks a cell where
every run failed. Every panel of a figure shows the same value range, so that marks can be
compared across panels. Two forms, chosen per figure:

* bars on a linear axis from 0 (bar length is the value) when the medians lie within a
  factor of 10 of each other;
* a dot plot on a log axis (markers, no bars: a bar's length on a log axis means nothing)
  when they span more.

A control run shares its FPS row's colour, hatched (bars) or hollow (dots).
"""

from __future__ import annotations

import re
import textwrap
from pathlib import Path
from typing import Any, Mapping, NamedTuple

from .style import colormap, new_figure, save

__all__ = ["plot_comparison", "CHART_METRICS", "LOG_SPAN"]

#: The metrics drawn as charts (the others are only in the summary's tables).
CHART_METRICS = ("wall_time_s", "iterations", "time_per_iteration_s")
#: Largest ratio of the medians of one figure drawn as linear bars; past it, a log dot plot.
LOG_SPAN = 10.0
_DPI = 120


class _Mark(NamedTuple):
    """One cell of a panel: where it goes, how it looks, its statistics (None: all failed)."""

    x: float
    width: float
    row_key: tuple[str, str]
    color: Any
    stats: Any


def plot_comparison(spec, rows: list[Mapping[str, Any]], out_dir: str | Path) -> list[Path]:
    """Write the charts of a comparison (module docstring) and return their paths.

    Args:
        spec: The :class:`fps_qp.harness.spec.CompareSpec`.
        rows: The rows of ``runs.csv`` (as :func:`fps_qp.harness.records.read_runs_csv` reads them).
        out_dir: Where the PNGs go: ``<spec name>[_<table>]_<metric>.png``.
    """
    out = Path(out_dir)
    paths = []
    for stem, fig in comparison_figures(spec, rows):
        paths.append(save(fig, out / f"{stem}.png", dpi=_DPI))
    return paths


def comparison_figures(spec, rows: list[Mapping[str, Any]]) -> list[tuple[str, Any]]:
    """The figures :func:`plot_comparison` writes, with their file stems, not written."""
    from ..harness.summary import table_blocks

    figures = []
    for t_index, table in enumerate(spec.tables, start=1):
        blocks = table_blocks(spec, table, list(rows))
        if not blocks:
            continue
        stem = f"{_slug(spec.name)}_{t_index}" if len(spec.tables) > 1 else _slug(spec.name)
        for metric in [m for m in table.metrics if m in CHART_METRICS]:
            figures.append((f"{stem}_{metric}", _metric_chart(spec, table, blocks, metric)))
    return figures


def _metric_chart(spec, table, blocks: list, metric: str):
    """One figure: a panel per column of the table, a group of marks per block."""
    from ..harness.spec import METRICS
    from ..harness.summary import row_label

    row_keys = list(dict.fromkeys(rk for b in blocks for rk in b.rows))
    columns = blocks[0].columns
    panels = [_marks(spec, blocks, row_keys, column, metric) for column in columns]
    stats = [m.stats for marks in panels for m in marks if m.stats is not None]
    medians = [s.median for s in stats if s.median > 0]
    log = bool(medians) and max(medians) > LOG_SPAN * min(medians)
    panel_in = max(4.0, 1.0 + 0.3 * len(row_keys) * len(blocks), 1.3 * len(blocks))
    fig = new_figure(min(panel_in * len(columns) + 3.0, 18), 5.0)
    axes = fig.subplots(1, len(columns), squeeze=False, sharey=True)[0]
    legend: dict[str, Any] = {}
    for ax, column, marks in zip(axes, columns, panels):
        for mark in marks:
            _draw_mark(ax, mark, log, legend)
        _frame_panel(ax, blocks, METRICS[metric].title, log)
        ax.set_title(f"{table.columns} = {column}" if column is not None else "", fontsize=10)
    _value_range(axes[0], stats, log)
    order = [row_label(rk) for rk in row_keys if row_label(rk) in legend]
    order += [k for k in legend if k not in order]
    fig.legend([legend[k] for k in order], order, loc="outside right center", fontsize=8)
    form = "dots on a log axis" if log else "bars from 0"
    fig.suptitle(f"{spec.name}: {METRICS[metric].title} (median, {form}; whisker = "
                 f"{'quartiles' if spec.spread == 'iqr' else 'min-max'}; n/m = runs reached of m)", fontsize=11)
    return fig


def _marks(spec, blocks: list, row_keys: list, column, metric: str) -> list[_Mark]:
    """The marks of one column: a group per block, one per row key that has runs there."""
    from ..harness.summary import metric_values, statistics

    cmap = colormap("tab10")
    base_labels = list(dict.fromkeys(rk[0] for rk in row_keys))
    width = 0.8 / len(row_keys)
    marks = []
    for r_index, rk in enumerate(row_keys):
        color = cmap(base_labels.index(rk[0]) % 10)
        for g_index, block in enumerate(blocks):
            runs = block.cells.get((rk, column), [])
            if runs:
                reached = sum(r["status"] == "reached" for r in runs)
                stats = statistics(metric_values(runs, metric), reached, len(runs), spread=spec.spread)
                marks.append(_Mark(g_index - 0.4 + width * (r_index + 0.5), width, rk, color, stats))
    return marks


def _draw_mark(ax, mark: _Mark, log: bool, legend: dict[str, Any]) -> None:
    """A bar (linear) or a dot (log) with its whisker and value label, or a failure cross."""
    from matplotlib.patches import Patch

    from ..harness.summary import format_number, row_label

    control = bool(mark.row_key[1])
    label, s = row_label(mark.row_key), mark.stats
    if s is None:   # at the foot of the axes, whatever its scale
        ax.plot(mark.x, 0, "x", color=mark.color, ms=10, mew=3, clip_on=False, zorder=5,
                transform=ax.get_xaxis_transform())
        legend.setdefault(label, Patch(facecolor=mark.color, hatch="///" if control else None, edgecolor="white"))
        legend.setdefault("x = every run failed", ax.plot([], [], "x", color="black", ms=9, mew=2.5, ls="none")[0])
        return
    yerr = [[s.median - s.low], [s.high - s.median]]
    if log:
        handle = ax.errorbar(mark.x, s.median, yerr=yerr, fmt="o", ms=7, color=mark.color, mec=mark.color,
                             mfc="white" if control else mark.color, mew=1.8, ecolor="black", elinewidth=1,
                             capsize=2, zorder=4)[0]
    else:
        handle = ax.bar(mark.x, s.median, mark.width, color=mark.color, hatch="///" if control else None,
                        edgecolor="white", lw=0.5)
        ax.errorbar(mark.x, s.median, yerr=yerr, color="black", lw=1, capsize=2)
    legend.setdefault(label, handle)
    text = format_number(s.median) + (f" ({s.reached}/{s.total})" if s.reached < s.total else "")
    ax.annotate(text, (mark.x, s.high), xytext=(0, 6 if log else 2), textcoords="offset points", ha="center", va="bottom",
                rotation=90, fontsize=7, gid="value-label")


def _frame_panel(ax, blocks: list, title: str, log: bool) -> None:
    """Group names along x, the metric's name along y, the grid."""
    group_names = ["\n".join(textwrap.fill(v, 18) for v in b.split.values()) or "all" for b in blocks]
    ax.set_xticks(range(len(blocks)), group_names, fontsize=8 if len(blocks) > 2 else 10)
    ax.set_xlim(-0.5, len(blocks) - 0.5)
    split_names = ", ".join(k for k in blocks[0].split)
    if split_names:
        ax.set_xlabel(split_names)
    ax.set_ylabel(title + (" (log scale)" if log else ""))
    ax.yaxis.set_tick_params(labelleft=True)
    ax.grid(axis="y", alpha=0.3, which="both" if log else "major")
    for edge in range(1, len(blocks)):
        ax.axvline(edge - 0.5, color="0.85", lw=0.8, zorder=0)


def _value_range(ax, stats: list, log: bool) -> None:
    """The value axis every panel shares (``sharey``): from 0 for bars, the decades for dots,
    with room above the highest whisker for its label."""
    highs = [s.high for s in stats]
    if log:
        ax.set_yscale("log")
        lows = [s.low for s in stats if s.low > 0]
        if lows:
            ax.set_ylim(min(lows) / 1.6, max(highs) * 4.0)
    else:
        ax.set_ylim(0, max(highs) * 1.25 if highs and max(highs) > 0 else 1.0)


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9]+", "_", text).strip("_").lower() or "table"
