"""The task-space scene: goal, obstacles and the obstacle influence distance.

The paper's two obstacle shapes, measured by the compiled kernels of :mod:`fps_qp.geometry`:

* ``cylinder``: the paper's model (Sec. 3.3), a vertical cylinder of infinite height whose
  axis passes through ``center = (x, y)``; in the plane it is a disc. Distances to it are
  measured in the x-y plane.
* ``sphere``: a ball around ``center = (x, y, z)``, for 3-D tasks.

and the shapes of a real cell, for 3-D tasks, measured exactly through coal
(:mod:`fps_qp.shapes`):

* ``box``: ``size`` (full extents along its own axes) around ``center``, turned by
  ``orientation`` (a quaternion ``x, y, z, w``; default none);
* ``capsule``: the points within ``radius`` of the segment of ``length`` through ``center``
  along ``axis`` (default z);
* ``cylinder`` with a ``length``: a finite cylinder of ``radius`` around ``center``, its
  axis along ``axis`` (default z);
* ``halfspace``: everything on the far side of the plane through ``center`` whose
  ``normal`` points into free space (a floor: ``normal = (0, 0, 1)``);
* ``mesh``: the triangles of ``file`` (any format coal's loader reads: STL, OBJ, DAE...),
  scaled by ``scale``, placed at ``center`` and turned by ``orientation``; with ``convex``,
  its convex hull (which, unlike the mesh, has an inside).

All lengths in metres.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["Obstacle", "Scene", "SHAPES"]

SHAPES = ("cylinder", "sphere", "box", "capsule", "halfspace", "mesh")
"""Valid values of :attr:`Obstacle.shape`."""


def _vector(value, size: int, what: str) -> np.ndarray | None:
    if value is None:
        return None
    vector = np.asarray(value, dtype=float).reshape(-1)
    if vector.size != size or not np.all(np.isfinite(vector)):
        raise ValueError(f"{what} needs {size} finite values, got {vector.tolist()}")
    return vector


@dataclass(frozen=True)
class Obstacle:
    """An obstacle of one of :data:`SHAPES` (see the module doc).

    Attributes:
        center: Vertical cylinder: the axis ``(x, y)`` [m], shape (2,); every other shape
            ``(x, y, z)``, shape (3,) (a half-space: a point of its plane).
        radius: Radius of a sphere, cylinder or capsule [m], > 0 (unused by the others).
        shape: One of :data:`SHAPES`.
        size: Box: full extents along its axes [m], shape (3,).
        orientation: Box, mesh: quaternion ``(x, y, z, w)`` of its axes in the world.
        length: Capsule, finite cylinder: length of the axis [m].
        axis: Capsule, finite cylinder: direction of the axis (default z), shape (3,).
        normal: Half-space: the plane's normal, pointing into free space, shape (3,).
        file: Mesh: the file (an absolute path, or relative to the working directory).
        scale: Mesh: factor applied to its coordinates.
        convex: Mesh: use its convex hull.
    """

    center: np.ndarray
    radius: float
    shape: str = "cylinder"
    size: np.ndarray | None = None
    orientation: np.ndarray | None = None
    length: float | None = None
    axis: np.ndarray | None = None
    normal: np.ndarray | None = None
    file: str | None = None
    scale: float = 1.0
    convex: bool = False

    def __post_init__(self) -> None:
        center = np.asarray(self.center, dtype=float).reshape(-1)
        object.__setattr__(self, "center", center)
        if self.shape not in SHAPES:
            raise ValueError(f"obstacle shape must be one of {', '.join(SHAPES)}, got {self.shape!r}")
        if self.shape == "cylinder" and self.length is None:
            if center.size != 2:
                raise ValueError(f"a vertical cylinder's centre needs 2 values (x, y of its axis), got {center.size}")
            return
        if center.size != 3:
            raise ValueError(f"a {self.shape}'s centre needs 3 values (x, y, z), got {center.size}")
        for name, size in (("size", 3), ("orientation", 4), ("axis", 3), ("normal", 3)):
            object.__setattr__(self, name, _vector(getattr(self, name), size, f"a {self.shape}'s {name}"))
        from .shapes import check_obstacle

        check_obstacle(self)

    @property
    def is_sphere(self) -> bool:
        return self.shape == "sphere"

    @property
    def is_exact(self) -> bool:
        """Measured through coal (:mod:`fps_qp.shapes`), not by the compiled kernels: every
        shape but the sphere and the paper's vertical cylinder."""
        return self.shape not in ("sphere", "cylinder") or self.length is not None

    def clearance(self, points: np.ndarray) -> np.ndarray:
        """Distance of points from this obstacle's surface [m] (negative inside).

        Args:
            points: Shape (p, 2) or (p, 3); a vertical cylinder reads only x and y.
        """
        points = np.atleast_2d(np.asarray(points, dtype=float))
        if self.is_exact:
            from .shapes import signed_distance

            return signed_distance(self, points)
        d = self.center.size
        return np.linalg.norm(points[:, :d] - self.center[None, :], axis=1) - self.radius


@dataclass(frozen=True)
class Scene:
    """Goal and obstacles of one run.

    Attributes:
        goal: End-effector goal position [m], shape (2,) for a planar task, (3,) in 3-D.
        obstacles: The obstacles.
        obstacle_influence: ``d0`` [m] of the obstacle-avoidance task, measured from the
            obstacle surface: a (link, obstacle) pair is active when its clearance is below it.
        goal_orientation: Goal orientation as a quaternion ``(x, y, z, w)`` for a pose
            task, or None (keep the start orientation).
    """

    goal: np.ndarray
    obstacles: tuple[Obstacle, ...] = field(default_factory=tuple)
    obstacle_influence: float = 0.02
    goal_orientation: np.ndarray | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "goal", np.asarray(self.goal, dtype=float).reshape(-1))
        object.__setattr__(self, "obstacles", tuple(self.obstacles))
        if self.goal_orientation is not None:
            quat = np.asarray(self.goal_orientation, dtype=float).reshape(4)
            object.__setattr__(self, "goal_orientation", quat / np.linalg.norm(quat))

    @property
    def centers(self) -> np.ndarray:
        """Obstacle centres [m], shape (k, 2) when every obstacle is a cylinder, else (k, 3)
        (a cylinder's z is 0 there; it is not used).

        Raises:
            ValueError: The scene holds a shape the compiled kernels do not measure (a box...):
                its pairs come from :func:`fps_qp.shapes.scene_pairs`, as
                :func:`fps_qp.build.build_obstacle_pairs` builds them.
        """
        if any(o.is_exact for o in self.obstacles):
            raise ValueError("the compiled link-obstacle kernels measure spheres and vertical cylinders only; "
                             "measure this scene with fps_qp.shapes.scene_pairs (as Controller.from_config does)")
        if not self.obstacles:
            return np.zeros((0, self.goal.size))
        width = max(o.center.size for o in self.obstacles)
        out = np.zeros((len(self.obstacles), width))
        for i, o in enumerate(self.obstacles):
            out[i, :o.center.size] = o.center
        return out

    @property
    def radii(self) -> np.ndarray:
        """Obstacle radii [m], shape (k,)."""
        return np.array([o.radius for o in self.obstacles], dtype=float)

    @property
    def spheres(self) -> np.ndarray:
        """True for each obstacle that is a sphere, shape (k,)."""
        return np.array([o.is_sphere for o in self.obstacles], dtype=bool)

    @property
    def planar(self) -> bool:
        """Every obstacle is a vertical cylinder (the paper's scenes)."""
        return not any(o.is_sphere or o.is_exact for o in self.obstacles)

    def point_clearance(self, points: np.ndarray) -> np.ndarray:
        """Clearance of points from every obstacle surface [m].

        Args:
            points: Shape (p, 2) or (p, 3).

        Returns:
            Shape (p, k): distance to each obstacle (its axis or its centre) minus its radius.
        """
        points = np.atleast_2d(points)
        if not self.obstacles:
            return np.zeros((points.shape[0], 0))
        return np.column_stack([o.clearance(points) for o in self.obstacles])
