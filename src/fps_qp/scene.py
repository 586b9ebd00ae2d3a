"""The task-space scene: goal, circular obstacles and the obstacle influence distance.

In the plane an obstacle is a disc; seen in 3-D it is the paper's vertical cylinder
(Sec. 3.3). All lengths in metres.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["Obstacle", "Scene"]


@dataclass(frozen=True)
class Obstacle:
    """A circular obstacle.

    Attributes:
        center: Centre [m], shape (2,).
        radius: Radius [m], > 0.
    """

    center: np.ndarray
    radius: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", np.asarray(self.center, dtype=float).reshape(-1))


@dataclass(frozen=True)
class Scene:
    """Goal and obstacles of one run.

    Attributes:
        goal: End-effector goal [m], shape (2,).
        obstacles: The obstacles.
        obstacle_influence: ``d0`` [m] of the obstacle-avoidance task, measured from the
            obstacle surface: a (link, obstacle) pair is active when its clearance is below it.
    """

    goal: np.ndarray
    obstacles: tuple[Obstacle, ...] = field(default_factory=tuple)
    obstacle_influence: float = 0.02

    def __post_init__(self) -> None:
        object.__setattr__(self, "goal", np.asarray(self.goal, dtype=float).reshape(-1))
        object.__setattr__(self, "obstacles", tuple(self.obstacles))

    @property
    def centers(self) -> np.ndarray:
        """Obstacle centres [m], shape (k, 2)."""
        if not self.obstacles:
            return np.zeros((0, self.goal.size))
        return np.array([o.center for o in self.obstacles])

    @property
    def radii(self) -> np.ndarray:
        """Obstacle radii [m], shape (k,)."""
        return np.array([o.radius for o in self.obstacles], dtype=float)

    def point_clearance(self, points: np.ndarray) -> np.ndarray:
        """Clearance of points from every obstacle surface [m].

        Args:
            points: Shape (p, 2).

        Returns:
            Shape (p, k): distance to each obstacle's centre minus its radius.
        """
        points = np.atleast_2d(points)
        if not self.obstacles:
            return np.zeros((points.shape[0], 0))
        d = np.linalg.norm(points[:, None, :] - self.centers[None, :, :], axis=2)
        return d - self.radii[None, :]
