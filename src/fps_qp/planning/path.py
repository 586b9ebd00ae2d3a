"""Post-processing of a planned path ``P`` (r x 2) [m]: resampling and thinning."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["path_length", "resample_path", "resample_polyline", "simplify_collinear", "pull_taut"]


def path_length(path: np.ndarray) -> float:
    """Arc length [m] of the polyline through the waypoints ``path`` (r, 2), or (r, d)."""
    return float(np.sum(_step_lengths(np.asarray(path, dtype=float))))


def resample_path(path: np.ndarray, spacing: float) -> np.ndarray:
    """Waypoints at equal arc length along the polyline, at most ``spacing`` apart.

    The polyline of length ``L`` is cut into ``n = ceil(L / spacing)`` pieces of equal arc
    length ``L / n <= spacing``, so that no short step is left at the end. The first and the
    last waypoint are ``path[0]`` and ``path[-1]`` exactly. The new waypoints lie on the
    polyline; the chords between them cut its corners, by at most ``spacing / 2``.

    Args:
        path: Waypoints [m], shape (r, 2), r >= 1.
        spacing: Largest arc length between consecutive waypoints [m], > 0.

    Returns:
        Shape (n + 1, 2); ``path[:1]`` when the path has zero length.

    Raises:
        ValueError: ``spacing`` is not a positive number, or ``path`` is not (r, 2), r >= 1.
    """
    return resample_polyline(_as_path(path), spacing)


def resample_polyline(path: np.ndarray, spacing: float) -> np.ndarray:
    """:func:`resample_path` for a polyline of any dimension, shape (r, d), r >= 1 (the
    3-D planner's paths too)."""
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


def _segment_clearance(a: np.ndarray, b: np.ndarray, centers: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """Clearance of the segments ``a -> b[j]`` from the obstacle surfaces, shape (p, k).

    Args:
        a: Common start, shape (2,).
        b: Ends, shape (p, 2).
        centers: Circle centres, shape (k, 2).
        radii: Circle radii, shape (k,) (0 for a point).
    """
    seg = b - a                                            # (p, 2)
    rel = centers[None, :, :] - a[None, None, :]           # (1, k, 2)
    len2 = np.maximum((seg * seg).sum(axis=1), 1e-300)[:, None]
    t = np.clip((rel * seg[:, None, :]).sum(axis=2) / len2, 0.0, 1.0)
    closest = a + t[..., None] * seg[:, None, :]
    return np.linalg.norm(closest - centers[None, :, :], axis=2) - radii[None, :]


def pull_taut(path: np.ndarray, centers: np.ndarray, radii: np.ndarray, min_reach: float = 0.0) -> np.ndarray:
    """Shortcut a grid path by line of sight ("string pulling"), never closer to an obstacle.

    From each kept waypoint, jump to the farthest later waypoint that a straight segment
    reaches while staying at least as far from every obstacle surface as the stretch of
    path it replaces (and ``min_reach`` from the base; the reach disc is convex, so its
    outer radius needs no check). The path then follows straight lines instead of the
    grid's eight directions, while keeping the distance the A* cost bought: leaving the
    paper's stretched start along -x, a singular direction of the arm, is what an
    8-connected path does and what the taut one does not.

    Args:
        path: Collision-free waypoints [m], shape (r, 2).
        centers: Obstacle centres [m], shape (k, 2).
        radii: Obstacle radii [m], shape (k,).
        min_reach: Inner radius of the reachable annulus [m].

    Returns:
        The kept waypoints, first and last included, shape (r', 2).
    """
    path = _as_path(path)
    last = path.shape[0] - 1
    if centers.size:
        point_clearance = (np.linalg.norm(path[:, None, :] - centers[None, :, :], axis=2) - radii[None, :]).min(axis=1)
    else:
        point_clearance = np.full(path.shape[0], np.inf)
    kept = [0]
    i = 0
    while i < last:
        ends = path[i + 1:]
        # The least clearance of the replaced stretch, from waypoint i + 1 up to each
        # candidate end (not waypoint i itself: a start forgiven inside the clearance
        # must not license a shortcut that skims an obstacle at its own distance).
        required = np.minimum.accumulate(point_clearance[i + 1:])
        free = np.ones(ends.shape[0], dtype=bool)
        if centers.size:
            free &= _segment_clearance(path[i], ends, centers, radii).min(axis=1) >= required - 1e-12
        if min_reach > 0:
            free &= _segment_clearance(path[i], ends, np.zeros((1, 2)), np.zeros(1))[:, 0] >= min_reach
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
        path: Waypoints [m], shape (r, 2), r >= 1.
        tolerance: Largest ``|sin|`` of the turn angle [-] that still counts as straight.

    Returns:
        Shape (r', 2), r' <= r.
    """
    path = _as_path(path)
    moving = np.any(np.diff(path, axis=0) != 0, axis=1)
    path = path[np.concatenate([[True], moving])]
    if path.shape[0] < 3:
        return path.copy()
    into, out = np.diff(path, axis=0)[:-1], np.diff(path, axis=0)[1:]
    norms = np.linalg.norm(into, axis=1) * np.linalg.norm(out, axis=1)
    cross = into[:, 0] * out[:, 1] - into[:, 1] * out[:, 0]
    dot = np.sum(into * out, axis=1)
    straight = (np.abs(cross) <= tolerance * norms) & (dot > 0)
    simplified: np.ndarray = path[np.concatenate([[True], ~straight, [True]])]
    return simplified


def _as_path(path: np.ndarray) -> np.ndarray:
    path = np.asarray(path, dtype=float)
    if path.ndim != 2 or path.shape[1] != 2 or path.shape[0] < 1:
        raise ValueError(f"a path must have shape (r, 2) with r >= 1, got {path.shape}")
    return path


def _step_lengths(path: np.ndarray) -> np.ndarray:
    steps = np.diff(path, axis=0)
    if steps.shape[1] != 2:
        return np.linalg.norm(steps, axis=1)
    # hypot, not norm: a tiny step must not underflow to zero length
    lengths: np.ndarray = np.hypot(steps[:, 0], steps[:, 1])
    return lengths
