"""The arm along its motion among the obstacles, drawn to scale (the paper's Fig. 8-9).

* :func:`arm_figure_2d`: a planar arm in the x-y plane, its snapshots coloured by time
  with a colour bar, the obstacles with their influence distance d0 dotted;
* :func:`arm_figure_3d`: an arm in 3-D (spheres and vertical cylinders), first and last
  snapshots bold and those between faded, with a top view (x-y) and a side view (x-z) in
  which obstacles are outlines and links their exact projected capsules, so that a reader
  can judge clearances.

Both draw through :func:`fps_qp.plots.views.draw_arm_scene`: the same obstacles, path,
snapshots and markers, in a 2-D or a 3-D view. Inputs are in metres and seconds; the
figures show millimetres. Each function returns its :class:`matplotlib.figure.Figure` and
writes it as a PNG when given ``out``.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any, Sequence

import numpy as np

from .drawing import ArmDrawing, arm_drawing
from .style import new_figure, save, time_colormap
from .views import PLANAR_OBSTACLE_LABELS, PlaneView, SpaceView, draw_arm_scene, snapshot_colors

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["arm_figure_2d", "arm_figure_3d"]


def arm_figure_2d(frames: Sequence[np.ndarray] | np.ndarray, obstacles: Any = (), path: np.ndarray | None = None,
                  goal: np.ndarray | None = None, base: np.ndarray | None = None, out: str | Path | None = None,
                  title: str | None = None, trajectory_tip: np.ndarray | None = None, *,
                  times: Sequence[float] | None = None, influence: float | None = None, max_snapshots: int = 8,
                  reach: float | None = None, link_radii: float | Sequence[float] | None = None) -> Figure:
    """Draw a planar arm at snapshots along its motion, over its obstacles (x-y plane).

    Args:
        frames: Snapshots of the arm, each its joint points ``(n+1, 2)`` or ``(n+1, 3)`` [m].
        obstacles: Vertical cylinders (discs in the plane) or anything with ``shape``,
            ``center``, ``radius``; a Scene.
        path: Planned tip path ``(p, 2)`` [m], dashed.
        goal: Tip goal ``(2,)`` [m], a star.
        base: The arm's base ``(2,)`` [m], a square.
        out: Where to write the PNG; None: do not write.
        title: Title of the figure.
        trajectory_tip: The tip's trajectory ``(t, 2)`` [m], a thin line.
        times: Time [s] of each frame: the colour bar (else the frame number).
        influence: Obstacle influence distance d0 [m], dotted around each obstacle.
        max_snapshots: How many frames to draw at most (spread evenly, ends included).
        reach: The arm's reach [m]: the axes frame the workspace around the base; None:
            they frame what is drawn.
        link_radii: Capsule radius of each link [m] (one value, or one per link): outlines.

    Raises:
        ValueError: As :func:`arm_figure_3d`.
    """
    from matplotlib import cm
    from matplotlib.colors import Normalize

    arm = arm_drawing(frames, obstacles, path, goal, link_radii, base, trajectory_tip, times, influence,
                      max_snapshots, lift=True)
    fig = new_figure(7.6, 6.4)
    ax = fig.add_subplot()
    legend: dict[str, Any] = {}
    draw_arm_scene(PlaneView(ax), arm, fade=False, legend=legend, labels=PLANAR_OBSTACLE_LABELS)
    stamps = arm.times if arm.times is not None else np.arange(len(arm.frames), dtype=float)
    span = stamps[-1] - stamps[0] if stamps[-1] > stamps[0] else 1.0
    norm = Normalize(stamps[0], stamps[0] + span)   # the colours of snapshot_colors
    bar = fig.colorbar(cm.ScalarMappable(norm, time_colormap()), ax=ax, shrink=0.85)
    bar.set_label(("time of the snapshot [s]" if arm.times is not None else "snapshot") +
                  f" ({len(arm.frames)} snapshots)")
    lo, hi = _bounds(arm)
    if reach is not None:   # the workspace around the base, and whatever lies outside it
        centre, r = arm.base if arm.base is not None else arm.frames[0][0], reach
        lo[:2] = np.minimum(lo[:2], centre[:2] - [0.25 * r, 0.45 * r])
        hi[:2] = np.maximum(hi[:2], centre[:2] + [1.08 * r, 0.85 * r])
    ax.set_xlim(lo[0] * 1000, hi[0] * 1000)
    ax.set_ylim(lo[1] * 1000, hi[1] * 1000)
    ax.set_aspect("equal")
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    ax.set_title(title or "Arm configurations along the motion", fontsize=10)
    ax.legend(list(legend.values()), list(legend), loc="lower left", fontsize=8, framealpha=0.9)
    ax.grid(alpha=0.3)
    if out is not None:
        save(fig, out)
    return fig


def arm_figure_3d(frames: Sequence[np.ndarray] | np.ndarray, obstacles: Any = (), path: np.ndarray | None = None,
                  goal: np.ndarray | None = None, link_radii: float | Sequence[float] | None = None,
                  base: np.ndarray | None = None, out: str | Path | None = None, title: str | None = None,
                  trajectory_tip: np.ndarray | None = None, *, times: Sequence[float] | None = None,
                  influence: float | None = None, max_snapshots: int = 8, side_views: bool = True,
                  elev: float = 24.0, azim: float = -60.0) -> Figure:
    """Draw the arm at snapshots along its motion among spheres and vertical cylinders.

    Args:
        frames: Snapshots of the arm, each its joint points ``(n+1, 3)`` [m] (joint origins,
            then the end-effector; consecutive points may coincide); all the same length.
            At most ``max_snapshots`` are drawn, spread evenly, first and last always.
        obstacles: :class:`fps_qp.scene.Obstacle` objects (or a Scene, or anything with
            ``shape``, ``center``, ``radius``): spheres (centre x, y, z) and vertical
            cylinders of infinite height (axis x, y), drawn from the floor to above the arm.
        path: Planned tip path ``(p, 3)`` [m], drawn dashed.
        goal: Tip goal ``(3,)`` [m], a star.
        link_radii: Capsule radius of each link [m] (one value, or one per link, ``n``):
            the links are drawn as thick translucent lines in 3-D and as their exact
            capsule outlines in the top and side views.
        base: Position of the robot's base ``(3,)`` [m]: a square, joined to the first
            joint point by a grey pedestal line.
        out: Where to write the PNG (parent directories are created); None: do not write.
        title: Title of the figure.
        trajectory_tip: The tip's trajectory ``(t, 3)`` [m], a thin line.
        times: Time [s] of each frame, for the legend (same length as ``frames``).
        influence: Obstacle influence distance d0 [m]: dotted outlines in the 2-D views.
        max_snapshots: How many frames to draw at most.
        side_views: Add the top (x-y) and side (x-z) views next to the 3-D one.
        elev, azim: View angles of the 3-D axes [deg]; the default looks from the front
            right (-y, +x) so that x runs left to right as in the top view.

    Returns:
        The :class:`matplotlib.figure.Figure`.

    Raises:
        ValueError: frames of different lengths, arrays of the wrong shape, bad obstacles.
    """
    arm = arm_drawing(frames, obstacles, path, goal, link_radii, base, trajectory_tip, times, influence,
                      max_snapshots)
    lo, hi = _bounds(arm)
    fig = new_figure(12.0, 7.4) if side_views else new_figure(8.4, 7.2)
    grid = fig.add_gridspec(2, 2, width_ratios=[1.3, 1.0]) if side_views else None
    # computed_zorder=False: matplotlib sorts whole 3-D collections by depth, which puts a
    # translucent sphere over a link that passes in front of it; instead the obstacles are
    # drawn first (farthest first) and the arm over them, and the 2-D views carry the exact
    # clearances.
    ax = fig.add_subplot(grid[:, 0] if side_views else 111, projection="3d", computed_zorder=False)
    span_mm = (hi - lo) * 1000
    # points per millimetre on the 3-D axes, roughly: the box takes ~ 70 % of the axes' width
    width_pt = fig.get_figwidth() * 72 * (0.6 if side_views else 1.0) * 0.7
    space = SpaceView(ax, lo, hi, elev, azim, width_pt / max(math.hypot(span_mm[0], span_mm[1]), 1e-9))
    legend = _snapshot_legend(arm)
    draw_arm_scene(space, arm, legend=legend)
    space.floor_shadow(arm.frames[-1])
    _frame_3d(ax, lo, hi, elev, azim)
    if side_views:
        for row, (plane, name) in enumerate([((0, 1), "top view (x-y)"), ((0, 2), "side view (x-z)")]):
            view = PlaneView(fig.add_subplot(grid[row, 1]), plane, (lo[2], hi[2]), scale=0.85)
            draw_arm_scene(view, arm, legend=legend)
            _frame_plane(view, lo, hi, name)
    fig.legend(list(legend.values()), list(legend), loc="outside lower center", ncols=min(len(legend), 4),
               fontsize=8, framealpha=0.9)
    fig.suptitle(title or "Arm configurations along the motion (3-D, to scale)", fontsize=11)
    if out is not None:
        save(fig, out)
    return fig


def _snapshot_legend(arm: ArmDrawing) -> dict[str, Any]:
    """Legend entries of the first, the faded and the last snapshots."""
    from matplotlib.lines import Line2D

    colors = snapshot_colors(arm)
    legend: dict[str, Any] = {}
    bold = dict(lw=2.4, marker="o", ms=4.5, mec="black")
    legend["first snapshot" + arm.label(0)] = Line2D([], [], color=colors[0], **bold)
    if len(arm.frames) > 2:
        legend[f"{len(arm.frames) - 2} snapshots between (faded)"] = Line2D([], [], color=colors[len(colors) // 2],
                                                                             lw=1.3, alpha=0.5)
    if len(arm.frames) > 1:
        legend["last snapshot" + arm.label(len(arm.frames) - 1)] = Line2D([], [], color=colors[-1], **bold)
    return legend


def _frame_3d(ax, lo: np.ndarray, hi: np.ndarray, elev: float, azim: float) -> None:
    """Limits, equal scale on x, y, z (spheres stay round), the view angle and the labels."""
    lo_mm, hi_mm = lo * 1000, hi * 1000
    ax.set_xlim(lo_mm[0], hi_mm[0])
    ax.set_ylim(lo_mm[1], hi_mm[1])
    ax.set_zlim(lo_mm[2], hi_mm[2])
    ax.set_box_aspect(tuple(hi_mm - lo_mm), zoom=0.95)
    ax.view_init(elev=elev, azim=azim)
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    ax.zaxis.set_rotate_label(False)
    ax.set_zlabel("z [mm]", rotation=90)
    ax.tick_params(labelsize=8)
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        axis.pane.set_alpha(0.25)


def _frame_plane(view: PlaneView, lo: np.ndarray, hi: np.ndarray, name: str) -> None:
    """Limits, equal aspect, labels of a top or side view; the floor in a side view."""
    ax, (i, j) = view.ax, view.plane
    if j == 2:
        ax.axhline(0.0, color="0.4", lw=0.8, zorder=1)
    ax.set_xlim(lo[i] * 1000, hi[i] * 1000)
    ax.set_ylim(lo[j] * 1000, hi[j] * 1000)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("xyz"[i] + " [mm]")
    ax.set_ylabel("xyz"[j] + " [mm]")
    ax.set_title(name, fontsize=9)
    ax.grid(alpha=0.3)
    ax.tick_params(labelsize=8)


def _bounds(arm: ArmDrawing) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper corner [m] of the box shown, padded, the floor z = 0 included."""
    pad = float(arm.link_radii.max()) if arm.link_radii is not None and arm.link_radii.size else 0.0
    points = np.vstack(arm.frames)
    lo, hi = points.min(axis=0) - pad, points.max(axis=0) + pad
    extra = [p for p in (arm.path, arm.tip) if p is not None and len(p)]
    extra += [p[None] for p in (arm.goal, arm.base) if p is not None]
    for pts in extra:
        lo, hi = np.minimum(lo, pts.min(axis=0)), np.maximum(hi, pts.max(axis=0))
    for shape, c, r in arm.obstacles:
        if shape in ("solid", "plane"):   # triangles; a half-space is unbounded: it does not size the view
            if shape == "solid":
                lo, hi = np.minimum(lo, c.reshape(-1, 3).min(axis=0)), np.maximum(hi, c.reshape(-1, 3).max(axis=0))
            continue
        k = c.size   # a cylinder (centre x, y) bounds x and y only
        lo[:k], hi[:k] = np.minimum(lo[:k], c - r), np.maximum(hi[:k], c + r)
    margin = 0.06 * float((hi - lo).max()) + 1e-3
    # the floor z = 0 (the base stands on it), lower only when something reaches below it
    floor = lo[2] - margin if lo[2] < -1e-9 else 0.0
    return np.append(lo[:2] - margin, min(floor, 0.0)), hi + margin
