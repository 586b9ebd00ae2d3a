"""Link-obstacle closest points (Eq. 12-15, clamped to the segment) and self-collision.

Obstacles are the paper's vertical cylinders: distances are measured in the x-y plane.
Everything is vectorised over (link, obstacle) pairs: no Python loop per pair.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .robot import KinematicState
from .scene import Scene

__all__ = ["ObstaclePairs", "link_obstacle_pairs", "segment_distances", "self_collision_pairs"]


@dataclass(frozen=True)
class ObstaclePairs:
    """Every (link, obstacle) pair of one configuration, flattened link-major.

    Attributes:
        link: Link index of each pair, shape (p,).
        obstacle: Obstacle index of each pair, shape (p,).
        point: Closest point on the link ``s_ci`` (Eq. 13) [m], shape (p, 3).
        normal: Unit vector from the obstacle centre to ``s_ci`` in the plane (Eq. 15),
            shape (p, 3), zero z.
        clearance: Distance from the obstacle surface ``d_ci - radius`` [m], shape (p,).
    """

    link: np.ndarray
    obstacle: np.ndarray
    point: np.ndarray
    normal: np.ndarray
    clearance: np.ndarray

    def __len__(self) -> int:
        return self.link.size

    def select(self, mask: np.ndarray) -> "ObstaclePairs":
        """The pairs where ``mask`` is True."""
        return ObstaclePairs(self.link[mask], self.obstacle[mask], self.point[mask],
                             self.normal[mask], self.clearance[mask])

    def rows(self, state: KinematicState, task_rows: tuple[int, ...] = (0, 1)) -> np.ndarray:
        """Obstacle Jacobian rows ``J_ci = -u_i^T J_{s_ci}`` (Eq. 16), shape (p, n).

        ``J_ci qdot`` is the rate at which the clearance *decreases*.
        """
        if not len(self):
            return np.zeros((0, state.q.size))
        jac = state.point_jacobians(self.point, self.link)  # (p, 3, n)
        rows = list(task_rows)
        return -np.einsum("pi,pin->pn", self.normal[:, rows], jac[:, rows, :])


def link_obstacle_pairs(state: KinematicState, scene: Scene) -> ObstaclePairs:
    """Closest point of every link to every obstacle centre, Eq. (12)-(15).

    The projection ``p_i = e_i^T (s_0 - s_i)`` is clamped to ``[0, link length]`` so the
    closest point lies on the segment (the paper omits the clamp).
    """
    n = state.q.size
    k = len(scene.obstacles)
    if k == 0:
        empty = np.zeros((0, 3))
        return ObstaclePairs(np.zeros(0, int), np.zeros(0, int), empty, empty, np.zeros(0))
    start = state.link_starts[:, :2]                    # (n, 2)
    seg = state.link_ends[:, :2] - start                # (n, 2)
    length2 = np.maximum((seg * seg).sum(axis=1), 1e-300)
    centers = scene.centers[:, :2]                      # (k, 2)
    rel = centers[None, :, :] - start[:, None, :]       # (n, k, 2)
    t = (rel[..., 0] * seg[:, None, 0] + rel[..., 1] * seg[:, None, 1]) / length2[:, None]
    t = np.minimum(np.maximum(t, 0.0), 1.0)             # Eq. (12), clamped to the segment
    closest = start[:, None, :] + t[..., None] * seg[:, None, :]   # Eq. (13), (n, k, 2)
    offset = closest - centers[None, :, :]
    dist = np.sqrt((offset * offset).sum(axis=2))       # Eq. (14)
    normal = offset / np.maximum(dist, 1e-300)[..., None]  # Eq. (15)
    point = np.empty((n, k, 3))
    point[..., :2] = closest
    # The closest point keeps the link's own height (zero for a planar arm).
    point[..., 2] = state.link_starts[:, None, 2] + t * (state.link_ends[:, None, 2] - state.link_starts[:, None, 2])
    normal3 = np.zeros((n, k, 3))
    normal3[..., :2] = normal
    point = point.reshape(-1, 3)
    normal3 = normal3.reshape(-1, 3)
    link, obstacle = np.meshgrid(np.arange(n), np.arange(k), indexing="ij")
    clearance = (dist - scene.radii[None, :]).reshape(-1)
    return ObstaclePairs(link.reshape(-1), obstacle.reshape(-1), point, normal3, clearance)


def segment_distances(a0: np.ndarray, a1: np.ndarray, b0: np.ndarray, b1: np.ndarray) -> np.ndarray:
    """Minimum distance between segments ``a0-a1`` and ``b0-b1``, vectorised.

    Args:
        a0, a1, b0, b1: End points, shape (p, d).

    Returns:
        Shape (p,) [m].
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
        # Clamp t and recompute s where t left [0, 1] (Ericson, Real-Time Collision Detection 5.1.9).
        s = np.where(t < 0, np.where(a > 1e-18, np.clip(-c / a, 0, 1), 0.0), s)
        s = np.where(t > 1, np.where(a > 1e-18, np.clip((b - c) / a, 0, 1), 0.0), s)
    t = np.clip(t, 0, 1)
    gap = (a0 + s[:, None] * d1) - (b0 + t[:, None] * d2)
    return np.linalg.norm(gap, axis=1)


def self_collision_pairs(n_links: int) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs (i, j) of non-adjacent links, ``j >= i + 2``."""
    i, j = np.triu_indices(n_links, k=2)
    return i, j
