"""Bar charts of a comparison (``fps-qp compare``): per table, one figure per time metric.

One panel per column value (an arm, say: their times differ by orders of magnitude), the
other axes' combinations (d0) along x, one bar per row (method); the bar is the median over
the runs that reached the goal, the whisker the spread of the summary, a red cross marks a
cell where every run failed. A control run shares its FPS row's colour, hatched.
"""

from __future__ import annotations

import re
import textwrap
from pathlib import Path
from typing import Any, Mapping

from .style import colormap, new_figure, save

__all__ = ["plot_comparison", "CHART_METRICS"]

#: The metrics drawn as bar charts (the others are only in the summary's tables).
CHART_METRICS = ("wall_time_s", "iterations", "time_per_iteration_s")
_DPI = 120


def plot_comparison(spec, rows: list[Mapping[str, Any]], out_dir: str | Path) -> list[Path]:
    """Write the bar charts of a comparison (module docstring) and return their paths.

    Args:
        spec: The :class:`fps_qp.harness.spec.CompareSpec`.
        rows: The rows of ``runs.csv`` (as :func:`fps_qp.harness.records.read_runs_csv` reads them).
        out_dir: Where the PNGs go: ``<spec name>[_<table>]_<metric>.png``.
    """
    from ..harness.summary import table_blocks

    out = Path(out_dir)
    paths = []
    for t_index, table in enumerate(spec.tables, start=1):
        blocks = table_blocks(spec, table, list(rows))
        if not blocks:
            continue
        for metric in [m for m in table.metrics if m in CHART_METRICS]:
            stem = f"{_slug(spec.name)}_{t_index}" if len(spec.tables) > 1 else _slug(spec.name)
            paths.append(save(_metric_chart(spec, table, blocks, metric), out / f"{stem}_{metric}.png", dpi=_DPI))
    return paths


def _metric_chart(spec, table, blocks: list, metric: str):
    """One figure: a panel per column of the table, a group of bars per block."""
    from ..harness.spec import METRICS
    from ..harness.summary import row_label

    row_keys = list(dict.fromkeys(rk for b in blocks for rk in b.rows))
    columns = blocks[0].columns
    panel_in = max(4.0, 1.0 + 0.3 * len(row_keys) * len(blocks), 1.3 * len(blocks))
    fig = new_figure(min(panel_in * len(columns) + 3.0, 18), 5.0)
    axes = fig.subplots(1, len(columns), squeeze=False)[0]
    legend: dict[str, Any] = {}
    for ax, column in zip(axes, columns):
        _panel(ax, spec, blocks, row_keys, column, metric, legend)
        ax.set_title(f"{table.columns} = {column}" if column is not None else "", fontsize=10)
    order = [row_label(rk) for rk in row_keys if row_label(rk) in legend]
    order += [k for k in legend if k not in order]
    fig.legend([legend[k] for k in order], order, loc="outside right center", fontsize=8)
    fig.suptitle(f"{spec.name}: {METRICS[metric].title} (median, whisker = "
                 f"{'quartiles' if spec.spread == 'iqr' else 'min-max'})", fontsize=11)
    return fig


def _panel(ax, spec, blocks: list, row_keys: list, column, metric: str, legend: dict[str, Any]) -> None:
    """The bars of one column: a group per block, a bar per row key."""
    from ..harness.spec import METRICS

    cmap = colormap("tab10")
    base_labels = list(dict.fromkeys(rk[0] for rk in row_keys))
    width = 0.8 / len(row_keys)
    heights: list[float] = []
    for r_index, rk in enumerate(row_keys):
        style = dict(color=cmap(base_labels.index(rk[0]) % 10), hatch="///" if rk[1] else None)
        for g_index, block in enumerate(blocks):
            runs = block.cells.get((rk, column), [])
            if runs:
                x = g_index - 0.4 + width * (r_index + 0.5)
                height = _bar(ax, x, width, runs, spec, metric, rk, style, legend)
                heights += [] if height is None else [height]
    group_names = ["\n".join(textwrap.fill(v, 18) for v in b.split.values()) or "all" for b in blocks]
    ax.set_xticks(range(len(blocks)), group_names, fontsize=8 if len(blocks) > 2 else 10)
    split_names = ", ".join(k for k in blocks[0].split)
    if split_names:
        ax.set_xlabel(split_names)
    ax.set_ylabel(METRICS[metric].title)
    ax.grid(axis="y", alpha=0.3)
    positive = [h for h in heights if h > 0]
    if positive and max(positive) > 10 * min(positive):
        # bars that differ by orders of magnitude: a log axis keeps the small ones readable
        ax.set_yscale("log")
        ax.set_ylabel(METRICS[metric].title + " (log scale)")
    else:
        ax.set_ylim(bottom=0)


def _bar(ax, x: float, width: float, runs: list, spec, metric: str, row_key, style: dict,
         legend: dict[str, Any]) -> float | None:
    """One bar (median, whisker, ``reached/runs`` when some failed) or a cross; its height."""
    from matplotlib.patches import Patch

    from ..harness.summary import metric_values, row_label, statistics

    reached = sum(r["status"] == "reached" for r in runs)
    stats = statistics(metric_values(runs, metric), reached, len(runs), spread=spec.spread)
    if stats is None:
        ax.plot(x, 0, "x", color=style["color"], ms=10, mew=3, clip_on=False, zorder=5)
        legend.setdefault(row_label(row_key), Patch(facecolor=style["color"], hatch=style["hatch"], edgecolor="white"))
        legend.setdefault("x = every run failed", ax.plot([], [], "x", color="black", ms=9, mew=2.5, ls="none")[0])
        return None
    bar = ax.bar(x, stats.median, width, edgecolor="white", lw=0.5, **style)
    legend.setdefault(row_label(row_key), bar)
    ax.errorbar(x, stats.median, yerr=[[stats.median - stats.low], [stats.high - stats.median]],
                color="black", lw=1, capsize=2)
    if reached < len(runs):
        ax.text(x, stats.high, f"{reached}/{len(runs)}", ha="center", va="bottom", fontsize=7)
    return stats.median


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9]+", "_", text).strip("_").lower() or "table"
