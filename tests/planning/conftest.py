"""Scenes and path checks shared by the planning tests."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import pytest

from fps_qp.planning import PlannerSettings
from fps_qp.scene import Obstacle

REACH = 0.335  # the paper's arms: 5 x 67 mm = 20 x 16.75 mm


@dataclass(frozen=True)
class Query:
    start: np.ndarray
    goal: np.ndarray
    obstacles: tuple[Obstacle, ...]
    settings: PlannerSettings


def _u_wall() -> tuple[Obstacle, ...]:
    """A cup of overlapping discs, open toward +x: its back wall at x = 0.12 m, y in
    [0.08, 0.20] m, its arms along y = 0.08 and y = 0.20 m out to x = 0.18 m."""
    back = [Obstacle((0.12, y), 0.012) for y in np.arange(0.08, 0.2001, 0.02)]
    arms = [Obstacle((x, y), 0.012) for x in (0.14, 0.16, 0.18) for y in (0.08, 0.20)]
    return tuple(back + arms)


@pytest.fixture(scope="session")
def u_scene() -> Query:
    """Start in front of the cup's mouth, goal behind its back wall: the greedy descent
    (Alg. 2) walks into the cup and stalls; a complete planner goes around."""
    return Query(
        start=np.array([0.30, 0.14]),
        goal=np.array([0.05, 0.14]),
        obstacles=_u_wall(),
        settings=PlannerSettings(max_reach=REACH),
    )


@pytest.fixture(scope="session")
def reference_scene() -> Query:
    """A stand-in for the case study: stretched 0.335 m arm, goal (0.002, 0.140) m, five
    obstacles of 12 mm between them."""
    centres = [(0.25, 0.06), (0.18, 0.12), (0.12, 0.05), (0.08, 0.16), (0.20, 0.22)]
    return Query(
        start=np.array([REACH, 0.0]),
        goal=np.array([0.002, 0.140]),
        obstacles=tuple(Obstacle(c, 0.012) for c in centres),
        settings=PlannerSettings(max_reach=REACH),
    )


def segment_clearance(path: np.ndarray, obstacles: Sequence[Obstacle]) -> np.ndarray:
    """Smallest distance [m] of each segment of ``path`` to each obstacle surface,
    shape (r - 1, k): the closest point of the segment, not just its ends."""
    a, b = path[:-1, None, :], path[1:, None, :]
    centres = np.array([o.center for o in obstacles]).reshape(1, -1, 2)
    radii = np.array([o.radius for o in obstacles]).reshape(1, -1)
    ab = b - a
    length2 = np.sum(ab * ab, axis=-1)
    t = np.sum((centres - a) * ab, axis=-1) / np.where(length2 > 0, length2, 1.0)
    closest = a + np.clip(t, 0.0, 1.0)[..., None] * ab
    return np.linalg.norm(closest - centres, axis=-1) - radii


@pytest.fixture(scope="session")
def min_segment_clearance() -> Callable[[np.ndarray, Sequence[Obstacle]], float]:
    """``f(path, obstacles)``: the smallest clearance [m] anywhere along the path."""

    def check(path: np.ndarray, obstacles: Sequence[Obstacle]) -> float:
        if not obstacles or path.shape[0] < 2:
            return np.inf
        return float(segment_clearance(path, obstacles).min())

    return check
