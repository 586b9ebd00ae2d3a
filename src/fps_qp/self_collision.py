"""Self-collision distances between link capsules, and which link pairs to check.

Each link is the capsule of radius ``robot.link_radii[i]`` around the segment from joint
``i``'s origin to the next (the last ends at the end-effector), as the obstacle pairs model
links (:mod:`fps_qp.geometry`). For a pair of links ``(a, b)`` with closest points ``p_a``,
``p_b`` on their segments, the distance is ``|p_a - p_b| - r_a - r_b`` and its rate is
``u^T (J_{p_a} - J_{p_b}) qdot`` with ``u = (p_a - p_b) / |p_a - p_b|`` (both points move:
Eq. (16)'s row, once per link, with opposite signs). :class:`SelfPairs` exposes the same
``select`` / ``rows`` / ``clearance`` contract as :class:`~fps_qp.geometry.ObstaclePairs`, so
the obstacle velocity damper's rule applies to it unchanged
(:class:`~fps_qp.limits.SelfCollisionDamper`).

Which pairs (:func:`self_collision_pairs`):

* never two links that touch by construction: a pair needs a link of non-zero length
  between them (the Panda's zero-length links 1 and 5 merge their neighbours);
* where the arm's SRDF is known (example-robot-data ships one beside the Panda's and the
  UR's URDF, :func:`find_srdf`), only pairs whose URDF bodies have a pair the SRDF does not
  disable (its ``Adjacent``/``Never``/``Default`` entries, MoveIt's sampling); without an
  SRDF every remaining pair is checked (a pair never seen colliding on a few hundred samples
  may still collide, so it is not dropped on a guess);
* never a pair that is within the safety distance at every one of
  :data:`ALWAYS_SAMPLES` configurations sampled across the joint limits (capsules fatter
  than the short link between them, such as the Panda's 6 cm wrist around its 8.8 cm
  link 6): no damper can separate them.

All lengths in metres.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from .compiled import jit
from .robot import KinematicState, Robot

__all__ = ["ALWAYS_SAMPLES", "SelfCollisionModel", "SelfPairs", "capsule_distances", "find_srdf",
           "self_collision_pairs", "srdf_disabled_pairs"]

#: Configurations sampled across the joint limits to find pairs that always touch.
ALWAYS_SAMPLES = 256


@jit
def segment_closest(a0x, a0y, a0z, d1x, d1y, d1z, b0x, b0y, b0z, d2x, d2y, d2z):  # pragma: no cover - compiled
    """Parameters ``(s, t)`` in [0, 1] of the closest points ``a0 + s d1`` and ``b0 + t d2``
    of two segments (Ericson, Real-Time Collision Detection 5.1.9, degenerate segments
    included)."""
    rx, ry, rz = a0x - b0x, a0y - b0y, a0z - b0z
    a = d1x * d1x + d1y * d1y + d1z * d1z
    e = d2x * d2x + d2y * d2y + d2z * d2z
    f = d2x * rx + d2y * ry + d2z * rz
    eps = 1e-18
    if a <= eps and e <= eps:
        return 0.0, 0.0
    if a <= eps:
        return 0.0, min(max(f / e, 0.0), 1.0)
    c = d1x * rx + d1y * ry + d1z * rz
    if e <= eps:
        return min(max(-c / a, 0.0), 1.0), 0.0
    b = d1x * d2x + d1y * d2y + d1z * d2z
    denom = a * e - b * b
    s = min(max((b * f - c * e) / denom, 0.0), 1.0) if denom > eps else 0.0
    t = (b * s + f) / e
    if t < 0.0:
        t = 0.0
        s = min(max(-c / a, 0.0), 1.0)
    elif t > 1.0:
        t = 1.0
        s = min(max((b - c) / a, 0.0), 1.0)
    return s, t


@jit
def _capsule_pairs_kernel(points, first, second, radii, point_a, point_b, normal, clearance):  # pragma: no cover
    """Closest points, unit normal (from link ``b`` to link ``a``) and capsule distance of
    each pair ``(first[p], second[p])``.

    Args:
        points: Joint origins then the tip [m], shape (n+1, 3).
        first, second: Links of each pair, shape (p,), int64.
        radii: Capsule radius of each link [m], shape (n,).
        point_a, point_b, normal: Out, shape (p, 3).
        clearance: Out [m], shape (p,).
    """
    for p in range(first.shape[0]):
        i, j = first[p], second[p]
        a0x, a0y, a0z = points[i, 0], points[i, 1], points[i, 2]
        d1x, d1y, d1z = points[i + 1, 0] - a0x, points[i + 1, 1] - a0y, points[i + 1, 2] - a0z
        b0x, b0y, b0z = points[j, 0], points[j, 1], points[j, 2]
        d2x, d2y, d2z = points[j + 1, 0] - b0x, points[j + 1, 1] - b0y, points[j + 1, 2] - b0z
        s, t = segment_closest(a0x, a0y, a0z, d1x, d1y, d1z, b0x, b0y, b0z, d2x, d2y, d2z)
        pax, pay, paz = a0x + s * d1x, a0y + s * d1y, a0z + s * d1z
        pbx, pby, pbz = b0x + t * d2x, b0y + t * d2y, b0z + t * d2z
        point_a[p, 0], point_a[p, 1], point_a[p, 2] = pax, pay, paz
        point_b[p, 0], point_b[p, 1], point_b[p, 2] = pbx, pby, pbz
        ux, uy, uz = pax - pbx, pay - pby, paz - pbz
        dist = np.sqrt(ux * ux + uy * uy + uz * uz)
        safe = max(dist, 1e-300)
        normal[p, 0], normal[p, 1], normal[p, 2] = ux / safe, uy / safe, uz / safe
        clearance[p] = dist - radii[i] - radii[j]


@dataclass(frozen=True)
class SelfPairs:
    """Link-link pairs of one configuration: the :class:`~fps_qp.geometry.ObstaclePairs`
    contract (``select``, ``rows``, ``clearance``) for two moving bodies.

    Attributes:
        first, second: The two links of each pair (``first < second``), shape (p,).
        point_a, point_b: Closest points on the segments of ``first`` and ``second`` [m],
            shape (p, 3).
        normal: Unit vector from ``point_b`` to ``point_a``, shape (p, 3).
        clearance: Capsule distance ``|p_a - p_b| - r_a - r_b`` [m], shape (p,).
    """

    first: np.ndarray
    second: np.ndarray
    point_a: np.ndarray
    point_b: np.ndarray
    normal: np.ndarray
    clearance: np.ndarray

    def __len__(self) -> int:
        return self.first.size

    def select(self, mask: np.ndarray) -> "SelfPairs":
        """The pairs where ``mask`` is True (or at the indices ``mask``)."""
        return SelfPairs(self.first[mask], self.second[mask], self.point_a[mask], self.point_b[mask],
                         self.normal[mask], self.clearance[mask])

    def rows(self, state: KinematicState) -> np.ndarray:
        """``-u^T (J_{p_a} - J_{p_b})`` of each pair, shape (p, n): ``rows @ qdot`` is the
        rate at which the distance *decreases* (Eq. 16's sign)."""
        if not len(self):
            return np.zeros((0, state.q.size))
        ja = state.point_jacobians(self.point_a, self.first)
        jb = state.point_jacobians(self.point_b, self.second)
        return -np.einsum("pi,pin->pn", self.normal, ja - jb)

    def names(self) -> list[str]:
        """``links 2 and 5`` for each pair (1-based, as the faults name links)."""
        return [f"links {int(a) + 1} and {int(b) + 1}" for a, b in zip(self.first, self.second)]


def capsule_distances(points: np.ndarray, first: np.ndarray, second: np.ndarray,
                      radii: np.ndarray) -> SelfPairs:
    """:class:`SelfPairs` of the link pairs ``(first, second)`` at the joint points ``points``
    (:attr:`~fps_qp.robot.KinematicState.joint_points`, shape (n+1, 3))."""
    p = first.size
    point_a, point_b, normal = np.empty((p, 3)), np.empty((p, 3)), np.empty((p, 3))
    clearance = np.empty(p)
    if p:
        _capsule_pairs_kernel(np.ascontiguousarray(points, dtype=float), first, second, radii,
                              point_a, point_b, normal, clearance)
    return SelfPairs(first, second, point_a, point_b, normal, clearance)


# -- which pairs ---------------------------------------------------------------------------------

def find_srdf(robot: Robot) -> Path | None:
    """The SRDF beside the robot's URDF (``<pkg>/urdf/x.urdf`` -> ``<pkg>/srdf/x.srdf``, also
    tried without a ``_robot``/``_collision`` suffix, as example-robot-data names them), or
    None."""
    if robot.urdf_path is None:
        return None
    urdf = Path(robot.urdf_path)
    folder = urdf.parent.parent / "srdf"
    stem = urdf.stem
    for name in dict.fromkeys([stem, re.sub(r"_(robot|collision)$", "", stem)]):
        candidate = folder / f"{name}.srdf"
        if candidate.is_file():
            return candidate
    return None


def srdf_disabled_pairs(path: str | Path) -> tuple[set[frozenset[str]], set[str]]:
    """``(disabled link pairs, every link the SRDF names)`` of an SRDF's ``disable_collisions``."""
    import xml.etree.ElementTree as ElementTree

    disabled: set[frozenset[str]] = set()
    named: set[str] = set()
    for entry in ElementTree.parse(str(path)).getroot().iter("disable_collisions"):
        a, b = entry.get("link1"), entry.get("link2")
        if a and b:
            disabled.add(frozenset((a, b)))
            named.update((a, b))
    return disabled, named


def _link_bodies(robot: Robot) -> list[set[str]]:
    """URDF bodies each link's capsule stands for: the bodies attached to joint ``i`` (the
    last link also carries the fixed bodies after the last joint: the hand, the fingers)."""
    bodies: list[set[str]] = [set() for _ in range(robot.n)]
    for frame in robot.model.frames:
        if frame.type == pin.FrameType.BODY and 1 <= frame.parentJoint <= robot.n:
            bodies[frame.parentJoint - 1].add(frame.name)
    return bodies


def _srdf_allows(robot: Robot, srdf: Path) -> np.ndarray:
    """``allow[i, j]``: some body of link i and some body of link j are not disabled by the
    SRDF (a link none of whose bodies the SRDF names is checked against every other)."""
    disabled, named = srdf_disabled_pairs(srdf)
    bodies = [b & named for b in _link_bodies(robot)]
    allow = np.ones((robot.n, robot.n), dtype=bool)
    for i in range(robot.n):
        for j in range(robot.n):
            if bodies[i] and bodies[j]:
                allow[i, j] = any(frozenset((a, b)) not in disabled for a in bodies[i] for b in bodies[j] if a != b)
    return allow


def _always_touching(robot: Robot, first: np.ndarray, second: np.ndarray, safety_distance: float,
                     samples: int = ALWAYS_SAMPLES) -> np.ndarray:
    """True for each pair within ``safety_distance`` at every sampled configuration (seeded:
    the same pairs every run)."""
    if not first.size:
        return np.zeros(0, dtype=bool)
    rng = np.random.default_rng(0)
    lower = np.where(np.isfinite(robot.lower), robot.lower, -np.pi)
    upper = np.where(np.isfinite(robot.upper), robot.upper, np.pi)
    always = np.ones(first.size, dtype=bool)
    for _ in range(samples):
        state = robot.state(rng.uniform(lower, upper))
        always &= capsule_distances(state.joint_points, first, second, robot.link_radii).clearance < safety_distance
        if not always.any():
            break
    return always


def self_collision_pairs(robot: Robot, safety_distance: float, srdf: str | Path | None = None
                         ) -> tuple[np.ndarray, np.ndarray, str]:
    """The link pairs to keep apart (see the module doc), and where their choice came from.

    Args:
        robot: The arm, with its ``link_radii``.
        safety_distance: ``d_s`` [m]: a pair closer than it at every sampled configuration
            is left out.
        srdf: The SRDF whose ``disable_collisions`` apply; None: :func:`find_srdf`.

    Returns:
        ``(first, second, source)``: int64 arrays of link indices (first < second) and
        ``"srdf <path>"`` or ``"all non-adjacent pairs"``.
    """
    n = robot.n
    length_before = np.concatenate([[0.0], np.cumsum(robot.link_lengths)])
    i, j = np.triu_indices(n, k=2)
    between = length_before[j] - length_before[i + 1]        # length of the links strictly between
    keep = between > 1e-9
    srdf_path = Path(srdf) if srdf is not None else find_srdf(robot)
    source = "all non-adjacent pairs"
    if srdf_path is not None:
        keep &= _srdf_allows(robot, srdf_path)[i, j]
        source = f"srdf {srdf_path}"
    first, second = i[keep].astype(np.int64), j[keep].astype(np.int64)
    touching = _always_touching(robot, first, second, safety_distance)
    return first[~touching], second[~touching], source


class SelfCollisionModel:
    """The checked link pairs of one arm and their distances at a configuration.

    Args:
        robot: The arm (its ``link_radii`` are read at construction).
        safety_distance: ``d_s`` [m], for the choice of pairs (:func:`self_collision_pairs`).
        srdf: See :func:`self_collision_pairs`.

    Attributes:
        first, second: The checked pairs.
        source: Where the choice of pairs came from.
    """

    def __init__(self, robot: Robot, safety_distance: float, srdf: str | Path | None = None) -> None:
        self.radii = np.ascontiguousarray(robot.link_radii, dtype=float).copy()
        self.first, self.second, self.source = self_collision_pairs(robot, safety_distance, srdf)
        self._last: tuple[KinematicState, SelfPairs] | None = None

    def __len__(self) -> int:
        return self.first.size

    def pairs(self, state: KinematicState) -> SelfPairs:
        """Every checked pair at ``state`` (the last state's pairs are reused)."""
        last = self._last
        if last is not None and last[0] is state:
            return last[1]
        pairs = capsule_distances(state.joint_points, self.first, self.second, self.radii)
        self._last = (state, pairs)
        return pairs
