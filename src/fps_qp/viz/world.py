"""What the viewer draws, as viser scene nodes: the world (obstacles, path, goal, floor) and arms.

Every node has a fixed name, so that a test (or a user's script) finds it in
``server.scene``:

* ``/world/obstacles/<k>`` (and ``/world/obstacles/<k>/influence``, the obstacle grown by
  the influence distance d0): spheres, and the paper's vertical cylinders drawn over the
  height of the scene, ``k`` counting those; ``/world/obstacles/exact<k>``: the surface of the
  scene's obstacle ``k`` of any other shape (box, capsule, finite cylinder, half-space, mesh);
* ``/world/path`` (the planned tip path), ``/world/goal``, ``/world/floor``, ``/world/base``;
* ``/trace`` (the tip's trace), ``/robot/<body>`` (the arm) and ``/ghost/<body>`` (the
  measured arm of a closed loop), through :class:`ArmNodes`.

Planar points are lifted into the plane z = 0 (:func:`fps_qp.plots.drawing.as_points`), so
the planar arm is drawn by the same code as a 3-D one; colours are the static figures'
(:mod:`fps_qp.plots.style`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..plots.drawing import ObstacleShape, as_points, as_vector, check_obstacles
from ..plots.style import CYLINDER_COLOR, PATH_COLOR, SPHERE_COLOR, TIP_COLOR
from .bodies import ArmBodies

__all__ = ["WorldDrawing", "ArmNodes", "rgb", "draw_world", "set_camera", "update_trace"]

GOAL_COLOR = (255, 200, 0)


def rgb(color: str) -> tuple[int, int, int]:
    """A matplotlib colour (``"tab:red"``, ``"0.35"``) as RGB 0-255."""
    from matplotlib.colors import to_rgb

    return tuple(int(round(255 * c)) for c in to_rgb(color))   # type: ignore[return-value]


@dataclass(frozen=True)
class WorldDrawing:
    """The checked inputs of a view, in metres, every point in 3-D (planar ones at z = 0).

    Attributes:
        obstacles: ``(shape, centre, radius)`` per sphere and vertical cylinder.
        exact: ``(index in the scene, triangles (f, 3, 3) [m])`` of every other shape (a box,
            a capsule, a finite cylinder, a half-space, a mesh: :func:`fps_qp.shapes.surface_triangles`).
        influence: d0 [m] (0: no influence shells).
        path: The planned tip path, shape (p, 3), or None.
        goal: The goal, shape (3,), or None.
        base: Where the robot stands, shape (3,).
        lo, hi: Corners of the box the scene fills [m] (arm, path, obstacles, base).
        planar: A planar task: the camera looks from above.
    """

    obstacles: list[ObstacleShape]
    exact: list[tuple[int, np.ndarray]]
    influence: float
    path: np.ndarray | None
    goal: np.ndarray | None
    base: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    planar: bool

    @classmethod
    def of(cls, scene: Any, base: np.ndarray, arm_points: np.ndarray, path: Any = None, goal: Any = None,
           planar: bool = False, reach: float = 0.0) -> WorldDrawing:
        """From a :class:`~fps_qp.scene.Scene`, the base [m], points the arm passes [m] and
        the path and goal (2 or 3 columns)."""
        obstacles, exact = _split(getattr(scene, "obstacles", ()))
        path = as_points("path", path, lift=True) if path is not None and len(path) else None
        goal = as_vector("goal", goal, lift=True) if goal is not None else None
        base = np.asarray(as_vector("base", base, lift=True))
        points = [np.atleast_2d(as_points("arm", arm_points, lift=True)), base[None]]
        points += [p for p in (path, None if goal is None else goal[None]) if p is not None]
        if reach > 0:   # the workspace around the base, as the planar figure frames it
            points.append(base + reach * np.array([[-0.25, -0.45, 0.0], [1.08, 0.85, 0.0]]))
        lo, hi = np.min(np.vstack(points), axis=0), np.max(np.vstack(points), axis=0)
        for _, c, r in obstacles:
            k = c.size
            lo[:k], hi[:k] = np.minimum(lo[:k], c - r), np.maximum(hi[:k], c + r)
        for k, triangles in exact:
            if scene.obstacles[k].shape != "halfspace":     # a plane has no extent to frame
                lo, hi = np.minimum(lo, triangles.min(axis=(0, 1))), np.maximum(hi, triangles.max(axis=(0, 1)))
        return cls(obstacles, exact, float(getattr(scene, "obstacle_influence", 0.0) or 0.0), path, goal, base, lo, hi,
                   planar)

    @property
    def size(self) -> float:
        """The largest side of the scene's box [m] (at least 10 cm)."""
        return max(float((self.hi - self.lo).max()), 0.1)

    @property
    def z_range(self) -> tuple[float, float]:
        """Lowest and highest z a vertical cylinder is drawn over [m]."""
        if self.planar:
            half = 0.04 * self.size
            return -half, half
        return min(0.0, float(self.lo[2])), float(self.hi[2]) + 0.1 * self.size


def _split(obstacles) -> tuple[list[ObstacleShape], list[tuple[int, np.ndarray]]]:
    """The paper's shapes (checked as the figures check them) and the surfaces of the others."""
    classic = [o for o in obstacles if o.shape == "sphere" or (o.shape == "cylinder" and getattr(o, "length", None) is None)]
    exact = []
    for k, obstacle in enumerate(obstacles):
        if not any(obstacle is o for o in classic):
            from ..shapes import surface_triangles

            exact.append((k, np.asarray(surface_triangles(obstacle), dtype=float)))
    return check_obstacles(classic), exact


def draw_world(server, world: WorldDrawing) -> dict[str, Any]:
    """Add the floor, the obstacles (and their influence shells), the path, the goal and the
    base; returns the handles by node name."""
    import trimesh

    scene, size, handles = server.scene, world.size, {}
    centre = (world.lo + world.hi) / 2
    floor_z = 0.0 if world.planar else min(0.0, float(world.lo[2]))
    handles["/world/floor"] = scene.add_grid("/world/floor", width=2 * size, height=2 * size, cell_size=size / 20,
                                             section_size=size / 4, position=(centre[0], centre[1], floor_z - 1e-4))
    z0, z1 = world.z_range
    for k, (shape, c, r) in enumerate(world.obstacles):
        name = f"/world/obstacles/{k}"
        if shape == "sphere":
            handles[name] = scene.add_icosphere(name, radius=r, color=rgb(SPHERE_COLOR), position=tuple(c))
        else:
            mesh = trimesh.creation.cylinder(radius=r, height=z1 - z0, sections=48)
            handles[name] = scene.add_mesh_simple(name, mesh.vertices, mesh.faces, color=rgb(CYLINDER_COLOR),
                                                  position=(c[0], c[1], (z0 + z1) / 2))
        if world.influence > 0:
            grown = (trimesh.creation.icosphere(subdivisions=3, radius=r + world.influence) if shape == "sphere"
                     else trimesh.creation.cylinder(radius=r + world.influence, height=z1 - z0, sections=48))
            handles[f"{name}/influence"] = scene.add_mesh_simple(
                f"{name}/influence", grown.vertices, grown.faces, color=(120, 120, 120), opacity=0.12,
                wireframe=False, side="double", cast_shadow=False, receive_shadow=False)
    for k, triangles in world.exact:
        name = f"/world/obstacles/exact{k}"
        handles[name] = scene.add_mesh_simple(name, triangles.reshape(-1, 3).astype(np.float32),
                                              np.arange(3 * len(triangles)).reshape(-1, 3), color=rgb(SPHERE_COLOR),
                                              opacity=0.6, side="double")
    width = 0.004 * size
    if world.path is not None and len(world.path) > 1:
        handles["/world/path"] = scene.add_line_segments("/world/path", _segments(world.path),
                                                         colors=rgb(PATH_COLOR), thickness=width)
    if world.goal is not None:
        handles["/world/goal"] = scene.add_icosphere("/world/goal", radius=0.012 * size, color=GOAL_COLOR,
                                                     position=tuple(world.goal))
    handles["/world/base"] = scene.add_box("/world/base", color=(40, 40, 40), dimensions=(0.03 * size,) * 3,
                                           position=tuple(world.base - [0, 0, 0.015 * size]))
    return handles


def update_trace(server, points: np.ndarray, size: float, name: str = "/trace") -> Any:
    """(Re)draw the tip's trace [m] (2 or 3 columns), a thin dark line; None for < 2 points."""
    points = as_points("trace", points, lift=True)
    if points is None or len(points) < 2:
        return None
    return server.scene.add_line_segments(name, _segments(points), colors=rgb(TIP_COLOR), thickness=0.0025 * size)


def _segments(points: np.ndarray) -> np.ndarray:
    """Consecutive points as segments, shape (p - 1, 2, 3), float32 (viser's wire type)."""
    return np.stack([points[:-1], points[1:]], axis=1).astype(np.float32)


def set_camera(server, world: WorldDrawing) -> None:
    """Where a new browser's camera starts: from above for a planar arm, from the front
    right (-y, +x, up) for a 3-D one; looking at the middle of the scene."""
    centre = (world.lo + world.hi) / 2
    size = world.size
    offset = np.array([0.0, -0.3, 1.1]) if world.planar else np.array([0.8, -1.2, 0.6])
    # Looked at a little right of the middle: the scene clears the side panel on the right.
    look_at = centre + size * (np.array([0.12, 0.0, 0.0]) if world.planar else np.array([0.08, 0.08, 0.0]))
    server.initial_camera.look_at = tuple(look_at)
    server.initial_camera.position = tuple(look_at + size * offset)
    server.initial_camera.up = (0.0, 0.0, 1.0)


class ArmNodes:
    """An arm as scene nodes ``<prefix>/<body>``, moved by :meth:`show`.

    Args:
        server: The viser server.
        bodies: The arm's shapes.
        prefix: ``/robot``, or ``/ghost`` for the measured arm.
        ghost: Draw every body in one translucent colour (the measured arm beside the
            commanded one).
    """

    def __init__(self, server, bodies: ArmBodies, prefix: str = "/robot", ghost: bool = False) -> None:
        self.bodies, self.prefix = bodies, prefix
        self.handles = []
        scene = server.scene
        for body in bodies.bodies:
            name = f"{prefix}/{body.name}"
            if ghost:
                mesh = body.solid()
                handle = scene.add_mesh_simple(name, mesh.vertices, mesh.faces, color=(60, 160, 255), opacity=0.35,
                                               cast_shadow=False)
            elif body.color is None:
                handle = scene.add_mesh_trimesh(name, body.mesh)
            else:
                handle = scene.add_mesh_simple(name, body.mesh.vertices, body.mesh.faces, color=body.color)
            self.handles.append(handle)

    def show(self, q: np.ndarray, joint_points: np.ndarray | None = None) -> None:
        """Put every body where it is at ``q`` [rad] (``joint_points`` [m]: see :meth:`ArmBodies.poses`)."""
        for handle, (position, wxyz) in zip(self.handles, self.bodies.poses(q, joint_points)):
            handle.position = position
            handle.wxyz = wxyz

    @property
    def names(self) -> list[str]:
        """The scene-node names of the bodies."""
        return [f"{self.prefix}/{body.name}" for body in self.bodies.bodies]
