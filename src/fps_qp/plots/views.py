"""The drawing of obstacles, paths and arms, written once for 2-D and 3-D axes.

A view projects points given in metres onto its axes, in millimetres:

* :class:`PlaneView`: a 2-D axes showing two coordinates (x-y from the top, x-z from the
  side); a sphere is a disc, a vertical cylinder a disc from the top and a band from the
  side, links are their exact projected capsules, the influence distance d0 is dotted;
* :class:`SpaceView`: a 3-D axes; obstacles are translucent surfaces drawn farthest first
  with a shadow on the floor, links thick translucent lines.

:func:`draw_arm_scene` draws an :class:`~fps_qp.plots.drawing.ArmDrawing` into any view
through the views' :meth:`line`, :meth:`obstacle` and :meth:`capsule`: the planar arm figure,
the 3-D arm figure and its top and side views all go through it.

Every artist carries a ``gid`` (``"obstacle-sphere"``, ``"obstacle-cylinder"``,
``"influence"``, ``"snapshot"``, ``"joints"``, ``"capsule"``, ``"pedestal"``, ``"path"``,
``"tip-trajectory"``, ``"start"``, ``"goal"``, ``"base"``) so that tests and callers can
find them.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .drawing import ArmDrawing, ObstacleShape
from .style import CYLINDER_COLOR, PATH_COLOR, SPHERE_COLOR, TIP_COLOR, decimate, time_colormap

__all__ = ["PlaneView", "SpaceView", "draw_arm_scene", "draw_obstacles", "draw_snapshots", "draw_path", "draw_markers",
           "snapshot_colors", "OBSTACLE_LABELS", "PLANAR_OBSTACLE_LABELS"]

#: Legend entries of the obstacle shapes in 3-D, and in a planar figure (where a cylinder is a disc).
OBSTACLE_LABELS = {"sphere": "sphere", "cylinder": "vertical cylinder (infinite; drawn floor to top)",
                   "solid": "box, capsule, cylinder or mesh", "plane": "half-space (floor, wall)"}
PLANAR_OBSTACLE_LABELS = {"sphere": "sphere", "cylinder": "obstacle"}
_COLORS = {"sphere": SPHERE_COLOR, "cylinder": CYLINDER_COLOR, "solid": "#b08d6a", "plane": "#c9c3b8"}
_CIRCLE = np.column_stack([np.cos(np.linspace(0, 2 * np.pi, 40, endpoint=False)),
                           np.sin(np.linspace(0, 2 * np.pi, 40, endpoint=False))])
Legend = dict[str, Any]


class PlaneView:
    """A 2-D axes showing coordinates ``plane`` of the scene, in millimetres.

    Args:
        ax: The matplotlib axes.
        plane: The two coordinates shown: ``(0, 1)`` x-y, ``(0, 2)`` x-z.
        z_range: Lowest and highest z drawn [m]: where a cylinder's band ends in a side view.
        scale: Factor on line widths and marker sizes (a small side view draws thinner).
    """

    shows_influence = True   # d0 is drawn: dotted outlines
    clips_markers = False    # start, goal and base are drawn whole at the axes' edge

    def __init__(self, ax, plane: tuple[int, int] = (0, 1), z_range: tuple[float, float] = (0.0, 1.0),
                 scale: float = 1.0) -> None:
        self.ax, self.plane, self.z_range, self.scale = ax, plane, z_range, scale

    def line(self, points: np.ndarray, fmt: str, gid: str, **style):
        """``ax.plot`` of the points' shown coordinates [mm]; one point or shape (p, 3)."""
        pts = np.atleast_2d(points)[:, list(self.plane)] * 1000
        artist = self.ax.plot(pts[:, 0], pts[:, 1], fmt, **style)[0]
        artist.set_gid(gid)
        return artist

    def order(self, obstacles: list[ObstacleShape]) -> list[ObstacleShape]:
        return obstacles

    def obstacle(self, shape: str, center: np.ndarray, radius: float, influence: float):
        """A disc (or a cylinder's band in a side view), with its influence distance dotted;
        the other shapes' outline (their triangles' projected hull), without it."""
        from matplotlib.patches import Circle, Polygon, Rectangle

        if shape in ("solid", "plane"):
            outline = _hull(center.reshape(-1, 3)[:, list(self.plane)] * 1000)
            patch = Polygon(outline, closed=True, facecolor=_COLORS[shape], alpha=0.55 if shape == "solid" else 0.3,
                            edgecolor="black", lw=0.7, zorder=1.5)
            patch.set_gid(f"obstacle-{shape}")
            self.ax.add_patch(patch)
            return patch

        i, j = self.plane
        c, r, d0 = center * 1000, radius * 1000, influence * 1000
        style = dict(facecolor=_COLORS[shape], alpha=0.85, edgecolor="black", lw=0.9, zorder=2)
        ring = dict(facecolor="none", edgecolor="0.3", lw=0.9, ls=":", zorder=2)
        if shape == "cylinder" and j == 2:    # from the side: a band from the floor to the top
            z0, z1 = (z * 1000 for z in self.z_range)
            patch = Rectangle((c[i] - r, z0), 2 * r, z1 - z0, **{**style, "alpha": 0.4})
            grown = Rectangle((c[i] - r - d0, z0), 2 * (r + d0), z1 - z0, **ring)
        else:
            patch = Circle((c[i], c[j]), r, **style)
            grown = Circle((c[i], c[j]), r + d0, **ring)
        patch.set_gid(f"obstacle-{shape}")
        self.ax.add_patch(patch)
        if d0 > 0:
            grown.set_gid("influence")
            self.ax.add_patch(grown)
        return patch

    def capsule(self, a: np.ndarray, b: np.ndarray, radius: float, color) -> None:
        """The exact outline of the link's capsule projected onto the plane."""
        from matplotlib.patches import Polygon

        pa, pb = (np.asarray(p)[list(self.plane)] * 1000 for p in (a, b))
        outline = _hull(np.vstack([pa + radius * 1000 * _CIRCLE, pb + radius * 1000 * _CIRCLE]))
        poly = Polygon(outline, closed=True, facecolor=color, alpha=0.15, edgecolor=color, lw=0.6, zorder=3)
        poly.set_gid("capsule")
        self.ax.add_patch(poly)


class SpaceView:
    """A 3-D axes over the box ``lo``-``hi`` [m], looked at from ``elev``, ``azim`` [deg].

    Args:
        pt_per_mm: Points per millimetre on the axes, roughly: the width of a link drawn
            as a line of its capsule's diameter.
    """

    shows_influence = False
    clips_markers = True     # unclipped 3-D artists upset the constrained layout

    def __init__(self, ax, lo: np.ndarray, hi: np.ndarray, elev: float, azim: float, pt_per_mm: float) -> None:
        self.ax, self.lo, self.hi, self.scale, self.pt_per_mm = ax, lo, hi, 1.0, pt_per_mm
        e, a = math.radians(elev), math.radians(azim)
        self.toward_camera = np.array([math.cos(e) * math.cos(a), math.cos(e) * math.sin(a), math.sin(e)])

    def line(self, points: np.ndarray, fmt: str, gid: str, **style):
        pts = np.atleast_2d(points) * 1000
        artist = self.ax.plot(pts[:, 0], pts[:, 1], pts[:, 2], fmt, **style)[0]
        artist.set_gid(gid)
        return artist

    def order(self, obstacles: list[ObstacleShape]) -> list[ObstacleShape]:
        """Farthest first: with ``computed_zorder`` off, matplotlib paints in this order."""
        def depth(item: ObstacleShape) -> float:
            shape, c, _ = item
            if shape == "plane":
                return -math.inf       # a floor or a wall behind everything
            if shape == "solid":
                return float(c.reshape(-1, 3).mean(axis=0) @ self.toward_camera)
            centre = c if shape == "sphere" else np.array([c[0], c[1], 0.5 * (self.lo[2] + self.hi[2])])
            return float(centre @ self.toward_camera)
        return sorted(obstacles, key=depth)

    def obstacle(self, shape: str, center: np.ndarray, radius: float, influence: float):
        """A translucent sphere with its outline on the floor, or a cylinder floor to top; the
        other shapes as their translucent triangles (a half-space: its plane inside the box)."""
        if shape in ("solid", "plane"):
            from mpl_toolkits.mplot3d.art3d import Poly3DCollection

            faces = center if shape == "solid" else _plane_in_box(center, self.lo, self.hi)
            surface = Poly3DCollection(faces * 1000, facecolor=_COLORS[shape], alpha=0.3 if shape == "solid" else 0.22,
                                       edgecolor=(0.3, 0.3, 0.3, 0.25), lw=0.3, zorder=1)
            surface.set_gid(f"obstacle-{shape}")
            self.ax.add_collection3d(surface)
            return surface
        c, r = center * 1000, radius * 1000
        z_floor, z_top = self.lo[2] * 1000, self.hi[2] * 1000
        theta = np.linspace(0, 2 * np.pi, 36)
        ring = np.column_stack([c[0] + r * np.cos(theta), c[1] + r * np.sin(theta)]) / 1000
        if shape == "sphere":
            u, v = np.meshgrid(theta, np.linspace(0, np.pi, 19))
            xs, ys, zs = c[0] + r * np.cos(u) * np.sin(v), c[1] + r * np.sin(u) * np.sin(v), c[2] + r * np.cos(v)
            rims, rim_gid, alpha = [z_floor], "obstacle-shadow", 0.35
        else:
            xs, zs = np.meshgrid(c[0] + r * np.cos(theta), np.array([z_floor, z_top]))
            ys = np.meshgrid(c[1] + r * np.sin(theta), [0, 0])[0]
            rims, rim_gid, alpha = [z_floor, z_top], "obstacle-rim", 0.28
        surface = self.ax.plot_surface(xs, ys, zs, color=_COLORS[shape], alpha=alpha, linewidth=0, shade=True,
                                       antialiased=True, zorder=1)
        surface.set_gid(f"obstacle-{shape}")
        for z in rims:
            self.line(np.column_stack([ring, np.full(len(ring), z / 1000)]), "-", rim_gid, color=_COLORS[shape],
                      lw=0.8, alpha=0.75, zorder=0.5)
        return surface

    def capsule(self, a: np.ndarray, b: np.ndarray, radius: float, color) -> None:
        """A thick translucent line as wide as the capsule, roughly."""
        width = float(np.clip(2 * radius * 1000 * self.pt_per_mm, 2.0, 28.0))
        self.line(np.vstack([a, b]), "-", "capsule", color=color, lw=width, alpha=0.14, solid_capstyle="round",
                  zorder=3)

    def floor_shadow(self, points: np.ndarray) -> None:
        """The arm's points dropped onto the floor: a depth cue."""
        flat = np.column_stack([points[:, :2], np.full(len(points), self.lo[2])])
        self.line(flat, "-", "arm-shadow", color="0.6", lw=1.6, alpha=0.6, zorder=0.6, solid_capstyle="round")


View = PlaneView | SpaceView


def _plane_in_box(triangles: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """The polygon (1, k, 3) [m] where the plane of ``triangles`` cuts the box ``lo``-``hi``
    (its edges' crossings, in order around their centre); empty when it misses the box."""
    a, b, c = triangles[0]
    normal = np.cross(b - a, c - a)
    normal /= np.linalg.norm(normal)
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    side = (corners - a) @ normal
    points = [corners[i] + side[i] / (side[i] - side[j]) * (corners[j] - corners[i])
              for i in range(8) for j in range(i + 1, 8)
              if np.count_nonzero(corners[i] != corners[j]) == 1 and side[i] * side[j] < 0]
    points += [corners[i] for i in range(8) if side[i] == 0]
    if len(points) < 3:
        return np.zeros((0, 3, 3))
    points = np.array(points)
    middle = points.mean(axis=0)
    u = points[0] - middle
    u /= max(np.linalg.norm(u), 1e-300)
    v = np.cross(normal, u)
    order = np.argsort(np.arctan2((points - middle) @ v, (points - middle) @ u))
    return points[order][None]


def snapshot_colors(arm: ArmDrawing) -> list:
    """The colour of each drawn snapshot: its time on :func:`time_colormap`, first to last."""
    cmap = time_colormap()
    count = len(arm.frames)
    if arm.times is not None and arm.times[-1] > arm.times[0]:
        fractions = (arm.times - arm.times[0]) / (arm.times[-1] - arm.times[0])
    else:
        fractions = np.arange(count) / max(count - 1, 1)
    return [cmap(f) for f in fractions]


def draw_obstacles(view: View, obstacles: list[ObstacleShape], influence: float = 0.0,
                   legend: Legend | None = None, labels: dict[str, str] = OBSTACLE_LABELS) -> None:
    """Every obstacle, farthest first in 3-D; legend entries for the shapes and d0."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    for shape, center, radius in view.order(obstacles):
        view.obstacle(shape, center, radius, influence)
        if legend is not None:
            legend.setdefault(labels[shape], Patch(facecolor=_COLORS[shape], alpha=0.85, edgecolor="black", lw=0.6))
    if legend is not None and influence > 0 and obstacles and view.shows_influence:
        legend.setdefault(f"influence d0 = {influence * 1000:g} mm", Line2D([], [], color="0.3", ls=":", lw=0.9))


def draw_snapshots(view: View, arm: ArmDrawing, fade: bool) -> None:
    """The arm at each snapshot: links, joints, capsules, the pedestal from the base.

    With ``fade`` the first and last snapshots are bold and those between faded; else all bold.
    """
    s = view.scale
    for rank, (points, color) in enumerate(zip(arm.frames, snapshot_colors(arm))):
        bold = not fade or rank in (0, len(arm.frames) - 1)
        alpha = 1.0 if bold else 0.35
        if arm.link_radii is not None and bold:
            for link in np.flatnonzero(arm.link_radii > 0):
                view.capsule(points[link], points[link + 1], float(arm.link_radii[link]), color)
        view.line(points, "-", "snapshot", color=color, lw=(2.4 if bold else 1.3) * s, alpha=alpha, zorder=4,
                  solid_capstyle="round")
        joint_size = (4.5 if bold else 2.5) * s * (1.0 if arm.links <= 8 else 0.7)
        view.line(points[:-1], "o", "joints", color=color, ms=joint_size, alpha=alpha,
                  mec="black" if bold else color, mew=0.5, zorder=4.5)
        if arm.base is not None:
            view.line(np.vstack([arm.base, points[0]]), "-", "pedestal", color="0.3", lw=(3.4 if bold else 2.3) * s,
                      alpha=alpha, zorder=3.5, solid_capstyle="round")


#: Drawing order of the planned path and the tip's trace: the trace (solid) over the path
#: (dashed, wider, over a white halo), so that where the tip follows the path the red dashes
#: show on both sides of the trace.
PATH_ZORDER, TIP_ZORDER = 5.0, 5.5


def draw_path(view: View, path: np.ndarray | None, legend: Legend | None = None, label: str | None = None) -> None:
    """The planned tip path, dashed red over a white halo (it shows on any background)."""
    if path is None or not len(path):
        return
    from matplotlib.patheffects import Normal, Stroke

    lw = 2.2 * view.scale
    h = view.line(path, "--", "path", color=PATH_COLOR, lw=lw, zorder=PATH_ZORDER, dashes=(3, 2),
                  path_effects=[Stroke(linewidth=lw + 1.6, foreground="white"), Normal()])
    if legend is not None:
        legend.setdefault(label or f"planned path ({len(path)} waypoints)", h)


def draw_markers(view: View, start: np.ndarray, goal: np.ndarray | None, base: np.ndarray | None = None,
                 tip: np.ndarray | None = None, legend: Legend | None = None) -> None:
    """The tip's trajectory (solid, over the path), the start (a green dot), the goal (a gold
    star), the base (a square)."""
    s = view.scale
    if tip is not None and len(tip):
        h = view.line(tip[decimate(len(tip))], "-", "tip-trajectory", color=TIP_COLOR, lw=0.9 * s, zorder=TIP_ZORDER)
        if legend is not None:
            legend.setdefault("tip trajectory", h)
    items = [("start", start, "o", dict(color="tab:green", ms=8 * s, mec="black"), "start (tip)"),
             ("goal", goal, "*", dict(color="gold", ms=15 * s, mec="black"), "goal"),
             ("base", base, "s", dict(color="black", ms=8 * s), "base")]
    for gid, point, fmt, style, label in items:
        if point is None:
            continue
        h = view.line(point, fmt, gid, zorder=6, clip_on=view.clips_markers, **style)
        if legend is not None:
            legend.setdefault(label, h)


def draw_arm_scene(view: View, arm: ArmDrawing, *, fade: bool = True, legend: Legend | None = None,
                   labels: dict[str, str] = OBSTACLE_LABELS) -> None:
    """Obstacles, snapshots, path, tip trajectory, start, goal and base into one view."""
    draw_obstacles(view, arm.obstacles, arm.influence, legend, labels)
    draw_snapshots(view, arm, fade)
    draw_path(view, arm.path, legend)
    draw_markers(view, arm.start, arm.goal, arm.base, arm.tip, legend)


def _hull(points: np.ndarray) -> np.ndarray:
    """Convex hull of 2-D points (Andrew's monotone chain), counter-clockwise."""
    pts = np.unique(np.round(points, 9), axis=0)
    if len(pts) < 3:
        return pts
    pts = pts[np.lexsort((pts[:, 1], pts[:, 0]))]

    def half(sequence: np.ndarray) -> list[np.ndarray]:
        chain: list[np.ndarray] = []
        for p in sequence:
            while len(chain) >= 2 and _cross(chain[-2], chain[-1], p) <= 0:
                chain.pop()
            chain.append(p)
        return chain[:-1]

    return np.array(half(pts) + half(pts[::-1]))


def _cross(o: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    return float((a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]))
