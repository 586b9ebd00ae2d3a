"""Link-obstacle closest points (Eq. 12-15, clamped to the segment) and self-collision.

A link is the segment between consecutive joint origins, or a capsule around it when the
robot has link radii. Obstacles are the paper's vertical cylinders, whose distances are
measured in the x-y plane, or spheres, measured in 3-D: one formula covers both, with the
z terms weighted by 1 for a sphere and 0 for a cylinder. Everything is vectorised over
(link, obstacle) pairs: no Python loop per pair.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .robot import KinematicState, _numba_jit
from .scene import Scene

__all__ = ["ObstaclePairs", "first_self_collision", "link_obstacle_pairs", "link_obstacle_pairs_3d", "link_obstacle_pairs_reference",
           "segment_distances", "self_collision_pairs"]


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
        if tuple(task_rows) == (0, 1, 2):
            return self.rows_of(np.arange(len(self)), state, task_rows)
        jac = state.point_jacobians(self.point, self.link)  # (p, 3, n)
        rows = list(task_rows)
        return -np.einsum("pi,pin->pn", self.normal[:, rows], jac[:, rows, :])

    def rows_of(self, index: np.ndarray, state: KinematicState,
                task_rows: tuple[int, ...] = (0, 1)) -> np.ndarray:
        """``self.select(index).rows(state, task_rows)`` without building the selection.

        For the planar rows (0, 1) and the 3-D rows (0, 1, 2) the shifted Jacobian rows of
        Eq. (17) are written out and contracted with the normal directly, shape
        (len(index), n), in the order of ``index``.
        """
        task_rows = tuple(task_rows)
        if task_rows not in ((0, 1), (0, 1, 2)):
            mask = np.zeros(len(self), dtype=bool)
            mask[index] = True
            return self.select(mask).rows(state, task_rows)
        index = np.asarray(index)
        if index.dtype == bool:
            index = np.flatnonzero(index)
        n = state.q.size
        if not index.size:
            return np.zeros((0, n))
        with_z = len(task_rows) == 3
        if COMPILED:
            out = np.empty((index.size, n))
            kernel = _rows3_kernel if with_z else _rows_kernel
            kernel(np.ascontiguousarray(state.jacobian_world), self.point, self.normal, self.link,
                   np.ascontiguousarray(index, dtype=np.int64), state.support, out)
            return out
        return self._rows_numpy(index, state, with_z)

    def _rows_numpy(self, index: np.ndarray, state: KinematicState, with_z: bool) -> np.ndarray:
        """The numpy body of :meth:`rows_of`: Eq. (17)'s shifted rows x, y (and z) written
        out and contracted with the normal, operation for operation as the kernels do."""
        jw = state.jacobian_world
        point = self.point[index]
        normal = self.normal[index]
        px, py, pz = point[:, 0:1], point[:, 1:2], point[:, 2:3]
        jx = jw[0] + jw[4] * pz - jw[5] * py
        jy = jw[1] + jw[5] * px - jw[3] * pz
        rows = normal[:, 0:1] * jx
        rows += normal[:, 1:2] * jy
        if with_z:
            rows += normal[:, 2:3] * (jw[2] + jw[3] * py - jw[4] * px)
        rows *= state.support[self.link[index]]
        return np.negative(rows, out=rows)


def link_obstacle_pairs(state: KinematicState, scene: Scene,
                        link_radii: np.ndarray | None = None) -> ObstaclePairs:
    """Closest point of every link to every obstacle centre, Eq. (12)-(15).

    The projection ``p_i = e_i^T (s_0 - s_i)`` is clamped to ``[0, link length]`` so the
    closest point lies on the segment (the paper omits the clamp). For the paper's scenes
    (cylinders, links without radius) this is computed by the compiled kernel when numba is
    installed (see :data:`COMPILED`), else by numpy per coordinate on (n, k) arrays; both do
    the arithmetic of :func:`link_obstacle_pairs_reference`, operation for operation, and
    the tests hold them to it. Scenes with spheres, or links with radii, go through
    :func:`link_obstacle_pairs_3d`.

    Args:
        state: Kinematics of the configuration.
        scene: The obstacles.
        link_radii: Capsule radius of each link [m], shape (n,); None or zeros for segments.
    """
    if link_radii is not None and link_radii.any() or not scene.planar:
        return link_obstacle_pairs_3d(state, scene, link_radii)
    points = state.joint_points
    n = points.shape[0] - 1
    centers, radii = _scene_arrays(scene)
    k = radii.size
    if k == 0:
        empty = np.zeros((0, 3))
        return ObstaclePairs(np.zeros(0, int), np.zeros(0, int), empty, empty, np.zeros(0))
    if COMPILED:
        point = np.empty((n * k, 3))
        normal = np.empty((n * k, 3))
        clearance = np.empty(n * k)
        _pairs_kernel(np.ascontiguousarray(points, dtype=float), centers, radii, point, normal, clearance)
        link, obstacle = _pair_index(n, k)
        return ObstaclePairs(link, obstacle, point, normal, clearance)
    return _pairs_numpy(points, centers, radii)


def _pairs_numpy(points: np.ndarray, centers: np.ndarray, radii: np.ndarray) -> ObstaclePairs:
    """The numpy body of :func:`link_obstacle_pairs` (k > 0)."""
    n = points.shape[0] - 1
    k = radii.size
    sx, sy, sz = points[:-1, 0:1], points[:-1, 1:2], points[:-1, 2:3]       # (n, 1)
    dx, dy, dz = points[1:, 0:1] - sx, points[1:, 1:2] - sy, points[1:, 2:3] - sz
    length2 = np.maximum(dx * dx + dy * dy, 1e-300)
    cx, cy = centers[:, 0], centers[:, 1]                                   # (k,)
    t = ((cx - sx) * dx + (cy - sy) * dy) / length2                        # (n, k)
    t = np.minimum(np.maximum(t, 0.0), 1.0)                                 # Eq. (12), clamped
    point = np.empty((n, k, 3))
    px = point[..., 0]
    py = point[..., 1]
    np.add(sx, t * dx, out=px)                                              # Eq. (13)
    np.add(sy, t * dy, out=py)
    np.add(sz, t * dz, out=point[..., 2])   # the closest point keeps the link's own height
    ox = px - cx
    oy = py - cy
    dist = np.sqrt(ox * ox + oy * oy)                                       # Eq. (14)
    safe = np.maximum(dist, 1e-300)
    normal = np.zeros((n, k, 3))
    np.divide(ox, safe, out=normal[..., 0])                                 # Eq. (15)
    np.divide(oy, safe, out=normal[..., 1])
    link, obstacle = _pair_index(n, k)
    clearance = (dist - radii).reshape(-1)
    return ObstaclePairs(link, obstacle, point.reshape(-1, 3), normal.reshape(-1, 3), clearance)


def link_obstacle_pairs_3d(state: KinematicState, scene: Scene,
                           link_radii: np.ndarray | None = None) -> ObstaclePairs:
    """Closest points between link capsules and spheres or vertical cylinders.

    For link ``i`` from ``s_i`` along ``d_i`` and an obstacle with centre ``c``, the closest
    point on the segment is ``s_i + t d_i`` with ``t = clamp(w.(c - s_i) / w.(d_i, d_i))``,
    where ``w`` weights the x, y and z terms by (1, 1, 1) for a sphere and (1, 1, 0) for a
    vertical cylinder (its axis is the set of points with the same x and y). The normal is
    the weighted offset from the obstacle to that point, normalised; the clearance is its
    length minus the obstacle's and the link's radius. The normal is the gradient of the
    distance with respect to the closest point, so ``-n^T J(point)`` (Eq. 16) is the rate
    at which the clearance shrinks, for capsules as for segments.

    Computed by the compiled kernel when numba is installed (see :data:`COMPILED`), else by
    numpy on (n, k, 3) arrays; both do the same arithmetic and the tests hold them to it.
    """
    points = state.joint_points
    n = points.shape[0] - 1
    k = len(scene.obstacles)
    if k == 0:
        empty = np.zeros((0, 3))
        return ObstaclePairs(np.zeros(0, int), np.zeros(0, int), empty, empty, np.zeros(0))
    centers, obstacle_radii, wz = _scene_arrays_3d(scene)                  # (k, 3), (k,), (k,)
    if COMPILED:
        if link_radii is None:
            extra = np.zeros(n)
        else:
            extra = np.ascontiguousarray(np.broadcast_to(np.asarray(link_radii, dtype=float), (n,)))
        point = np.empty((n * k, 3))
        normal = np.empty((n * k, 3))
        clearance = np.empty(n * k)
        _pairs3d_kernel(np.ascontiguousarray(points, dtype=float), centers, obstacle_radii, wz, extra,
                        link_radii is not None, point, normal, clearance)
        link, obstacle = _pair_index(n, k)
        return ObstaclePairs(link, obstacle, point, normal, clearance)
    start = points[:-1, None, :]                                            # (n, 1, 3)
    seg = points[1:, None, :] - start                                       # (n, 1, 3)
    weight = np.ones((1, k, 3))
    weight[0, :, 2] = wz
    rel = centers[None, :, :] - start                                       # (n, k, 3)
    length2 = np.maximum((seg * seg * weight).sum(axis=2), 1e-300)          # (n, k)
    t = np.clip((rel * seg * weight).sum(axis=2) / length2, 0.0, 1.0)       # Eq. (12), clamped
    point = start + t[..., None] * seg                                      # Eq. (13)
    offset = (point - centers[None, :, :]) * weight
    dist = np.sqrt((offset * offset).sum(axis=2))                           # Eq. (14)
    normal = offset / np.maximum(dist, 1e-300)[..., None]                   # Eq. (15)
    radii = obstacle_radii[None, :]
    if link_radii is not None:
        radii = radii + np.asarray(link_radii, dtype=float)[:, None]
    link, obstacle = _pair_index(n, k)
    return ObstaclePairs(link, obstacle, point.reshape(-1, 3), normal.reshape(-1, 3), (dist - radii).reshape(-1))


def link_obstacle_pairs_reference(state: KinematicState, scene: Scene) -> ObstaclePairs:
    """:func:`link_obstacle_pairs` written on (n, k, 2) arrays: the reference the tests use."""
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


# (obstacles tuple, centres (k, 2), radii (k,)): one tuple, replaced whole, so that a thread
# never reads the centres of one scene with the radii of another.
_SCENE_CACHE: tuple = (None, np.zeros((0, 2)), np.zeros(0))
# (obstacles tuple, centres (k, 3) with a cylinder's z = 0, radii (k,), sphere weight wz (k,)),
# the same way, for link_obstacle_pairs_3d.
_SCENE3_CACHE: tuple = (None, np.zeros((0, 3)), np.zeros(0), np.zeros(0))
_PAIR_CACHE: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = {}
_SELF_CACHE: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}


def _scene_arrays(scene: Scene) -> tuple[np.ndarray, np.ndarray]:
    """The scene's centres and radii, rebuilt only when its obstacle tuple changes.

    The cache holds the tuple itself, so an identity match cannot be a recycled id.
    """
    global _SCENE_CACHE
    obstacles = scene.obstacles
    cached = _SCENE_CACHE
    if cached[0] is not obstacles:
        centers = np.ascontiguousarray(scene.centers[:, :2], dtype=float) if obstacles else np.zeros((0, 2))
        radii = np.ascontiguousarray(scene.radii, dtype=float)
        centers.setflags(write=False)
        radii.setflags(write=False)
        cached = _SCENE_CACHE = (obstacles, centers, radii)
    return cached[1], cached[2]


def _scene_arrays_3d(scene: Scene) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The scene's (k, 3) centres, radii and z weights (1.0 sphere, 0.0 cylinder), rebuilt
    only when its obstacle tuple changes (read-only, one tuple replaced whole)."""
    global _SCENE3_CACHE
    obstacles = scene.obstacles
    cached = _SCENE3_CACHE
    if cached[0] is not obstacles:
        given = scene.centers                      # (k, 2) when every obstacle is a cylinder
        centers = np.zeros((len(obstacles), 3))
        centers[:, :given.shape[1]] = given
        radii = np.ascontiguousarray(scene.radii, dtype=float)
        wz = np.ascontiguousarray(scene.spheres.astype(float))
        for a in (centers, radii, wz):
            a.setflags(write=False)
        cached = _SCENE3_CACHE = (obstacles, centers, radii, wz)
    return cached[1], cached[2], cached[3]


def _pair_index(n: int, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Link and obstacle index of each pair, link-major (read-only, cached)."""
    key = (n, k)
    cached = _PAIR_CACHE.get(key)
    if cached is None:
        link, obstacle = np.meshgrid(np.arange(n), np.arange(k), indexing="ij")
        link, obstacle = link.reshape(-1), obstacle.reshape(-1)
        link.setflags(write=False)
        obstacle.setflags(write=False)
        cached = _PAIR_CACHE[key] = (link, obstacle)
    return cached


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


#: Segments closer than this [m] count as touching (what :func:`first_self_collision` reports).
SELF_CONTACT_DISTANCE = 1e-9


def first_self_collision(starts: np.ndarray, ends: np.ndarray,
                         contact: float = SELF_CONTACT_DISTANCE) -> tuple[int, int] | None:
    """The first pair (in :func:`self_collision_pairs` order) of non-adjacent links whose
    segments come within ``contact``, or None.

    Exactly ``segment_distances(...) <= contact`` over all the pairs, but the distances are
    computed only for the pairs whose bounding boxes, grown by ``contact``, overlap: two
    segments closer than ``contact`` always pass that test, and most pairs of a chain fail it.

    Args:
        starts, ends: Link end points [m], shape (n, d).
    """
    n = starts.shape[0]
    if n < 3:
        return None
    if COMPILED:
        i, j = _self_collision_kernel(np.ascontiguousarray(starts, dtype=float),
                                      np.ascontiguousarray(ends, dtype=float), float(contact))
        return None if i < 0 else (int(i), int(j))
    cached = _SELF_CACHE.get(n)
    if cached is None:
        i, j = self_collision_pairs(n)
        mask = np.zeros((n, n), dtype=bool)
        mask[i, j] = True
        cached = _SELF_CACHE[n] = (i, j, mask)
    i, j, mask = cached
    lo = np.minimum(starts, ends)
    hi = np.maximum(starts, ends)
    hi_grown = hi + max(2.0 * contact, 1e-12)   # a margin over the contact distance: only more candidates
    # overlap[a, b]: the boxes of a and b overlap on every axis (needs a-before-b and b-before-a).
    overlap = (lo[:, None, :] <= hi_grown[None, :, :]).all(axis=2)
    overlap &= overlap.T
    overlap &= mask
    if not overlap.any():
        return None
    ci, cj = np.nonzero(overlap)          # row-major: the same order as triu_indices
    dist = segment_distances(starts[ci], ends[ci], starts[cj], ends[cj])
    hit = np.flatnonzero(dist <= contact)
    if hit.size:
        return int(ci[hit[0]]), int(cj[hit[0]])
    return None


# -- compiled kernels (numba, optional) ---------------------------------------------------------
#
# The same arithmetic as the numpy paths above, one scalar loop each, so that one call costs
# about a microsecond instead of a numpy call per operation. numba is optional: without it
# (or with FPS_QP_NUMBA=0 in the environment) the numpy paths run. The tests compare both
# with the reference functions.

_jit = _numba_jit()
#: True when the compiled (numba) kernels are in use.
COMPILED = _jit is not None

if COMPILED:
    @_jit
    def _pairs_kernel(points, centers, radii, point, normal, clearance):
        n = points.shape[0] - 1
        k = centers.shape[0]
        for i in range(n):
            sx, sy, sz = points[i, 0], points[i, 1], points[i, 2]
            dx, dy, dz = points[i + 1, 0] - sx, points[i + 1, 1] - sy, points[i + 1, 2] - sz
            length2 = max(dx * dx + dy * dy, 1e-300)
            for j in range(k):
                cx, cy = centers[j, 0], centers[j, 1]
                t = ((cx - sx) * dx + (cy - sy) * dy) / length2
                t = min(max(t, 0.0), 1.0)
                p = i * k + j
                px = sx + t * dx
                py = sy + t * dy
                point[p, 0] = px
                point[p, 1] = py
                point[p, 2] = sz + t * dz
                ox = px - cx
                oy = py - cy
                dist = np.sqrt(ox * ox + oy * oy)
                safe = max(dist, 1e-300)
                normal[p, 0] = ox / safe
                normal[p, 1] = oy / safe
                normal[p, 2] = 0.0
                clearance[p] = dist - radii[j]

    @_jit
    def _segment_distance(a0, a1, b0, b1):
        # Scalar segment_distances (Ericson 5.1.9), branch for branch.
        d = a0.shape[0]
        a = e = f = c = b = 0.0
        for m in range(d):
            d1 = a1[m] - a0[m]
            d2 = b1[m] - b0[m]
            r = a0[m] - b0[m]
            a += d1 * d1
            e += d2 * d2
            f += d2 * r
            c += d1 * r
            b += d1 * d2
        denom = a * e - b * b
        s = min(max((b * f - c * e) / denom, 0.0), 1.0) if denom > 1e-18 else 0.0
        t = (b * s + f) / e if e > 1e-18 else 0.0
        if t < 0:
            s = min(max(-c / a, 0.0), 1.0) if a > 1e-18 else 0.0
        elif t > 1:
            s = min(max((b - c) / a, 0.0), 1.0) if a > 1e-18 else 0.0
        t = min(max(t, 0.0), 1.0)
        g2 = 0.0
        for m in range(d):
            gap = (a0[m] + s * (a1[m] - a0[m])) - (b0[m] + t * (b1[m] - b0[m]))
            g2 += gap * gap
        return np.sqrt(g2)

    @_jit
    def _self_collision_kernel(starts, ends, contact):
        n, d = starts.shape
        grow = max(2.0 * contact, 1e-12)
        lo = np.empty((n, d))
        hi = np.empty((n, d))
        for i in range(n):
            for m in range(d):
                lo[i, m] = min(starts[i, m], ends[i, m])
                hi[i, m] = max(starts[i, m], ends[i, m]) + grow
        for i in range(n):
            for j in range(i + 2, n):
                apart = False
                for m in range(d):
                    if lo[i, m] > hi[j, m] or lo[j, m] > hi[i, m]:
                        apart = True
                        break
                if apart:
                    continue
                if _segment_distance(starts[i], ends[i], starts[j], ends[j]) <= contact:
                    return i, j
        return -1, -1

    @_jit
    def _rows_kernel(jw, point, normal, link, index, support, out):
        n = jw.shape[1]
        for r in range(index.shape[0]):
            p = index[r]
            px, py, pz = point[p, 0], point[p, 1], point[p, 2]
            nx, ny = normal[p, 0], normal[p, 1]
            li = link[p]
            for col in range(n):
                if support[li, col]:
                    jx = jw[0, col] + jw[4, col] * pz - jw[5, col] * py
                    jy = jw[1, col] + jw[5, col] * px - jw[3, col] * pz
                    out[r, col] = -(nx * jx + ny * jy)
                else:
                    out[r, col] = 0.0

    @_jit
    def _pairs3d_kernel(points, centers, radii, wz, link_radii, with_link_radii, point, normal, clearance):
        # link_obstacle_pairs_3d per pair: the z terms weighted by wz (1 sphere, 0 cylinder),
        # each sum in numpy's order (x + y) + z.
        n = points.shape[0] - 1
        k = centers.shape[0]
        for i in range(n):
            sx, sy, sz = points[i, 0], points[i, 1], points[i, 2]
            dx, dy, dz = points[i + 1, 0] - sx, points[i + 1, 1] - sy, points[i + 1, 2] - sz
            for j in range(k):
                w = wz[j]
                cx, cy, cz = centers[j, 0], centers[j, 1], centers[j, 2]
                length2 = max(dx * dx + dy * dy + dz * dz * w, 1e-300)
                t = ((cx - sx) * dx + (cy - sy) * dy + (cz - sz) * dz * w) / length2
                t = min(max(t, 0.0), 1.0)
                p = i * k + j
                px = sx + t * dx
                py = sy + t * dy
                pz = sz + t * dz
                point[p, 0] = px
                point[p, 1] = py
                point[p, 2] = pz
                ox = px - cx
                oy = py - cy
                oz = (pz - cz) * w
                dist = np.sqrt(ox * ox + oy * oy + oz * oz)
                safe = max(dist, 1e-300)
                normal[p, 0] = ox / safe
                normal[p, 1] = oy / safe
                normal[p, 2] = oz / safe
                if with_link_radii:
                    clearance[p] = dist - (radii[j] + link_radii[i])
                else:
                    clearance[p] = dist - radii[j]

    @_jit
    def _rows3_kernel(jw, point, normal, link, index, support, out):
        n = jw.shape[1]
        for r in range(index.shape[0]):
            p = index[r]
            px, py, pz = point[p, 0], point[p, 1], point[p, 2]
            nx, ny, nz = normal[p, 0], normal[p, 1], normal[p, 2]
            li = link[p]
            for col in range(n):
                if support[li, col]:
                    jx = jw[0, col] + jw[4, col] * pz - jw[5, col] * py
                    jy = jw[1, col] + jw[5, col] * px - jw[3, col] * pz
                    jz = jw[2, col] + jw[3, col] * py - jw[4, col] * px
                    out[r, col] = -(nx * jx + ny * jy + nz * jz)
                else:
                    out[r, col] = 0.0
