"""What every figure of fps-qp shares: colours, sizes, the canvas, decimation of series.

Figures are built as :class:`matplotlib.figure.Figure` objects without pyplot (no global
state, no backend switch; PNGs are rendered by Agg), so that drawing a figure never changes
the process's plotting setup. matplotlib is imported inside the functions only: importing
:mod:`fps_qp.plots` does not import it.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from matplotlib.colors import Colormap
    from matplotlib.figure import Figure

__all__ = ["DPI", "SPHERE_COLOR", "CYLINDER_COLOR", "PATH_COLOR", "TIP_COLOR", "new_figure", "save",
           "decimate", "snapshot_picks", "time_colormap", "colormap"]

DPI = 130
MAX_POINTS = 20000           # time series are decimated to at most this many samples
SPHERE_COLOR = "#7d8ea3"     # slate grey: told apart from the cylinders' darker grey
CYLINDER_COLOR = "0.35"
PATH_COLOR = "tab:red"
TIP_COLOR = "0.25"


def new_figure(width: float, height: float) -> Figure:
    """An empty figure of ``width`` x ``height`` inches with the constrained layout."""
    from matplotlib.figure import Figure

    return Figure(figsize=(width, height), layout="constrained")


def save(fig: Figure, out: str | Path, dpi: int = DPI) -> Path:
    """Write ``fig`` as a PNG at ``out`` (parent directories created) and return the path."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi)
    return out


def decimate(n: int) -> slice:
    """Every k-th sample of a series of ``n``, so that at most ``MAX_POINTS`` are drawn."""
    return slice(None, None, max(1, math.ceil(n / MAX_POINTS)))


def snapshot_picks(count: int, most: int) -> np.ndarray:
    """Indices of the snapshots drawn out of ``count``: all when few, else ``most`` spread
    evenly, first and last included."""
    if count <= most:
        return np.arange(count)
    return np.unique(np.linspace(0, count - 1, most).round().astype(int))


def colormap(name: str) -> Colormap:
    """A registered matplotlib colour map by name."""
    import matplotlib

    return matplotlib.colormaps[name]


def time_colormap() -> Colormap:
    """The colours of the arm's snapshots over time: plasma reversed, without its palest
    yellow, so that the first snapshot shows on white."""
    from matplotlib.colors import ListedColormap

    return ListedColormap(colormap("plasma_r")(np.linspace(0.15, 1.0, 256)))
