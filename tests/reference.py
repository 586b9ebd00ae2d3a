"""Geometry written out in numpy: the independent references the kernels of
:mod:`fps_qp.geometry` are held to.

Each function states its equations on whole arrays (no loop per pair), in a different form
from the kernels' scalar loops; where the arithmetic is the same operation for operation the
tests compare bit for bit, elsewhere to rounding.
"""

from __future__ import annotations

import numpy as np

from fps_qp.geometry import ObstaclePairs
from fps_qp.robot import KinematicState
from fps_qp.scene import Scene


def link_obstacle_pairs_reference(state: KinematicState, scene: Scene,
                                  link_radii: np.ndarray | None = None) -> ObstaclePairs:
    """Eq. (12)-(15) on (n, k, 3) arrays, the z terms weighted by 1 (sphere) or 0 (cylinder).

    ``t = clip(sum(w (c - s) d) / sum(w d d), 0, 1)``, the closest point ``s + t d``, the
    normal ``w (point - c) / |w (point - c)|``, the clearance ``|w (point - c)|`` minus the
    obstacle's and the link's radius; pairs link-major.
    """
    points = state.joint_points
    n, k = points.shape[0] - 1, len(scene.obstacles)
    if k == 0:
        return ObstaclePairs.empty()
    centers = np.zeros((k, 3))
    centers[:, :scene.centers.shape[1]] = scene.centers
    weight = np.ones((1, k, 3))
    weight[0, :, 2] = scene.spheres
    start = points[:-1, None, :]                                            # (n, 1, 3)
    seg = points[1:, None, :] - start
    rel = centers[None, :, :] - start                                       # (n, k, 3)
    length2 = np.maximum((seg * seg * weight).sum(axis=2), 1e-300)          # (n, k)
    t = np.clip((rel * seg * weight).sum(axis=2) / length2, 0.0, 1.0)       # Eq. (12), clamped
    point = start + t[..., None] * seg                                      # Eq. (13)
    offset = (point - centers[None, :, :]) * weight
    dist = np.sqrt((offset * offset).sum(axis=2))                           # Eq. (14)
    normal = offset / np.maximum(dist, 1e-300)[..., None]                   # Eq. (15)
    radii = scene.radii[None, :] + (0.0 if link_radii is None else np.asarray(link_radii, dtype=float)[:, None])
    link, obstacle = np.meshgrid(np.arange(n), np.arange(k), indexing="ij")
    return ObstaclePairs(link.reshape(-1), obstacle.reshape(-1), point.reshape(-1, 3), normal.reshape(-1, 3),
                         (dist - radii).reshape(-1))


def rows_reference(pairs: ObstaclePairs, state: KinematicState, index: np.ndarray | None = None) -> np.ndarray:
    """``J_ci = -u_i^T J_{s_ci}`` (Eq. 16) of the pairs ``index`` (all: None), by einsum on
    :meth:`~fps_qp.robot.KinematicState.point_jacobians` (Eq. 17)."""
    index = np.arange(len(pairs)) if index is None else np.asarray(index)
    if not index.size:
        return np.zeros((0, state.q.size))
    jac = state.point_jacobians(pairs.point[index], pairs.link[index])     # (p, 3, n)
    return -np.einsum("pi,pin->pn", pairs.normal[index], jac)


def segment_distances(a0: np.ndarray, a1: np.ndarray, b0: np.ndarray, b1: np.ndarray) -> np.ndarray:
    """Minimum distance [m] between segments ``a0-a1`` and ``b0-b1``, shape (p,).

    Ericson, Real-Time Collision Detection 5.1.9, vectorised: the closest parameters of the
    two lines, ``t`` clamped to [0, 1] and ``s`` recomputed where ``t`` left it.

    Args:
        a0, a1, b0, b1: End points, shape (p, d).
    """
    d1 = a1 - a0
    d2 = b1 - b0
    r = a0 - b0
    a = np.einsum("pi,pi->p", d1, d1)
    e = np.einsum("pi,pi->p", d2, d2)
    f = np.einsum("pi,pi->p", d2, r)
    c = np.einsum("pi,pi->p", d1, r)
    b = np.einsum("pi,pi->p", d1, d2)
    denom = a * e - b * b
    with np.errstate(invalid="ignore", divide="ignore"):
        s = np.where(denom > 1e-18, np.clip((b * f - c * e) / denom, 0, 1), 0.0)
        t = np.where(e > 1e-18, (b * s + f) / e, 0.0)
        s = np.where(t < 0, np.where(a > 1e-18, np.clip(-c / a, 0, 1), 0.0), s)
        s = np.where(t > 1, np.where(a > 1e-18, np.clip((b - c) / a, 0, 1), 0.0), s)
        # b a point: the closest point of a to it (Ericson's degenerate case)
        s = np.where(e <= 1e-18, np.where(a > 1e-18, np.clip(-c / a, 0, 1), 0.0), s)
    t = np.clip(t, 0, 1)
    gap = (a0 + s[:, None] * d1) - (b0 + t[:, None] * d2)
    return np.linalg.norm(gap, axis=1)


def first_self_collision_reference(starts: np.ndarray, ends: np.ndarray, contact: float) -> tuple[int, int] | None:
    """The first non-adjacent pair ``(i, j)``, ``j >= i + 2`` in row-major order, whose
    segments are within ``contact``: every pair's distance, no prefilter."""
    i, j = np.triu_indices(starts.shape[0], k=2)
    if not i.size:
        return None
    hit = np.flatnonzero(segment_distances(starts[i], ends[i], starts[j], ends[j]) <= contact)
    return (int(i[hit[0]]), int(j[hit[0]])) if hit.size else None
