"""Link-obstacle closest points (Eq. 12-15, clamped to the segment), their Jacobian rows
(Eq. 16-17), and self-collision.

A link is the segment between consecutive joint origins, or a capsule around it when the
robot has link radii. Obstacles are spheres, measured in 3-D, or the paper's vertical
cylinders, measured in the x-y plane: one formula covers both, with the z terms weighted by
1 for a sphere and 0 for a cylinder. A planar arm among cylinders is that formula with
every z term zero, not a second implementation.

Each computation is one kernel written as plain loops (:func:`fps_qp.compiled.jit`: numba
when installed, else the same code interpreted): the pairs, the rows (:func:`rows_kernel`,
which other kernels call too), the self-collision check. The tests hold them to independent
numpy references (``tests/reference.py``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .compiled import jit

if TYPE_CHECKING:
    from .robot import KinematicState
    from .scene import Scene

__all__ = ["SELF_CONTACT_DISTANCE", "ObstaclePairs", "chain_collision_kernel", "first_chain_self_collision",
           "first_self_collision", "link_obstacle_pairs", "pair_arrays", "pair_index", "pairs_kernel", "pairs_of",
           "rows_kernel", "scene_arrays", "self_collision_pairs"]

#: Segments closer than this [m] count as touching (what :func:`first_self_collision` reports).
SELF_CONTACT_DISTANCE = 1e-9


# -- kernels -------------------------------------------------------------------------------------

@jit
def pairs_kernel(points, obstacles, link_radii, point, normal, clearance):
    """Eq. (12)-(15) for every (link, obstacle) pair, link-major: pair ``i * k + j``.

    For link ``i`` from ``s`` along ``d`` and obstacle ``j`` with centre ``c`` and z weight
    ``w``: ``t = clamp(w.(c - s) / w.(d, d), 0, 1)``, the closest point ``s + t d``, the
    normal the weighted offset from ``c`` to it, normalised, and the clearance its length
    minus the obstacle's and the link's radius. Each weighted sum is ``(x + y) + z w``; with
    ``w = 0`` the z terms add exact zeros.

    Args:
        points: Joint origins then the tip [m], shape (n+1, 3).
        obstacles: Per obstacle: centre x, y, z [m], radius [m], z weight (1 sphere, 0
            cylinder), shape (k, 5).
        link_radii: Capsule radius of each link [m], shape (n,).
        point, normal: Out, shape (n k, 3).
        clearance: Out [m], shape (n k,).
    """
    n = points.shape[0] - 1
    k = obstacles.shape[0]
    for i in range(n):
        sx, sy, sz = points[i, 0], points[i, 1], points[i, 2]
        dx, dy, dz = points[i + 1, 0] - sx, points[i + 1, 1] - sy, points[i + 1, 2] - sz
        for j in range(k):
            cx, cy, cz, w = obstacles[j, 0], obstacles[j, 1], obstacles[j, 2], obstacles[j, 4]
            length2 = max(dx * dx + dy * dy + dz * dz * w, 1e-300)
            t = ((cx - sx) * dx + (cy - sy) * dy + (cz - sz) * dz * w) / length2
            t = min(max(t, 0.0), 1.0)                               # Eq. (12), clamped
            p = i * k + j
            px = sx + t * dx                                        # Eq. (13)
            py = sy + t * dy
            pz = sz + t * dz
            point[p, 0] = px
            point[p, 1] = py
            point[p, 2] = pz
            ox = px - cx
            oy = py - cy
            oz = (pz - cz) * w
            dist = np.sqrt(ox * ox + oy * oy + oz * oz)             # Eq. (14)
            safe = max(dist, 1e-300)
            normal[p, 0] = ox / safe                                # Eq. (15)
            normal[p, 1] = oy / safe
            normal[p, 2] = oz / safe
            clearance[p] = dist - (obstacles[j, 3] + link_radii[i])


@jit
def rows_kernel(jw, point, normal, link, index, support, out):
    """Obstacle Jacobian rows ``J_ci = -u_i^T J_{s_ci}`` (Eq. 16) of the pairs ``index``.

    The point Jacobian is Eq. (17)'s shift of the world-frame joint Jacobian,
    ``J_s = J[:3] + J[3:] x s``, on the columns of the joints that move the link; each row is
    ``-(nx jx + ny jy + nz jz)``.

    Args:
        jw: World-frame joint Jacobian, shape (6, n).
        point, normal: Closest points [m] and unit normals of the pairs, shape (p, 3).
        link: Link of each pair, shape (p,), int64.
        index: The pairs to write, shape (r,), int64.
        support: ``support[i, k]``: joint k moves link i, shape (n, n).
        out: Out, shape (r, n).
    """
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


@jit
def _segment_distance(a0, a1, b0, b1):
    """Minimum distance [m] between segments ``a0-a1`` and ``b0-b1`` of any dimension.

    Ericson, Real-Time Collision Detection 5.1.9: the closest parameters ``s``, ``t`` of the
    two lines, ``t`` clamped to [0, 1] and ``s`` recomputed where it left.
    """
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
    if e <= 1e-18:    # b is a point: the closest point of a to it
        s = min(max(-c / a, 0.0), 1.0) if a > 1e-18 else 0.0
    elif t < 0:
        s = min(max(-c / a, 0.0), 1.0) if a > 1e-18 else 0.0
    elif t > 1:
        s = min(max((b - c) / a, 0.0), 1.0) if a > 1e-18 else 0.0
    t = min(max(t, 0.0), 1.0)
    g2 = 0.0
    for m in range(d):
        gap = (a0[m] + s * (a1[m] - a0[m])) - (b0[m] + t * (b1[m] - b0[m]))
        g2 += gap * gap
    return np.sqrt(g2)


@jit
def _self_collision_kernel(starts, ends, contact):
    """The first pair ``(i, j)``, ``j >= i + 2``, of segments within ``contact``, or (-1, -1).

    The distance is computed only for pairs whose bounding boxes, grown by a margin over
    ``contact``, overlap: two segments closer than ``contact`` always pass that test.
    """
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


# -- pairs and rows ------------------------------------------------------------------------------

@dataclass(slots=True, eq=False)   # not frozen: built every tick (read it, never write it)
class ObstaclePairs:
    """Every (link, obstacle) pair of one configuration, flattened link-major.

    Attributes:
        link: Link index of each pair, shape (p,).
        obstacle: Obstacle index of each pair, shape (p,).
        point: Closest point on the link ``s_ci`` (Eq. 13) [m], shape (p, 3).
        normal: Unit vector from the obstacle to ``s_ci`` (Eq. 15), shape (p, 3); zero z
            for a vertical cylinder.
        clearance: Distance from the obstacle surface ``d_ci - radius`` [m], shape (p,).
    """

    link: np.ndarray
    obstacle: np.ndarray
    point: np.ndarray
    normal: np.ndarray
    clearance: np.ndarray

    @classmethod
    def empty(cls) -> "ObstaclePairs":
        """No pairs (a scene without obstacles): one shared read-only instance."""
        return _NO_PAIRS

    def __len__(self) -> int:
        return self.link.size

    def select(self, mask: np.ndarray) -> "ObstaclePairs":
        """The pairs where ``mask`` is True (or at the indices ``mask``)."""
        return ObstaclePairs(self.link[mask], self.obstacle[mask], self.point[mask],
                             self.normal[mask], self.clearance[mask])

    def rows(self, state: KinematicState) -> np.ndarray:
        """Obstacle Jacobian rows ``J_ci = -u_i^T J_{s_ci}`` (Eq. 16), shape (p, n).

        ``J_ci qdot`` is the rate at which the clearance *decreases*.
        """
        return self.rows_of(np.arange(len(self)), state)

    def rows_of(self, index: np.ndarray, state: KinematicState) -> np.ndarray:
        """``self.select(index).rows(state)`` without building the selection.

        Args:
            index: Pair indices, or a boolean mask over the pairs.
            state: The kinematics the pairs were computed from.

        Returns:
            Shape (len(index), n), in the order of ``index``.
        """
        index = np.asarray(index)
        if index.dtype == bool:
            index = np.flatnonzero(index)
        out = np.empty((index.size, state.q.size))
        if index.size:
            rows_kernel(np.ascontiguousarray(state.jacobian_world, dtype=float), self.point, self.normal,
                        np.ascontiguousarray(self.link, dtype=np.int64), np.ascontiguousarray(index, dtype=np.int64),
                        state.support, out)
        return out


def _no_pairs() -> ObstaclePairs:
    none = np.zeros(0, dtype=np.int64)
    arrays = (none, none, np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0))
    for array in arrays:
        array.setflags(write=False)
    return ObstaclePairs(*arrays)


_NO_PAIRS = _no_pairs()


def link_obstacle_pairs(state: KinematicState, scene: Scene,
                        link_radii: np.ndarray | None = None) -> ObstaclePairs:
    """Closest point of every link to every obstacle, Eq. (12)-(15).

    The projection ``p_i = e_i^T (s_0 - s_i)`` is clamped to ``[0, link length]`` so the
    closest point lies on the segment (the paper omits the clamp); the distance is measured
    in 3-D to a sphere and in the x-y plane to a vertical cylinder (see the module doc). The
    normal is the gradient of the distance with respect to the closest point, so
    ``-n^T J(point)`` (Eq. 16, :meth:`ObstaclePairs.rows`) is the rate at which the
    clearance shrinks, for capsules as for segments.

    Args:
        state: Kinematics of the configuration.
        scene: The obstacles.
        link_radii: Capsule radius of each link [m], shape (n,); None for segments.
    """
    points = np.ascontiguousarray(state.joint_points, dtype=float)
    n = points.shape[0] - 1
    obstacles, radii, point, normal, clearance = pair_arrays(scene, n, link_radii)
    if not clearance.size:
        return ObstaclePairs.empty()
    pairs_kernel(points, obstacles, radii, point, normal, clearance)
    return pairs_of(obstacles.shape[0], point, normal, clearance)


def pair_arrays(scene: Scene, n: int, link_radii: np.ndarray | None) -> tuple[np.ndarray, ...]:
    """What :func:`pairs_kernel` reads and writes for ``n`` links among the scene's obstacles:
    ``(obstacles, radii, point, normal, clearance)``, the last three new (empty for no obstacle)."""
    obstacles, radii = scene_arrays(scene, n, link_radii)
    pairs = n * obstacles.shape[0]
    return (obstacles, radii, np.empty((pairs, 3)), np.empty((pairs, 3)), np.empty(pairs))


def scene_arrays(scene: Scene, n: int, link_radii: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """What :func:`pairs_kernel` reads for ``n`` links among the scene's obstacles:
    ``(obstacles, radii)``, both read-only and cached."""
    return _scene_array(scene), _link_radii(link_radii, n)


def pairs_of(k: int, point: np.ndarray, normal: np.ndarray, clearance: np.ndarray) -> ObstaclePairs:
    """The :class:`ObstaclePairs` of :func:`pairs_kernel`'s output among ``k`` obstacles."""
    if not k:
        return ObstaclePairs.empty()
    link, obstacle = pair_index(clearance.size // k, k)
    return ObstaclePairs(link, obstacle, point, normal, clearance)


# (obstacles tuple, (k, 5) array of centre x, y, z, radius, z weight): one tuple replaced
# whole, so that a thread never reads the centres of one scene with the radii of another.
_SCENE_CACHE: tuple = (None, np.zeros((0, 5)))
_PAIR_CACHE: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = {}
_ZEROS: dict[int, np.ndarray] = {}     # read-only zero radii per link count


def _scene_array(scene: Scene) -> np.ndarray:
    """The scene's obstacles as :func:`pairs_kernel` reads them (read-only), rebuilt only
    when its obstacle tuple changes. The cache holds the tuple itself, so an identity match
    cannot be a recycled id."""
    global _SCENE_CACHE
    obstacles = scene.obstacles
    cached = _SCENE_CACHE
    if cached[0] is not obstacles:
        array = np.zeros((len(obstacles), 5))
        if obstacles:
            given = scene.centers                  # (k, 2) when every obstacle is a cylinder
            array[:, :given.shape[1]] = given
            array[:, 3] = scene.radii
            array[:, 4] = scene.spheres
        array.setflags(write=False)
        cached = _SCENE_CACHE = (obstacles, array)
    return cached[1]


def _link_radii(link_radii: np.ndarray | None, n: int) -> np.ndarray:
    """``link_radii`` as a contiguous float array of shape (n,) (zeros for None)."""
    if link_radii is None:
        zeros = _ZEROS.get(n)
        if zeros is None:
            zeros = _ZEROS[n] = np.zeros(n)
            zeros.setflags(write=False)
        return zeros
    if isinstance(link_radii, np.ndarray) and link_radii.shape == (n,) and link_radii.dtype == np.float64 \
            and link_radii.flags.c_contiguous:
        return link_radii
    return np.ascontiguousarray(np.broadcast_to(np.asarray(link_radii, dtype=float), (n,)))


def pair_index(n: int, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Link and obstacle index of each pair, link-major (read-only, cached)."""
    key = (n, k)
    cached = _PAIR_CACHE.get(key)
    if cached is None:
        link, obstacle = np.meshgrid(np.arange(n, dtype=np.int64), np.arange(k, dtype=np.int64), indexing="ij")
        link, obstacle = link.reshape(-1), obstacle.reshape(-1)
        link.setflags(write=False)
        obstacle.setflags(write=False)
        cached = _PAIR_CACHE[key] = (link, obstacle)
    return cached


# -- self-collision ------------------------------------------------------------------------------

def self_collision_pairs(n_links: int) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs (i, j) of non-adjacent links, ``j >= i + 2``, in the order
    :func:`first_self_collision` visits them."""
    i, j = np.triu_indices(n_links, k=2)
    return i, j


def first_self_collision(starts: np.ndarray, ends: np.ndarray,
                         contact: float = SELF_CONTACT_DISTANCE) -> tuple[int, int] | None:
    """The first pair (in :func:`self_collision_pairs` order) of non-adjacent links whose
    segments come within ``contact``, or None.

    Args:
        starts, ends: Link end points [m], shape (n, d).
        contact: Distance [m] at or below which two segments touch.
    """
    if starts.shape[0] < 3:
        return None
    i, j = _self_collision_kernel(np.ascontiguousarray(starts, dtype=float),
                                  np.ascontiguousarray(ends, dtype=float), float(contact))
    return None if i < 0 else (int(i), int(j))


@jit
def chain_collision_kernel(points, starts, ends, contact):
    """:func:`_self_collision_kernel` on the segments ``points[starts[i]] -> points[ends[i]]``."""
    return _self_collision_kernel(points[starts], points[ends], contact)


def first_chain_self_collision(points: np.ndarray, starts: np.ndarray, ends: np.ndarray,
                               contact: float = SELF_CONTACT_DISTANCE) -> tuple[int, int] | None:
    """:func:`first_self_collision` of the links from ``points[starts]`` to ``points[ends]``
    (joint-point rows, int64), in one kernel call: the per-tick check of a chain."""
    if starts.size < 3:
        return None
    i, j = chain_collision_kernel(points, starts, ends, float(contact))
    return None if i < 0 else (int(i), int(j))

