"""What an arm view draws, checked once: snapshots, obstacles, path, tip trace, goal, base.

:func:`arm_drawing` turns the arguments of :func:`fps_qp.plots.arm_figure_2d` and
:func:`fps_qp.plots.arm_figure_3d` into an :class:`ArmDrawing` of finite arrays in metres,
or raises a ValueError that names the argument. Planar inputs (two columns) are lifted
into the plane z = 0, so that a planar arm is drawn by the same code as a 3-D one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .style import snapshot_picks

__all__ = ["ArmDrawing", "ObstacleShape", "arm_drawing", "as_points", "as_vector", "check_obstacles"]

#: ``(shape, centre, radius)``: ``"sphere"`` (centre x, y, z) or ``"cylinder"`` (axis x, y) [m];
#: the other shapes (:mod:`fps_qp.shapes`) as ``("solid", triangles (f, 3, 3), 0)``, or
#: ``("plane", ...)`` for a half-space.
ObstacleShape = tuple[str, np.ndarray, float]


@dataclass(frozen=True)
class ArmDrawing:
    """The checked inputs of an arm view, in metres and seconds.

    Attributes:
        frames: The snapshots drawn, each the arm's joint points, shape (n+1, 3).
        times: Time of each drawn snapshot [s], or None.
        obstacles: ``(shape, centre, radius)`` per obstacle.
        influence: Obstacle influence distance d0 [m] (0: not drawn).
        link_radii: Capsule radius of each link [m], shape (n,), or None.
        path: Planned tip path, shape (p, 3), or None.
        tip: The tip's trajectory, shape (t, 3), or None.
        goal: Tip goal, shape (3,), or None.
        base: Robot base, shape (3,), or None.
    """

    frames: list[np.ndarray]
    times: np.ndarray | None
    obstacles: list[ObstacleShape]
    influence: float
    link_radii: np.ndarray | None
    path: np.ndarray | None
    tip: np.ndarray | None
    goal: np.ndarray | None
    base: np.ndarray | None

    @property
    def links(self) -> int:
        return self.frames[0].shape[0] - 1

    @property
    def start(self) -> np.ndarray:
        """The tip of the first snapshot [m], shape (3,)."""
        return self.frames[0][-1]

    def label(self, rank: int) -> str:
        """`` (t = ... s)`` of the drawn snapshot ``rank``, or its frame number."""
        return f" (t = {self.times[rank]:.3g} s)" if self.times is not None else f" (frame {rank})"


def arm_drawing(frames: Any, obstacles: Any = (), path: Any = None, goal: Any = None, link_radii: Any = None,
                base: Any = None, trajectory_tip: Any = None, times: Any = None, influence: float | None = None,
                max_snapshots: int = 8, lift: bool = False) -> ArmDrawing:
    """Check the inputs of an arm view (the arguments of ``arm_figure_3d``).

    Args:
        lift: Accept points of two columns (a planar arm) and put them in the plane z = 0.

    Raises:
        ValueError: frames of different lengths, arrays of the wrong shape or not finite,
            bad obstacles, radii, times or influence.
    """
    if max_snapshots < 2:
        raise ValueError(f"max_snapshots must be >= 2, got {max_snapshots}")
    if influence is not None and not (math.isfinite(influence) and influence >= 0):
        raise ValueError(f"influence must be a finite distance >= 0, got {influence}")
    frames = _check_frames(frames, lift)
    if times is not None:
        times = np.asarray(times, dtype=float).reshape(-1)
        if times.size != len(frames):
            raise ValueError(f"times has {times.size} values but there are {len(frames)} frames")
    picks = snapshot_picks(len(frames), max_snapshots)
    return ArmDrawing(frames=[frames[k] for k in picks], times=None if times is None else times[picks],
                      obstacles=check_obstacles(obstacles), influence=float(influence or 0.0),
                      link_radii=_check_radii(link_radii, frames[0].shape[0] - 1),
                      path=as_points("path", path, lift), tip=as_points("trajectory_tip", trajectory_tip, lift),
                      goal=as_vector("goal", goal, lift), base=as_vector("base", base, lift))


def as_points(name: str, value: Any, lift: bool = False) -> np.ndarray | None:
    """Points ``(p, 3)`` [m] (``(p, 2)`` too when ``lift``), possibly none; None stays None."""
    return None if value is None else _points(name, _lifted(value, lift), allow_empty=True)


def as_vector(name: str, value: Any, lift: bool = False) -> np.ndarray | None:
    """One point ``(3,)`` [m] (``(2,)`` too when ``lift``); None stays None."""
    return None if value is None else _vector(name, _lifted(np.reshape(value, (1, -1)), lift))


def check_obstacles(obstacles: Any) -> list[ObstacleShape]:
    """``(shape, centre, radius)`` per obstacle; accepts Obstacles, a Scene or None."""
    if obstacles is None:
        return []
    obstacles = getattr(obstacles, "obstacles", obstacles)   # a Scene
    out = []
    for k, o in enumerate(obstacles):
        if getattr(o, "is_exact", False):      # a box, capsule, finite cylinder, half-space, mesh
            from ..shapes import surface_triangles

            out.append(("plane" if o.shape == "halfspace" else "solid", surface_triangles(o), 0.0))
            continue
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


def _lifted(value: Any, lift: bool) -> Any:
    """Points of two columns put in the plane z = 0 (when ``lift``), others unchanged."""
    arr = np.asarray(value, dtype=float)
    if lift and arr.ndim == 2 and arr.shape[1] == 2:
        return np.column_stack([arr, np.zeros(len(arr))])
    return arr


def _points(name: str, value: Any, allow_empty: bool = False) -> np.ndarray:
    """``value`` as a finite float array of shape (p, 3), or a ValueError naming it."""
    arr = np.asarray(value, dtype=float)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"{name} must have shape (p, 3) (one point per row, in metres), got shape {arr.shape}")
    if not allow_empty and arr.shape[0] == 0:
        raise ValueError(f"{name} is empty")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} holds non-finite values")
    return arr


def _vector(name: str, value: Any) -> np.ndarray:
    arr = np.asarray(value, dtype=float).reshape(-1)
    if arr.size != 3 or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be 3 finite values, got {arr.tolist()!r}")
    return arr


def _check_frames(frames: Any, lift: bool) -> list[np.ndarray]:
    if isinstance(frames, np.ndarray) and frames.ndim == 2:
        frames = [frames]
    frames = list(frames)
    if not frames:
        raise ValueError("frames is empty: give at least one (n+1, 3) array of joint points")
    out = [_points(f"frames[{k}]", _lifted(f, lift)) for k, f in enumerate(frames)]
    first = out[0].shape[0]
    if first < 2:
        raise ValueError(f"frames[0] has {first} point; an arm needs at least 2 (a joint and the end-effector)")
    for k, f in enumerate(out):
        if f.shape[0] != first:
            raise ValueError(f"frames[{k}] has {f.shape[0]} points but frames[0] has {first}: every snapshot "
                             "must be the same arm (its n+1 joint points: joint origins then the end-effector)")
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
