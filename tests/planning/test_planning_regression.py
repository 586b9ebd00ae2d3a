"""The case studies' planned paths, bit for bit: the IK trajectories of every method depend on
them, and the paper's comparisons on those. The hashes are those of the planar planner before
it became n-dimensional (sha256 of the float64 bytes, this machine kind's libm)."""

from __future__ import annotations

import dataclasses
import hashlib

import numpy as np
import pytest

from fps_qp.planning import PlannerSettings, plan_path
from fps_qp.scene import Obstacle

CASE_STUDY_OBSTACLES = tuple(
    Obstacle(c, 0.012) for c in ((0.26, 0.13), (0.1, 0.16), (0.2, -0.075), (0.08, -0.055), (0.17, 0.085))
)
"""``experiments/case_study_*.yaml``'s obstacles."""


@pytest.mark.parametrize(
    ("reach", "algorithm", "waypoints", "digest"),
    [
        (0.33499999999999985, "astar", 184, "c793b934160d9b0a"),  # case study 1: 20 x 16.75 mm
        (0.33499999999999985, "descent", 167, "51602090806ef8b7"),
        (0.335, "astar", 184, "2bac248d263f4634"),  # case study 2: 5 x 67 mm
        (0.335, "descent", 168, "5395c788d2e54287"),
    ],
)
def test_the_case_study_paths_are_unchanged(reach: float, algorithm: str, waypoints: int, digest: str) -> None:
    settings = dataclasses.replace(PlannerSettings(max_reach=reach), algorithm=algorithm)
    start, goal = np.array([reach, 0.0]), np.array([0.002, 0.14])  # the stretched arm's tip
    path = plan_path(start, goal, CASE_STUDY_OBSTACLES, settings, base=np.zeros(2))
    assert path.shape == (waypoints, 2)
    assert hashlib.sha256(path.tobytes()).hexdigest()[:16] == digest
