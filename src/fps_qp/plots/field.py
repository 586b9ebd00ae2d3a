"""The planner's potential field with the obstacles and the planned path (the paper's Fig. 3-5).

:func:`potential_field_figure` draws ``U = U_att + U_rep`` (Alg. 1) on a grid on a log colour
scale, the cells the tip may not enter, and, through :mod:`fps_qp.plots.views`, the
obstacles, the planned path, the start and the goal as the arm figures draw them.
"""

from __future__ import annotations

import textwrap
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .drawing import as_points, as_vector, check_obstacles
from .style import new_figure, save
from .views import PLANAR_OBSTACLE_LABELS, PlaneView, draw_markers, draw_obstacles, draw_path

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["potential_field_figure"]


def potential_field_figure(x: np.ndarray | None, y: np.ndarray | None, potential: np.ndarray | None,
                           blocked: np.ndarray | None, *, obstacles: Any = (), path: np.ndarray | None = None,
                           start: np.ndarray, goal: np.ndarray, blocked_label: str = "blocked",
                           path_label: str | None = None, note: str | None = None, title: str | None = None,
                           out: str | Path | None = None) -> Figure:
    """Draw the field of a planar query.

    Args:
        x, y: Cell-centre coordinates [m], shapes (nx,) and (ny,); None when there is no
            field (then ``note`` says why).
        potential: ``U`` (dimensionless) per cell, shape (nx, ny); ``+inf`` inside obstacles.
        blocked: True on the cells the tip may not enter, shape (nx, ny).
        obstacles: Vertical cylinders (discs).
        path: Planned tip path ``(p, 2)`` [m].
        start, goal: The query's ends ``(2,)`` [m].
        blocked_label: Legend entry of the blocked cells.
        path_label: Legend entry of the path.
        note: Text in the middle of the axes (why there is no field).
        title: Title of the figure.
        out: Where to write the PNG; None: do not write.
    """
    from matplotlib.colors import LogNorm

    fig = new_figure(7.2, 6.4)
    ax = fig.add_subplot()
    view = PlaneView(ax)
    legend: dict[str, Any] = {}
    if potential is not None:
        u = np.asarray(potential, dtype=float)
        finite = u[np.isfinite(u) & (u > 0)]
        vmin = max(float(np.percentile(finite, 0.5)), 1e-4)
        vmax = float(np.percentile(finite, 99.5))
        shown = np.where(np.isfinite(u), np.clip(u, vmin, vmax), vmax)
        mesh = ax.pcolormesh(x * 1000, y * 1000, shown.T, norm=LogNorm(vmin, vmax), cmap="viridis",
                             shading="nearest", rasterized=True)
        fig.colorbar(mesh, ax=ax, shrink=0.85,
                     label="U = U_att + U_rep (dimensionless; log scale, clipped to its 0.5-99.5 % range)")
        cells = np.ma.masked_where(~np.asarray(blocked).T, np.ones(u.shape).T)
        ax.pcolormesh(x * 1000, y * 1000, cells, cmap="Greys", vmin=0, vmax=1.6, alpha=0.45,
                      shading="nearest", rasterized=True)
        legend[blocked_label] = ax.plot([], [], "s", color="0.7", alpha=0.8)[0]
    if note:
        ax.text(0.5, 0.5, textwrap.fill(note, 60), transform=ax.transAxes, ha="center", va="center", fontsize=9)
    draw_obstacles(view, check_obstacles(obstacles), legend=legend, labels=PLANAR_OBSTACLE_LABELS)
    draw_path(view, as_points("path", path, lift=True), legend, path_label)
    draw_markers(view, as_vector("start", start, lift=True), as_vector("goal", goal, lift=True), legend=legend)
    ax.set_aspect("equal")
    ax.use_sticky_edges = False  # pcolormesh pins the limits to the grid edge, where the
    ax.margins(0.03)             # stretched start lies: leave room to draw its marker whole
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    ax.set_title(title or "Potential field and planned tip path", fontsize=10)
    ax.legend(list(legend.values()), list(legend), loc="lower left", fontsize=8, framealpha=0.9)
    if out is not None:
        save(fig, out)
    return fig
