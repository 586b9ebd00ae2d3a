"""The task-space scene: goal, obstacles and the obstacle influence distance.

Two obstacle shapes:

* ``cylinder``: the paper's model (Sec. 3.3), a vertical cylinder of infinite height whose
  axis passes through ``center = (x, y)``; in the plane it is a disc. Distances to it are
  measured in the x-y plane.
* ``sphere``: a ball around ``center = (x, y, z)``, for 3-D tasks.

All lengths in metres.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["Obstacle", "Scene", "SHAPES"]

SHAPES = ("cylinder", "sphere")
"""Valid values of :attr:`Obstacle.shape`."""


@dataclass(frozen=True)
class Obstacle:
    """A vertical cylinder or a sphere.

    Attributes:
        center: Cylinder: the axis ``(x, y)`` [m], shape (2,); sphere: ``(x, y, z)``,
            shape (3,).
        radius: Radius [m], > 0.
        shape: ``"cylinder"`` or ``"sphere"``.
    """

    center: np.ndarray
    radius: float
    shape: str = "cylinder"

    def __post_init__(self) -> None:
        center = np.asarray(self.center, dtype=float).reshape(-1)
        object.__setattr__(self, "center", center)
        if self.shape not in SHAPES:
            raise ValueError(f"obstacle shape must be one of {', '.join(SHAPES)}, got {self.shape!r}")
        if self.shape == "sphere" and center.size != 3:
            raise ValueError(f"a sphere's centre needs 3 values (x, y, z), got {center.size}")
        if self.shape == "cylinder" and center.size != 2:
            raise ValueError(f"a vertical cylinder's centre needs 2 values (x, y of its axis), got {center.size}")

    @property
    def is_sphere(self) -> bool:
        return self.shape == "sphere"

    def clearance(self, points: np.ndarray) -> np.ndarray:
        """Distance of points from this obstacle's surface [m] (negative inside).

        Args:
            points: Shape (p, 2) or (p, 3); a cylinder reads only x and y.
        """
        points = np.atleast_2d(np.asarray(points, dtype=float))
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
        (a cylinder's z is 0 there; it is not used)."""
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
        return not any(o.is_sphere for o in self.obstacles)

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
