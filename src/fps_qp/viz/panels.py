"""Time plots of the side panel (uPlot, through viser), with the slider's position marked.

:func:`marked_series` is the pure part (arrays in, arrays out): the series with two samples
inserted at the marked time, which the curves skip (``spanGaps``) and a last series spans
from the bottom of the plot to its top, a vertical line. :class:`TimePlot` keeps one plot
of the panel and moves its mark.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ..plots.style import snapshot_picks

__all__ = ["MAX_PLOT_POINTS", "marked_series", "thin_out", "TimePlot", "SERIES_COLORS"]

#: Samples a plot of the panel keeps at most (a run of 30 000 iterations is thinned out).
MAX_PLOT_POINTS = 800
SERIES_COLORS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f",
                 "#bcbd22", "#17becf")
MARK_COLOR = "#000000"


def thin_out(count: int, most: int = MAX_PLOT_POINTS) -> np.ndarray:
    """Indices of at most ``most`` samples out of ``count``, evenly spread, first and last kept."""
    return snapshot_picks(count, most)


def marked_series(t: np.ndarray, ys: Sequence[np.ndarray], at: float | None) -> tuple[np.ndarray, ...]:
    """``(t, *ys, mark)`` for uPlot: the mark draws a vertical line at time ``at`` [s].

    uPlot takes no NaN (its ranges would be NaN), so three samples at ``at`` are inserted
    after the samples at or before it, where each curve takes its value interpolated at
    ``at`` (the curves are drawn as before), and the mark, on a scale of its own from 0 to
    1, is ``0, 1, 0`` there and 0 elsewhere: the bottom edge, and a line up at ``at``.
    ``at`` None: the mark stays 0 (no line).

    Returns:
        Arrays of one length: the times, each series, the mark.
    """
    t = np.asarray(t, dtype=float)
    ys = [np.asarray(y, dtype=float) for y in ys]
    if at is None or not len(t) or not math.isfinite(at):
        return (t, *ys, np.zeros(len(t)))
    at = float(np.clip(at, t[0], t[-1]))
    k = int(np.searchsorted(t, at, side="right"))
    out_t = np.concatenate([t[:k], [at] * 3, t[k:]])
    out_y = [np.concatenate([y[:k], [np.interp(at, t, y)] * 3, y[k:]]) for y in ys]
    mark = np.zeros(len(out_t))
    mark[k + 1] = 1.0
    return (out_t, *out_y, mark)


class TimePlot:
    """One uPlot chart of the panel: series against time, and a mark at the slider's time.

    Args:
        gui: ``server.gui`` (or a folder of it).
        title: The chart's title (with the unit).
        t: Time of each sample [s].
        series: ``label -> values`` (same length as ``t``).
        legend: Show the legend (off for many joints).
        marked: Draw the slider's mark (off for the live plots' rolling window).
    """

    def __init__(self, gui, title: str, t: np.ndarray, series: dict[str, np.ndarray], legend: bool = True,
                 height: int = 170, marked: bool = True) -> None:
        import viser.uplot as uplot

        self.t = np.asarray(t, dtype=float)
        self.marked = marked
        self.labels = list(series)
        self.values = [np.asarray(v, dtype=float) for v in series.values()]
        styles = [uplot.Series(label="t [s]")]
        styles += [uplot.Series(label=label, stroke=SERIES_COLORS[k % len(SERIES_COLORS)], width=1.5,
                                points={"show": False})
                   for k, label in enumerate(self.labels)]
        scales = {"x": uplot.Scale(time=False, auto=True)}
        if marked:
            styles.append(uplot.Series(label="now", stroke=MARK_COLOR, width=1.0, scale="mark", points={"show": False}))
            scales["mark"] = uplot.Scale(auto=False, range=(0.0, 1.0))
        self.handle = gui.add_uplot(self._data(None), tuple(styles), title=title, height=height, aspect=2.0,
                                    legend=uplot.Legend(show=legend), scales=scales)

    def _data(self, at: float | None) -> tuple[np.ndarray, ...]:
        data = marked_series(self.t, self.values, at)
        return data if self.marked else data[:-1]

    def mark(self, at: float | None) -> None:
        """Move the vertical line to time ``at`` [s]."""
        self.handle.data = self._data(at)

    def extend(self, t: np.ndarray, series: Sequence[np.ndarray]) -> None:
        """Replace the samples (the live plots' rolling window), without a mark."""
        self.t = np.asarray(t, dtype=float)
        self.values = [np.asarray(v, dtype=float) for v in series]
        self.handle.data = self._data(None)
