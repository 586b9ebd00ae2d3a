"""Post-processing of a planned path ``P`` (r x d) [m]: the taut-path step, resampling,
thinning. Obstacles are measured as in :mod:`fps_qp.planning.field`: a sphere in x-y-z, a
vertical cylinder in x-y only, everything in x-y on a planar path."""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

import numpy as np

from fps_qp.planning.budget import Deadline, check_deadline
from fps_qp.planning.field import obstacle_axes
from fps_qp.scene import Obstacle
from fps_qp.shapes import segment_clearance

__all__ = ["path_length", "pull_taut", "resample_path", "simplify_collinear"]


def path_length(path: np.ndarray) -> float:
    """Arc length [m] of the polyline through the waypoints ``path``, shape (r, d)."""
    return float(np.sum(_step_lengths(_as_path(path))))


def resample_path(path: np.ndarray, spacing: float) -> np.ndarray:
    """Waypoints at equal arc length along the polyline, at most ``spacing`` apart.

    The polyline of length ``L`` is cut into ``n = ceil(L / spacing)`` pieces of equal arc
    length ``L / n <= spacing``, so that no short step is left at the end. The first and the
    last waypoint are ``path[0]`` and ``path[-1]`` exactly. The new waypoints lie on the
    polyline; the chords between them cut its corners, by at most ``spacing / 2``.

    Args:
        path: Waypoints [m], shape (r, d) with d = 2 or 3, r >= 1.
        spacing: Largest arc length between consecutive waypoints [m], > 0.

    Returns:
        Shape (n + 1, d); ``path[:1]`` when the path has zero length.

    Raises:
        ValueError: ``spacing`` is not a positive number, or ``path`` is not (r, d).
    """
    path = _as_path(path)
    if not (math.isfinite(spacing) and spacing > 0):
        raise ValueError(f"spacing must be a finite number > 0, got {spacing!r}")
    steps = _step_lengths(path)
    keep = np.concatenate([[True], steps > 0])  # np.interp needs increasing arc lengths
    path, steps = path[keep], steps[steps > 0]
    arc = np.concatenate([[0.0], np.cumsum(steps)])
    total = arc[-1]
    if total == 0:
        return path[:1].copy()
    pieces = math.ceil(total / spacing)
    targets = np.linspace(0.0, total, pieces + 1)
    resampled = np.column_stack([np.interp(targets, arc, path[:, a]) for a in range(path.shape[1])])
    resampled[0], resampled[-1] = path[0], path[-1]
    return resampled


def _obstacle_groups(obstacles: Sequence[Obstacle], ndim: int) -> list[tuple[int, np.ndarray, np.ndarray]]:
    """``(axes k, centres (m, k), radii (m,))`` for the obstacles measured in k axes."""
    groups = []
    for k in sorted({obstacle_axes(o, ndim) for o in obstacles}):
        members = [o for o in obstacles if obstacle_axes(o, ndim) == k]
        centers = np.array([o.center[:k] for o in members], dtype=float).reshape(-1, k)
        groups.append((k, centers, np.array([o.radius for o in members], dtype=float)))
    return groups


def _segment_clearance(a: np.ndarray, b: np.ndarray, centers: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """Clearance [m] of the segments ``a -> b[j]`` from the spheres (centres, radii) in
    their own axes, shape (p, m).

    Args:
        a: Common start, shape (k,).
        b: Ends, shape (p, k).
        centers: Centres, shape (m, k).
        radii: Radii, shape (m,) (0 for a point).
    """
    seg = b - a                                            # (p, k)
    rel = centers[None, :, :] - a[None, None, :]           # (1, m, k)
    len2 = np.maximum((seg * seg).sum(axis=1), 1e-300)[:, None]
    t = np.clip((rel * seg[:, None, :]).sum(axis=2) / len2, 0.0, 1.0)
    closest = a + t[..., None] * seg[:, None, :]
    return np.linalg.norm(closest - centers[None, :, :], axis=2) - radii[None, :]


def pull_taut(
    path: np.ndarray,
    obstacles: Sequence[Obstacle],
    min_reach: float = 0.0,
    base: np.ndarray | None = None,
    deadline: Deadline | None = None,
) -> np.ndarray:
    """Shortcut a grid path by line of sight ("string pulling"), never closer to an obstacle.

    From each kept waypoint, jump to the farthest later waypoint that a straight segment
    reaches while staying at least as far from every obstacle surface as the stretch of
    path it replaces, and ``min_reach`` from ``base`` (the reach ball is convex, so its
    outer radius needs no check). The path then follows straight lines instead of the
    grid's neighbour directions, while keeping the distance the A* cost bought: leaving the
    paper's stretched start along -x, a singular direction of the arm, is what an
    8-connected path does and what the taut one does not.

    Args:
        path: Collision-free waypoints [m], shape (r, d).
        obstacles: Spheres and vertical cylinders.
        min_reach: Inner radius of the reach shell around ``base`` [m].
        base: Arm base [m], shape (d,); the origin when None.
        deadline: Checked before each shortcut (:mod:`~fps_qp.planning.budget`).

    Returns:
        The kept waypoints, first and last included, shape (r', d).

    Raises:
        PlanningTimeout: ``deadline`` passed.
    """
    path = _as_path(path)
    ndim = path.shape[1]
    base = np.zeros(ndim) if base is None else np.asarray(base, dtype=float).reshape(ndim)
    exact = [o for o in obstacles if o.is_exact]
    groups = _obstacle_groups([o for o in obstacles if not o.is_exact], ndim)
    point_clearance = np.full(path.shape[0], np.inf)
    for k, centers, radii in groups:
        distance = np.linalg.norm(path[:, None, :k] - centers[None, :, :], axis=2) - radii[None, :]
        point_clearance = np.minimum(point_clearance, distance.min(axis=1))
    for obstacle in exact:
        point_clearance = np.minimum(point_clearance, obstacle.clearance(path))
    last = path.shape[0] - 1
    kept = [0]
    i = 0
    while i < last:
        check_deadline(deadline, "the taut path")
        ends = path[i + 1:]
        # The least clearance of the replaced stretch, from waypoint i + 1 up to each
        # candidate end (not waypoint i itself: a start forgiven inside the clearance
        # must not license a shortcut that skims an obstacle at its own distance).
        required = np.minimum.accumulate(point_clearance[i + 1:])
        free = np.ones(ends.shape[0], dtype=bool)
        for k, centers, radii in groups:
            clearance = _segment_clearance(path[i, :k], ends[:, :k], centers, radii).min(axis=1)
            free &= clearance >= required - 1e-12
        for obstacle in exact:
            free &= segment_clearance(obstacle, path[i], ends) >= required - 1e-12
        if min_reach > 0:
            free &= _segment_clearance(path[i], ends, base[None, :], np.zeros(1))[:, 0] >= min_reach
        free[0] = True  # consecutive waypoints are always joined: the grid path itself is free
        i = i + 1 + int(np.flatnonzero(free)[-1])
        kept.append(i)
    return path[kept]


def simplify_collinear(path: np.ndarray, tolerance: float = 1e-9) -> np.ndarray:
    """Drop the waypoints that lie inside straight runs of the path.

    A waypoint goes when the steps into and out of it point the same way: its polyline, and
    so its clearance, stays the same. Repeated waypoints go too. The first and the last
    waypoint always stay.

    Args:
        path: Waypoints [m], shape (r, d), r >= 1.
        tolerance: Largest ``|sin|`` of the turn angle [-] that still counts as straight.

    Returns:
        Shape (r', d), r' <= r.
    """
    path = _as_path(path)
    moving = np.any(np.diff(path, axis=0) != 0, axis=1)
    path = path[np.concatenate([[True], moving])]
    if path.shape[0] < 3:
        return path.copy()
    into, out = np.diff(path, axis=0)[:-1], np.diff(path, axis=0)[1:]
    norms = np.linalg.norm(into, axis=1) * np.linalg.norm(out, axis=1)
    # |into x out| in any dimension: the norm of the wedge product's components
    wedge = [into[:, a] * out[:, b] - into[:, b] * out[:, a]
             for a, b in itertools.combinations(range(path.shape[1]), 2)]
    cross = np.sqrt(np.sum(np.square(wedge), axis=0))
    dot = np.sum(into * out, axis=1)
    straight = (cross <= tolerance * norms) & (dot > 0)
    simplified: np.ndarray = path[np.concatenate([[True], ~straight, [True]])]
    return simplified


def _as_path(path: np.ndarray) -> np.ndarray:
    path = np.asarray(path, dtype=float)
    if path.ndim != 2 or path.shape[1] not in (2, 3) or path.shape[0] < 1:
        raise ValueError(f"a path must have shape (r, d) with d = 2 or 3 and r >= 1, got {path.shape}")
    return path


def _step_lengths(path: np.ndarray) -> np.ndarray:
    # hypot, not the root of the squares: a tiny step must not underflow to zero length
    lengths: np.ndarray = np.hypot.reduce(np.diff(path, axis=0), axis=1)
    return lengths
