"""Obstacles of every common shape, measured exactly through coal.

The paper's vertical cylinders and the spheres keep their compiled kernels
(:mod:`fps_qp.geometry`); every other obstacle (:attr:`~fps_qp.scene.Obstacle.is_exact`:
a box, a capsule, a finite cylinder, a half-space, a mesh or its convex hull) is a coal
shape. Three things are measured here:

* the (link, obstacle) pairs of the IK (:class:`ShapeDistances`): each link is a
  ``coal.Capsule`` of its radius around its segment (a ``coal.Sphere`` for a zero-length
  link), and coal's signed distance gives the clearance, the witness point on the link and
  the normal, in the :class:`~fps_qp.geometry.ObstaclePairs` contract, so the obstacle
  task's and the dampers' rows (Eq. 16) are the ones of the capsule model;
* the distance of points from an obstacle's surface (:func:`signed_distance`), closed
  forms for the primitives (the planner's grid reads millions of cells) and coal for a mesh;
* the distance of a segment from an obstacle (:func:`segment_clearance`, the taut path).

:func:`scene_pairs` merges the kernels' pairs and coal's into one link-major list.
All lengths in metres.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Callable, Sequence

import numpy as np

from .geometry import ObstaclePairs

if TYPE_CHECKING:
    from .robot import KinematicState
    from .scene import Obstacle, Scene

try:  # coal is what Pinocchio's geometry module wraps
    import coal
except ImportError:  # pragma: no cover - Pinocchio built against the old name
    import hppfcl as coal  # type: ignore[no-redef]

__all__ = ["HALFSPACE_SPAN", "ShapeDistances", "check_obstacle", "coal_shape", "obstacle_frame",
           "scene_pairs", "segment_clearance", "signed_distance", "split_scene", "surface_triangles"]

#: Half-width [m] of the square a half-space is drawn as (its plane is unbounded).
HALFSPACE_SPAN = 1.0

_Z = np.array([0.0, 0.0, 1.0])


# -- checks and frames ---------------------------------------------------------------------------

def check_obstacle(obstacle: "Obstacle") -> None:
    """Raise ``ValueError`` unless an exact-shape obstacle has what its shape needs."""
    shape = obstacle.shape
    needs = {"box": ("size",), "capsule": ("length",), "cylinder": ("length",), "halfspace": ("normal",),
             "mesh": ("file",)}.get(shape, ())
    for name in needs:
        if getattr(obstacle, name) is None:
            raise ValueError(f"a {shape} needs {name}")
    if shape == "box" and not np.all(obstacle.size > 0):
        raise ValueError(f"a box's size must be > 0 along every axis, got {obstacle.size.tolist()}")
    if shape in ("capsule", "cylinder"):
        if not obstacle.length > 0:
            raise ValueError(f"a {shape}'s length must be > 0, got {obstacle.length}")
        if not obstacle.radius > 0:
            raise ValueError(f"a {shape}'s radius must be > 0, got {obstacle.radius}")
    for name in ("axis", "normal", "orientation"):
        value = getattr(obstacle, name)
        if value is not None and not np.linalg.norm(value) > 1e-9:
            raise ValueError(f"a {shape}'s {name} must not be zero")
    if shape == "mesh" and not obstacle.scale > 0:
        raise ValueError(f"a mesh's scale must be > 0, got {obstacle.scale}")


def _rotation_to(direction: np.ndarray) -> np.ndarray:
    """A rotation whose z column is the unit ``direction``."""
    z = direction / np.linalg.norm(direction)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def _quaternion_matrix(quat: np.ndarray) -> np.ndarray:
    """Rotation matrix of a quaternion ``(x, y, z, w)`` (normalised here)."""
    x, y, z, w = quat / np.linalg.norm(quat)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def obstacle_frame(obstacle: "Obstacle") -> tuple[np.ndarray, np.ndarray]:
    """``(rotation (3, 3), translation (3,))`` of the obstacle's own frame in the world: its
    axis along z for a capsule, a cylinder or a half-space's normal, its quaternion for a box
    or a mesh."""
    if obstacle.shape in ("capsule", "cylinder"):
        rotation = _rotation_to(_Z if obstacle.axis is None else obstacle.axis)
    elif obstacle.shape == "halfspace":
        rotation = _rotation_to(obstacle.normal)
    elif obstacle.orientation is not None:
        rotation = _quaternion_matrix(obstacle.orientation)
    else:
        rotation = np.eye(3)
    return rotation, np.asarray(obstacle.center, dtype=float)


_MESHES: dict[tuple[str, float, bool], object] = {}


def _mesh(obstacle: "Obstacle"):
    """The coal mesh (or convex hull) of a mesh obstacle, loaded once per file."""
    key = (str(Path(obstacle.file).resolve()), float(obstacle.scale), bool(obstacle.convex))
    if key not in _MESHES:
        if not Path(key[0]).is_file():
            raise FileNotFoundError(f"mesh file not found: {obstacle.file}")
        mesh = coal.MeshLoader().load(key[0], np.full(3, key[1]))
        if key[2]:
            mesh.buildConvexHull(True, "Qt")
            mesh = mesh.convex
        _MESHES[key] = mesh
    return _MESHES[key]


def coal_shape(obstacle: "Obstacle"):
    """``(coal geometry, coal.Transform3s)`` of an exact-shape obstacle in the world. A
    half-space is ``coal.Halfspace(n, n . c)``, placed at the origin (coal's half-space is
    ``n . x <= d``, the solid side)."""
    rotation, translation = obstacle_frame(obstacle)
    shape = obstacle.shape
    if shape == "halfspace":
        normal = obstacle.normal / np.linalg.norm(obstacle.normal)
        return coal.Halfspace(normal, float(normal @ translation)), coal.Transform3s()
    if shape == "box":
        geometry = coal.Box(*(float(v) for v in obstacle.size))
    elif shape == "capsule":
        geometry = coal.Capsule(float(obstacle.radius), float(obstacle.length))
    elif shape == "cylinder":
        geometry = coal.Cylinder(float(obstacle.radius), float(obstacle.length))
    elif shape == "mesh":
        geometry = _mesh(obstacle)
    else:
        raise ValueError(f"{shape} is measured by fps_qp.geometry, not through coal")
    return geometry, coal.Transform3s(rotation, translation)


# -- point and segment distances -----------------------------------------------------------------

def _box_distance(local: np.ndarray, half: np.ndarray) -> np.ndarray:
    """Signed distance of points in a box's frame from its surface (centred, half extents)."""
    q = np.abs(local) - half
    outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
    return outside + np.minimum(q.max(axis=1), 0.0)


def signed_distance(obstacle: "Obstacle", points: np.ndarray) -> np.ndarray:
    """Distance of points from an exact-shape obstacle's surface [m], negative inside.

    Closed forms in the obstacle's frame for the primitives; coal (a point against the
    mesh, positive everywhere for a mesh without ``convex``: a triangle soup has no inside)
    for a mesh.

    Args:
        points: Shape (p, 3).
    """
    points = np.atleast_2d(np.asarray(points, dtype=float))
    rotation, translation = obstacle_frame(obstacle)
    local = (points - translation) @ rotation                   # coordinates in the obstacle's frame
    shape = obstacle.shape
    if shape == "halfspace":
        return local[:, 2].copy()
    if shape == "box":
        return _box_distance(local, 0.5 * obstacle.size)
    if shape == "capsule":
        z = np.clip(local[:, 2], -0.5 * obstacle.length, 0.5 * obstacle.length)
        return np.linalg.norm(local - np.column_stack([0 * z, 0 * z, z]), axis=1) - obstacle.radius
    if shape == "cylinder":
        radial = np.hypot(local[:, 0], local[:, 1]) - obstacle.radius
        axial = np.abs(local[:, 2]) - 0.5 * obstacle.length
        q = np.column_stack([radial, axial])
        return np.linalg.norm(np.maximum(q, 0.0), axis=1) + np.minimum(q.max(axis=1), 0.0)
    return _coal_point_distances(obstacle, points)


def _coal_point_distances(obstacle: "Obstacle", points: np.ndarray) -> np.ndarray:
    """Signed distance of each point from the obstacle through coal (a zero-radius sphere)."""
    geometry, placement = coal_shape(obstacle)
    point = coal.Sphere(0.0)
    request = coal.DistanceRequest()
    request.enable_signed_distance = True
    out = np.empty(points.shape[0])
    for p in range(points.shape[0]):
        result = coal.DistanceResult()
        out[p] = coal.distance(point, coal.Transform3s(np.eye(3), points[p]), geometry, placement, request, result)
    return out


def segment_clearance(obstacle: "Obstacle", a: np.ndarray, ends: np.ndarray) -> np.ndarray:
    """Distance [m] of each segment ``a -> ends[j]`` from the obstacle's surface (coal).

    Args:
        a: Common start, shape (3,).
        ends: Ends, shape (p, 3).
    """
    geometry, placement = coal_shape(obstacle)
    request = coal.DistanceRequest()
    request.enable_signed_distance = True
    out = np.empty(ends.shape[0])
    for j, b in enumerate(np.atleast_2d(ends)):
        segment, frame = _segment_geometry(np.asarray(a, dtype=float), b, 0.0)
        out[j] = coal.distance(segment, frame, geometry, placement, request, coal.DistanceResult())
    return out


def _segment_geometry(a: np.ndarray, b: np.ndarray, radius: float):
    """A capsule of ``radius`` around the segment ``a -> b`` (a sphere when it has no length)."""
    direction = b - a
    length = float(np.linalg.norm(direction))
    if length < 1e-12:
        return coal.Sphere(float(radius)), coal.Transform3s(np.eye(3), a)
    return coal.Capsule(float(radius), length), coal.Transform3s(_rotation_to(direction), 0.5 * (a + b))


# -- drawing -------------------------------------------------------------------------------------

def _ring_surface(radii: np.ndarray, heights: np.ndarray, sides: int = 24) -> np.ndarray:
    """Triangles (f, 3, 3) of the surface of revolution about z through the profile
    ``(radii[k], heights[k])``, in the obstacle's frame."""
    theta = np.linspace(0.0, 2 * np.pi, sides + 1)
    ring = np.stack([np.cos(theta), np.sin(theta)], axis=1)
    grid = np.concatenate([radii[:, None, None] * ring[None], np.broadcast_to(heights[:, None, None],
                                                                              (heights.size, sides + 1, 1))], axis=2)
    a, b, c, d = grid[:-1, :-1], grid[:-1, 1:], grid[1:, 1:], grid[1:, :-1]
    return np.concatenate([np.stack([a, b, c], axis=2), np.stack([a, c, d], axis=2)]).reshape(-1, 3, 3)


def surface_triangles(obstacle: "Obstacle", span: float = HALFSPACE_SPAN) -> np.ndarray:
    """Triangles (f, 3, 3) [m] of an exact-shape obstacle's surface in the world, for
    drawing: a half-space is the square of half-width ``span`` of its plane around
    ``center``, a mesh its own triangles (also with ``convex``: the hull is close)."""
    rotation, translation = obstacle_frame(obstacle)
    shape = obstacle.shape
    if shape == "box":
        corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * 0.5 * obstacle.size
        faces = [(0, 1, 3), (0, 3, 2), (4, 6, 7), (4, 7, 5), (0, 4, 5), (0, 5, 1),
                 (2, 3, 7), (2, 7, 6), (0, 2, 6), (0, 6, 4), (1, 5, 7), (1, 7, 3)]
        local = corners[np.array(faces)]
    elif shape == "halfspace":
        square = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]]) * span
        local = square[np.array([(0, 1, 2), (0, 2, 3)])]
    elif shape == "mesh":
        mesh = coal.MeshLoader().load(str(Path(obstacle.file).resolve()), np.full(3, float(obstacle.scale)))
        vertices = np.array(mesh.vertices())
        faces = [[mesh.tri_indices(t)[i] for i in range(3)] for t in range(mesh.num_tris)]
        local = vertices[np.array(faces)]
    else:
        r, half = obstacle.radius, 0.5 * obstacle.length
        if shape == "cylinder":
            radii, heights = np.array([0.0, r, r, 0.0]), np.array([-half, -half, half, half])
        else:   # capsule: two hemispheres joined by the cylinder
            angle = np.linspace(-0.5 * np.pi, 0.5 * np.pi, 13)
            radii = r * np.cos(angle)
            heights = r * np.sin(angle) + np.where(angle < 0, -half, half)
        local = _ring_surface(radii, heights)
    return local @ rotation.T + translation


# -- link pairs ----------------------------------------------------------------------------------

class ShapeDistances:
    """Signed distances of every link capsule to the exact-shape obstacles, through coal.

    Args:
        obstacles: ``(scene index, obstacle)`` of each exact-shape obstacle.
        link_radii: Capsule radius of each link [m], shape (n,).

    Not thread-safe (it reuses coal request objects).
    """

    def __init__(self, obstacles: Sequence[tuple[int, "Obstacle"]], link_radii: np.ndarray) -> None:
        self.index = np.array([k for k, _ in obstacles], dtype=np.int64)
        self.shapes = [coal_shape(o) for _, o in obstacles]
        self.radii = np.asarray(link_radii, dtype=float).copy()
        self.request = coal.DistanceRequest()
        self.request.enable_signed_distance = True
        self.request.gjk_tolerance = 1e-11          # fine enough for finite differences (as collision.py)

    def pairs(self, state: "KinematicState") -> ObstaclePairs:
        """Every (link, exact-shape obstacle) pair, link-major; ``obstacle`` is the scene index."""
        points = state.joint_points
        n, k = points.shape[0] - 1, len(self.shapes)
        point, normal, clearance = np.empty((n * k, 3)), np.empty((n * k, 3)), np.empty(n * k)
        for i in range(n):
            link, frame = _segment_geometry(points[i], points[i + 1], self.radii[i])
            for j, (geometry, placement) in enumerate(self.shapes):
                result = coal.DistanceResult()
                p = i * k + j
                clearance[p] = coal.distance(link, frame, geometry, placement, self.request, result)
                if not abs(clearance[p]) < 1e300:         # GJK gave up at this tolerance: coal's default
                    result = coal.DistanceResult()
                    clearance[p] = coal.distance(link, frame, geometry, placement, coal.DistanceRequest(), result)
                point[p] = result.getNearestPoint1()
                normal[p] = -np.asarray(result.normal)   # coal's points from the link to the obstacle
        normal /= np.maximum(np.linalg.norm(normal, axis=1), 1e-300)[:, None]
        link_index = np.repeat(np.arange(n, dtype=np.int64), k)
        return ObstaclePairs(link_index, np.tile(self.index, n), point, normal, clearance)


def split_scene(scene: "Scene") -> tuple["Scene", np.ndarray, list[tuple[int, "Obstacle"]]]:
    """``(the scene of the kernels' obstacles, their scene indices, (index, obstacle) of the
    exact shapes)``."""
    import dataclasses

    kernel = [k for k, o in enumerate(scene.obstacles) if not o.is_exact]
    exact = [(k, o) for k, o in enumerate(scene.obstacles) if o.is_exact]
    classic = dataclasses.replace(scene, obstacles=tuple(scene.obstacles[k] for k in kernel))
    return classic, np.array(kernel, dtype=np.int64), exact


def scene_pairs(classic_pairs: Callable[["KinematicState"], ObstaclePairs], classic_index: np.ndarray,
                exact: ShapeDistances) -> Callable[["KinematicState"], ObstaclePairs]:
    """``state -> ObstaclePairs`` of every obstacle: the kernels' pairs of the classic
    obstacles (``classic_pairs``, whose obstacle ``j`` is scene obstacle
    ``classic_index[j]``) and coal's of the exact shapes, merged link-major in scene order."""
    def pairs(state: "KinematicState") -> ObstaclePairs:
        parts = [exact.pairs(state)]
        if classic_index.size:
            kernel = classic_pairs(state)
            parts.append(ObstaclePairs(kernel.link, classic_index[kernel.obstacle], kernel.point,
                                       kernel.normal, kernel.clearance))
        link = np.concatenate([p.link for p in parts])
        obstacle = np.concatenate([p.obstacle for p in parts])
        order = np.lexsort((obstacle, link))
        return ObstaclePairs(link[order], obstacle[order], np.concatenate([p.point for p in parts])[order],
                             np.concatenate([p.normal for p in parts])[order],
                             np.concatenate([p.clearance for p in parts])[order])
    return pairs
