"""Figures of a 3-D task (an arm such as a Franka Panda or a UR5 reaching around spheres and
vertical cylinders), as pure drawing functions of arrays.

* :func:`arm_figure_3d`: the arm at snapshots along its motion (first and last drawn bold,
  the ones between faded), the obstacles, the planned tip path, the tip's trajectory and the
  goal, in a perspective view drawn to scale, with a top view (x-y) and a side view (x-z) in
  which the obstacles are outlines and the links their exact projected capsules, so that a
  reader can judge clearances;
* :func:`task_error_figure`: the end-effector position error (and orientation error on a
  twin axis) against time.

Inputs are in metres and radians, as everywhere in fps-qp; the figures show millimetres and
degrees (the planar figures of :mod:`fps_qp.plots` do the same). The functions build a
:class:`matplotlib.figure.Figure` without pyplot (no global state, no backend switch: PNGs
are rendered with Agg), write it when given ``out`` and return it.

The colours follow :mod:`fps_qp.plots`: obstacles grey, planned path dashed red, tip trace
dark grey, start green, goal a gold star, base a black square, snapshots coloured by time
on plasma.

Every drawn artist carries a ``gid`` (``"obstacle-sphere"``, ``"obstacle-cylinder"``,
``"snapshot"``, ``"path"``, ``"tip-trajectory"``, ``"goal"``, ...) so that tests and callers
can find them.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Iterable, Sequence

import numpy as np

__all__ = ["arm_figure_3d", "task_error_figure"]

_MAX_POINTS = 20000   # time series are decimated to at most this many samples
_SPHERE_COLOR = "#7d8ea3"   # slate grey: told apart from the cylinders' darker grey
_CYLINDER_COLOR = "0.35"
_PATH_COLOR = "tab:red"
_TIP_COLOR = "0.25"
_DPI = 130


# -- input checks ---------------------------------------------------------------------------

def _points(name: str, value: Any, width: int = 3, allow_empty: bool = False) -> np.ndarray:
    """``value`` as a finite float array of shape (p, width), or a ValueError naming it."""
    arr = np.asarray(value, dtype=float)
    if arr.ndim != 2 or arr.shape[1] != width:
        raise ValueError(f"{name} must have shape (p, {width}) (one point per row, in metres), "
                         f"got shape {arr.shape}")
    if not allow_empty and arr.shape[0] == 0:
        raise ValueError(f"{name} is empty")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} holds non-finite values")
    return arr


def _vector(name: str, value: Any, size: int = 3) -> np.ndarray:
    arr = np.asarray(value, dtype=float).reshape(-1)
    if arr.size != size or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be {size} finite values, got {np.asarray(value).tolist()!r}")
    return arr


def _check_frames(frames: Any) -> list[np.ndarray]:
    if isinstance(frames, np.ndarray) and frames.ndim == 2:
        frames = [frames]
    frames = list(frames)
    if not frames:
        raise ValueError("frames is empty: give at least one (n+1, 3) array of joint points")
    out = [_points(f"frames[{k}]", f) for k, f in enumerate(frames)]
    first = out[0].shape[0]
    if first < 2:
        raise ValueError(f"frames[0] has {first} point; an arm needs at least 2 (a joint and the end-effector)")
    for k, f in enumerate(out):
        if f.shape[0] != first:
            raise ValueError(f"frames[{k}] has {f.shape[0]} points but frames[0] has {first}: every snapshot "
                             "must be the same arm (its n+1 joint points: joint origins then the end-effector)")
    return out


def _check_obstacles(obstacles: Any) -> list[tuple[str, np.ndarray, float]]:
    """``(shape, centre, radius)`` per obstacle; accepts Obstacles, a Scene or None."""
    if obstacles is None:
        return []
    obstacles = getattr(obstacles, "obstacles", obstacles)   # a Scene
    out = []
    for k, o in enumerate(obstacles):
        shape = getattr(o, "shape", None)
        center = np.asarray(getattr(o, "center", np.nan), dtype=float).reshape(-1)
        radius = float(getattr(o, "radius", np.nan))
        if shape not in ("sphere", "cylinder"):
            raise ValueError(f"obstacles[{k}]: shape must be 'sphere' or 'cylinder', got {shape!r}")
        want = 3 if shape == "sphere" else 2
        if center.size != want or not np.all(np.isfinite(center)):
            raise ValueError(f"obstacles[{k}]: a {shape}'s centre needs {want} finite values, got {center.tolist()}")
        if not (math.isfinite(radius) and radius > 0):
            raise ValueError(f"obstacles[{k}]: radius must be > 0, got {radius}")
        out.append((shape, center, radius))
    return out


def _check_radii(link_radii: Any, links: int) -> np.ndarray | None:
    if link_radii is None:
        return None
    radii = np.asarray(link_radii, dtype=float).reshape(-1)
    if radii.size == 1:
        radii = np.full(links, float(radii[0]))
    if radii.size != links:
        raise ValueError(f"link_radii must be one value or one per link ({links} links for "
                         f"{links + 1} joint points), got {radii.size}")
    if not np.all(np.isfinite(radii)) or np.any(radii < 0):
        raise ValueError("link_radii must be finite and >= 0")
    return radii


# -- geometry helpers -----------------------------------------------------------------------

def _snapshot_picks(count: int, most: int) -> np.ndarray:
    """Indices of the frames drawn: all when few, else ``most`` spread evenly, ends included."""
    if count <= most:
        return np.arange(count)
    return np.unique(np.linspace(0, count - 1, most).round().astype(int))


def _hull(points: np.ndarray) -> np.ndarray:
    """Convex hull of 2-D points (Andrew's monotone chain), counter-clockwise."""
    pts = np.unique(np.round(points, 9), axis=0)
    if len(pts) < 3:
        return pts
    pts = pts[np.lexsort((pts[:, 1], pts[:, 0]))]

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list[np.ndarray] = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    upper: list[np.ndarray] = []
    for p in pts[::-1]:
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1])


_CIRCLE = np.column_stack([np.cos(np.linspace(0, 2 * np.pi, 40, endpoint=False)),
                           np.sin(np.linspace(0, 2 * np.pi, 40, endpoint=False))])


def _stadium(a: np.ndarray, b: np.ndarray, r: float) -> np.ndarray:
    """Outline of the 2-D capsule of radius r around segment a-b: the exact projection of a
    3-D capsule onto a coordinate plane."""
    return _hull(np.vstack([a + r * _CIRCLE, b + r * _CIRCLE]))


def _bounds(frames: list[np.ndarray], extra: Iterable[np.ndarray],
            obstacles: list[tuple[str, np.ndarray, float]], radii: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper corner [m] of the box the 3-D view shows, padded, floor included."""
    arm = np.vstack(frames)
    pad_arm = float(radii.max()) if radii is not None and radii.size else 0.0   # the links' capsules
    lo = arm.min(axis=0) - pad_arm
    hi = arm.max(axis=0) + pad_arm
    others = [e for e in extra if e is not None and len(e)]
    if others:
        pts = np.vstack(others)
        lo, hi = np.minimum(lo, pts.min(axis=0)), np.maximum(hi, pts.max(axis=0))
    for shape, c, r in obstacles:
        if shape == "sphere":
            lo, hi = np.minimum(lo, c - r), np.maximum(hi, c + r)
        else:
            lo[:2], hi[:2] = np.minimum(lo[:2], c - r), np.maximum(hi[:2], c + r)
    span = hi - lo
    margin = 0.06 * float(span.max()) + 1e-3
    # the floor z = 0 (the base stands on it), lower only when something reaches below it
    floor = min(0.0, lo[2] - margin) if lo[2] < -1e-9 else 0.0
    lo = lo - margin
    hi = hi + margin
    lo[2] = floor
    return lo, hi


# -- the arm figure -------------------------------------------------------------------------

def arm_figure_3d(frames: Sequence[np.ndarray] | np.ndarray, obstacles: Any = (), path: np.ndarray | None = None,
                  goal: np.ndarray | None = None, link_radii: float | Sequence[float] | None = None,
                  base: np.ndarray | None = None, out: str | Path | None = None, title: str | None = None,
                  trajectory_tip: np.ndarray | None = None, *, times: Sequence[float] | None = None,
                  influence: float | None = None, max_snapshots: int = 8, side_views: bool = True,
                  elev: float = 24.0, azim: float = -60.0):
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
    import matplotlib
    from matplotlib.colors import ListedColormap
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    from matplotlib.patches import Circle, Patch, Polygon, Rectangle

    frames = _check_frames(frames)
    n_points = frames[0].shape[0]
    obs = _check_obstacles(obstacles)
    radii = _check_radii(link_radii, n_points - 1)
    path_arr = _points("path", path, allow_empty=True) if path is not None else None
    tip_arr = _points("trajectory_tip", trajectory_tip, allow_empty=True) if trajectory_tip is not None else None
    goal_v = _vector("goal", goal) if goal is not None else None
    base_v = _vector("base", base) if base is not None else None
    if times is not None:
        times = np.asarray(times, dtype=float).reshape(-1)
        if times.size != len(frames):
            raise ValueError(f"times has {times.size} values but there are {len(frames)} frames")
    if max_snapshots < 2:
        raise ValueError(f"max_snapshots must be >= 2, got {max_snapshots}")
    if influence is not None and not (math.isfinite(influence) and influence >= 0):
        raise ValueError(f"influence must be a finite distance >= 0, got {influence}")

    lo, hi = _bounds(frames, [path_arr, tip_arr, goal_v[None] if goal_v is not None else None,
                              base_v[None] if base_v is not None else None], obs, radii)
    lo_mm, hi_mm = lo * 1000, hi * 1000
    span_mm = hi_mm - lo_mm
    z_floor, z_top = lo_mm[2], hi_mm[2]

    if side_views:
        fig = Figure(figsize=(12.0, 7.4), layout="constrained")
        grid = fig.add_gridspec(2, 2, width_ratios=[1.3, 1.0])
        ax = fig.add_subplot(grid[:, 0], projection="3d", computed_zorder=False)
        top = fig.add_subplot(grid[0, 1])
        side = fig.add_subplot(grid[1, 1])
        views = [(top, (0, 1), "top view (x-y)"), (side, (0, 2), "side view (x-z)")]
    else:
        fig = Figure(figsize=(8.4, 7.2), layout="constrained")
        ax = fig.add_subplot(projection="3d", computed_zorder=False)
        views = []
    # computed_zorder=False: matplotlib sorts whole 3-D collections by depth, which puts a
    # translucent sphere over a link that passes in front of it; instead the obstacles are
    # drawn first and the arm over them, and the 2-D views carry the exact clearances.

    # --- obstacles, 3-D
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, 36), np.linspace(0, np.pi, 19))
    # with computed_zorder off, the obstacles are drawn farthest first
    toward_camera = np.array([math.cos(math.radians(elev)) * math.cos(math.radians(azim)),
                              math.cos(math.radians(elev)) * math.sin(math.radians(azim)),
                              math.sin(math.radians(elev))])

    def depth(item: tuple[str, np.ndarray, float]) -> float:
        shape, c, _ = item
        centre = c if shape == "sphere" else np.array([c[0], c[1], 0.5 * (lo[2] + hi[2])])
        return float(centre @ toward_camera)

    for shape, c, r in sorted(obs, key=depth):
        c_mm, r_mm = c * 1000, r * 1000
        if shape == "sphere":
            xs = c_mm[0] + r_mm * np.cos(u) * np.sin(v)
            ys = c_mm[1] + r_mm * np.sin(u) * np.sin(v)
            zs = c_mm[2] + r_mm * np.cos(v)
            surf = ax.plot_surface(xs, ys, zs, color=_SPHERE_COLOR, alpha=0.35, linewidth=0, shade=True,
                                   antialiased=True, zorder=1)
            surf.set_gid("obstacle-sphere")
            foot = ax.plot(c_mm[0] + r_mm * np.cos(u[0]), c_mm[1] + r_mm * np.sin(u[0]),
                           np.full(u.shape[1], z_floor), color=_SPHERE_COLOR, lw=0.8, alpha=0.7, zorder=0.5)[0]
            foot.set_gid("obstacle-shadow")
        else:
            theta, zz = np.meshgrid(np.linspace(0, 2 * np.pi, 36), np.linspace(z_floor, z_top, 2))
            surf = ax.plot_surface(c_mm[0] + r_mm * np.cos(theta), c_mm[1] + r_mm * np.sin(theta), zz,
                                   color=_CYLINDER_COLOR, alpha=0.28, linewidth=0, shade=True, zorder=1)
            surf.set_gid("obstacle-cylinder")
            for z in (z_floor, z_top):
                rim = ax.plot(c_mm[0] + r_mm * np.cos(theta[0]), c_mm[1] + r_mm * np.sin(theta[0]),
                              np.full(theta.shape[1], z), color=_CYLINDER_COLOR, lw=0.8, alpha=0.8, zorder=0.5)[0]
                rim.set_gid("obstacle-rim")

    # --- arm snapshots
    picks = _snapshot_picks(len(frames), max_snapshots)
    # plasma without its palest yellow, as in fps_qp.plots, so that the first snapshot shows on white
    cmap = ListedColormap(matplotlib.colormaps["plasma_r"](np.linspace(0.15, 1.0, 256)))
    # points per millimetre on the 3-D axes, roughly: the box takes ~ 70 % of the axes' width
    fig_w_pt = fig.get_figwidth() * 72 * (0.6 if side_views else 1.0) * 0.7
    pt_per_mm = fig_w_pt / max(math.hypot(span_mm[0], span_mm[1]), 1e-9)

    def label_of(which: str, k: int) -> str:
        when = f" (t = {times[k]:.3g} s)" if times is not None else f" (frame {k})"
        return which + when

    legend_items: list[tuple[Any, str]] = []
    for rank, k in enumerate(picks):
        pts = frames[k] * 1000
        ends = rank == 0 or rank == len(picks) - 1
        color = cmap(rank / max(len(picks) - 1, 1))
        alpha = 1.0 if ends else 0.35
        lw = 2.4 if ends else 1.3
        if radii is not None and ends:
            for i in range(n_points - 1):
                w = float(np.clip(2 * radii[i] * 1000 * pt_per_mm, 2.0, 28.0))
                cap = ax.plot(pts[i:i + 2, 0], pts[i:i + 2, 1], pts[i:i + 2, 2], color=color, lw=w, alpha=0.14,
                              solid_capstyle="round", zorder=3)[0]
                cap.set_gid("capsule")
        line = ax.plot(pts[:, 0], pts[:, 1], pts[:, 2], "-", color=color, lw=lw, alpha=alpha, zorder=4,
                       solid_capstyle="round")[0]
        line.set_gid("snapshot")
        joints = ax.plot(pts[:-1, 0], pts[:-1, 1], pts[:-1, 2], "o", color=color, ms=4.5 if ends else 2.5,
                         alpha=alpha, mec="black" if ends else color, mew=0.5, zorder=4.5)[0]
        joints.set_gid("joints")
        if base_v is not None:
            b = base_v * 1000
            ped = ax.plot([b[0], pts[0, 0]], [b[1], pts[0, 1]], [b[2], pts[0, 2]], color="0.3", lw=lw + 1,
                          alpha=alpha, zorder=3.5, solid_capstyle="round")[0]
            ped.set_gid("pedestal")
        if rank == 0:
            legend_items.append((Line2D([], [], color=color, lw=2.4, marker="o", ms=4.5, mec="black"),
                                 label_of("first snapshot", k)))
        elif rank == len(picks) - 1:
            legend_items.append((Line2D([], [], color=color, lw=2.4, marker="o", ms=4.5, mec="black"),
                                 label_of("last snapshot", k)))
    if len(picks) > 2:
        legend_items.insert(1, (Line2D([], [], color=cmap(0.5), lw=1.3, alpha=0.5),
                                f"{len(picks) - 2} snapshots between (faded)"))
    # the last pose's shadow on the floor: a depth cue
    last = frames[picks[-1]] * 1000
    shadow = ax.plot(last[:, 0], last[:, 1], np.full(n_points, z_floor), color="0.6", lw=1.6, alpha=0.6,
                     zorder=0.6, solid_capstyle="round")[0]
    shadow.set_gid("arm-shadow")

    # --- path, tip trajectory, start, goal, base
    if path_arr is not None and len(path_arr):
        p = path_arr * 1000
        h = ax.plot(p[:, 0], p[:, 1], p[:, 2], "--", color=_PATH_COLOR, lw=1.4, zorder=5)[0]
        h.set_gid("path")
        legend_items.append((h, f"planned path ({len(p)} waypoints)"))
    if tip_arr is not None and len(tip_arr):
        t = tip_arr[_decimate(len(tip_arr))] * 1000
        h = ax.plot(t[:, 0], t[:, 1], t[:, 2], "-", color=_TIP_COLOR, lw=1.0, zorder=5)[0]
        h.set_gid("tip-trajectory")
        legend_items.append((h, "tip trajectory"))
    start = frames[0][-1] * 1000
    h = ax.plot(*start[:, None], "o", color="tab:green", ms=8, mec="black", zorder=6)[0]
    h.set_gid("start")
    legend_items.append((h, "start (tip)"))
    if goal_v is not None:
        g = goal_v * 1000
        h = ax.plot(*g[:, None], "*", color="gold", ms=15, mec="black", zorder=6)[0]
        h.set_gid("goal")
        legend_items.append((h, "goal"))
    if base_v is not None:
        h = ax.plot(*(base_v * 1000)[:, None], "s", color="black", ms=8, zorder=6)[0]
        h.set_gid("base")
        legend_items.append((h, "base"))
    if any(s == "sphere" for s, _, _ in obs):
        legend_items.append((Patch(facecolor=_SPHERE_COLOR, alpha=0.5, edgecolor="black", lw=0.6), "sphere"))
    if any(s == "cylinder" for s, _, _ in obs):
        legend_items.append((Patch(facecolor=_CYLINDER_COLOR, alpha=0.4, edgecolor="black", lw=0.6),
                             "vertical cylinder (infinite; drawn floor to top)"))
    if influence and views:
        legend_items.append((Line2D([], [], color="0.3", ls=":", lw=0.9),
                             f"influence d0 = {influence * 1000:g} mm (2-D views)"))

    ax.set_xlim(lo_mm[0], hi_mm[0])
    ax.set_ylim(lo_mm[1], hi_mm[1])
    ax.set_zlim(z_floor, z_top)
    ax.set_box_aspect(tuple(span_mm), zoom=0.95)   # equal scale on x, y, z: spheres stay round
    ax.view_init(elev=elev, azim=azim)
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    ax.zaxis.set_rotate_label(False)
    ax.set_zlabel("z [mm]", rotation=90)
    ax.tick_params(labelsize=8)
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        axis.pane.set_alpha(0.25)

    # --- the 2-D views
    for view, (i, j), name in views:
        for shape, c, r in obs:
            c_mm, r_mm = c * 1000, r * 1000
            if shape == "sphere" or j == 1:      # a circle: any sphere, and a cylinder seen from the top
                patch = Circle((c_mm[i], c_mm[j]), r_mm, facecolor=_SPHERE_COLOR if shape == "sphere" else
                               _CYLINDER_COLOR, alpha=0.45, edgecolor="black", lw=0.9, zorder=2)
                grown = Circle((c_mm[i], c_mm[j]), r_mm + (influence or 0) * 1000, facecolor="none",
                               edgecolor="0.3", lw=0.9, ls=":", zorder=2)
            else:                                 # a cylinder seen from the side: a band
                patch = Rectangle((c_mm[i] - r_mm, z_floor), 2 * r_mm, z_top - z_floor, facecolor=_CYLINDER_COLOR,
                                  alpha=0.3, edgecolor="black", lw=0.9, zorder=2)
                d0 = (influence or 0) * 1000
                grown = Rectangle((c_mm[i] - r_mm - d0, z_floor), 2 * (r_mm + d0), z_top - z_floor,
                                  facecolor="none", edgecolor="0.3", lw=0.9, ls=":", zorder=2)
            patch.set_gid(f"obstacle-{shape}")
            view.add_patch(patch)
            if influence:
                grown.set_gid("influence")
                view.add_patch(grown)
        for rank, k in enumerate(picks):
            pts = frames[k][:, [i, j]] * 1000
            ends = rank == 0 or rank == len(picks) - 1
            color = cmap(rank / max(len(picks) - 1, 1))
            alpha = 1.0 if ends else 0.35
            if radii is not None and ends:
                for s in range(n_points - 1):
                    if radii[s] > 0:
                        poly = Polygon(_stadium(pts[s], pts[s + 1], radii[s] * 1000), closed=True,
                                       facecolor=color, alpha=0.15, edgecolor=color, lw=0.6, zorder=3)
                        poly.set_gid("capsule")
                        view.add_patch(poly)
            line = view.plot(pts[:, 0], pts[:, 1], "-", color=color, lw=2.0 if ends else 1.1, alpha=alpha,
                             zorder=4, solid_capstyle="round")[0]
            line.set_gid("snapshot")
            view.plot(pts[:-1, 0], pts[:-1, 1], "o", color=color, ms=3.5 if ends else 2, alpha=alpha,
                      zorder=4.5)[0].set_gid("joints")
            if base_v is not None:
                view.plot([base_v[i] * 1000, pts[0, 0]], [base_v[j] * 1000, pts[0, 1]], color="0.3", lw=2.0,
                          alpha=alpha, zorder=3.5)[0].set_gid("pedestal")
        if path_arr is not None and len(path_arr):
            view.plot(path_arr[:, i] * 1000, path_arr[:, j] * 1000, "--", color=_PATH_COLOR, lw=1.2,
                      zorder=5)[0].set_gid("path")
        if tip_arr is not None and len(tip_arr):
            t = tip_arr[_decimate(len(tip_arr))]
            view.plot(t[:, i] * 1000, t[:, j] * 1000, color=_TIP_COLOR, lw=0.9,
                      zorder=5)[0].set_gid("tip-trajectory")
        view.plot(start[i], start[j], "o", color="tab:green", ms=7, mec="black", zorder=6,
                  clip_on=False)[0].set_gid("start")
        if goal_v is not None:
            view.plot(goal_v[i] * 1000, goal_v[j] * 1000, "*", color="gold", ms=13, mec="black",
                      zorder=6, clip_on=False)[0].set_gid("goal")
        if base_v is not None:
            view.plot(base_v[i] * 1000, base_v[j] * 1000, "s", color="black", ms=7, zorder=6,
                      clip_on=False)[0].set_gid("base")
        if j == 2:
            view.axhline(0.0, color="0.4", lw=0.8, zorder=1)   # the floor
        view.set_xlim(lo_mm[i], hi_mm[i])
        view.set_ylim(lo_mm[j], hi_mm[j])
        view.set_aspect("equal", adjustable="box")
        view.set_xlabel("x [mm]")
        view.set_ylabel("y [mm]" if j == 1 else "z [mm]")
        view.set_title(name, fontsize=9)
        view.grid(alpha=0.3)
        view.tick_params(labelsize=8)

    fig.legend([h for h, _ in legend_items], [s for _, s in legend_items], loc="outside lower center",
               ncols=min(len(legend_items), 4), fontsize=8, framealpha=0.9)
    fig.suptitle(title or "Arm configurations along the motion (3-D, to scale)", fontsize=11)
    if out is not None:
        _save(fig, out)
    return fig


# -- the error figure -----------------------------------------------------------------------

def _decimate(n: int) -> slice:
    return slice(None, None, max(1, math.ceil(n / _MAX_POINTS)))


def _series(name: str, value: Any, length: int) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim != 1 or arr.size != length:
        raise ValueError(f"{name} must have shape ({length},) like time_s, got shape {arr.shape}")
    return arr


def _use_log(values: np.ndarray) -> bool:
    positive = values[np.isfinite(values) & (values > 0)]
    return positive.size > 1 and float(positive.max()) > 20 * float(positive.min())


def task_error_figure(time_s: np.ndarray, position_error_m: np.ndarray,
                      orientation_error_rad: np.ndarray | None = None, tolerance_m: float | None = None,
                      out: str | Path | None = None, *, title: str | None = None,
                      orientation_tolerance_rad: float | None = None, log: bool | None = None):
    """End-effector error against time: position [mm], orientation [deg] on a twin axis.

    Args:
        time_s: Times [s], shape (t,).
        position_error_m: Distance of the tip from its goal [m], shape (t,).
        orientation_error_rad: Angle between the end-effector's orientation and its goal
            [rad], shape (t,), or None.
        tolerance_m: Position tolerance [m]: a dashed red line.
        out: Where to write the PNG; None: do not write.
        title: Title of the figure.
        orientation_tolerance_rad: Orientation tolerance [rad]: a dotted orange line.
        log: Log scale on the error axes; None: when the errors span more than a factor of 20
            (zeros are then not drawn: they have no place on a log axis).

    Returns:
        The :class:`matplotlib.figure.Figure`.

    Raises:
        ValueError: Series of different lengths or not one-dimensional.
    """
    from matplotlib.figure import Figure

    t = np.asarray(time_s, dtype=float)
    if t.ndim != 1 or t.size == 0:
        raise ValueError(f"time_s must be a non-empty 1-D array, got shape {t.shape}")
    pos = _series("position_error_m", position_error_m, t.size) * 1000
    ori = (np.degrees(_series("orientation_error_rad", orientation_error_rad, t.size))
           if orientation_error_rad is not None else None)
    s = _decimate(t.size)
    fig = Figure(figsize=(8, 4.4), layout="constrained")
    ax = fig.add_subplot()
    pos_log = _use_log(pos) if log is None else log
    shown = np.where(pos > 0, pos, np.nan) if pos_log else pos
    handles = [ax.plot(t[s], shown[s], color="tab:purple", lw=1.6,
                       label="position error" + (" (left axis)" if ori is not None else ""))[0]]
    handles[0].set_gid("position-error")
    if tolerance_m is not None:
        h = ax.axhline(tolerance_m * 1000, color="tab:red", ls="--", lw=1,
                       label=f"position tolerance {tolerance_m * 1000:g} mm")
        h.set_gid("tolerance")
        handles.append(h)
    if pos_log:
        ax.set_yscale("log")
    else:
        ax.set_ylim(bottom=0)
    ax.set_ylabel("position error [mm]" + (" (log scale)" if pos_log else ""))
    ax.set_xlabel("time t [s]")
    ax.grid(alpha=0.3, which="both")
    if ori is not None:
        bx = ax.twinx()
        ori_log = _use_log(ori) if log is None else log
        shown_o = np.where(ori > 0, ori, np.nan) if ori_log else ori
        h = bx.plot(t[s], shown_o[s], color="tab:orange", lw=1.3, label="orientation error (right axis)")[0]
        h.set_gid("orientation-error")
        handles.append(h)
        if orientation_tolerance_rad is not None:
            h = bx.axhline(math.degrees(orientation_tolerance_rad), color="tab:orange", ls=":", lw=1,
                           label=f"orientation tolerance {math.degrees(orientation_tolerance_rad):g} deg")
            h.set_gid("orientation-tolerance")
            handles.append(h)
        if ori_log:
            bx.set_yscale("log")
        else:
            bx.set_ylim(bottom=0)
        bx.set_ylabel("orientation error [deg]" + (" (log scale)" if ori_log else ""), color="tab:orange")
        bx.tick_params(axis="y", colors="tab:orange")
    ax.set_xlim(t[0], t[-1] if t[-1] > t[0] else t[0] + 1)
    ax.legend(handles, [h.get_label() for h in handles], fontsize=8, loc="upper right", framealpha=0.9)
    ax.set_title(title or "End-effector error", fontsize=10)
    if out is not None:
        _save(fig, out)
    return fig


def _save(fig, out: str | Path) -> Path:
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=_DPI)
    return out
