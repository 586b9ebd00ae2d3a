"""What makes a configuration a failure: a link inside an obstacle, two links crossing.

The controller checks every new configuration with :func:`configuration_faults`; the run
checks the start with it too (``start_in_collision``).
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np

from .geometry import ObstaclePairs, first_chain_self_collision, link_obstacle_pairs
from .robot import KinematicState, Robot
from .scene import Scene

__all__ = ["CapsulePairs", "capsule_pairs", "checks_self_collision", "configuration_faults"]


class CapsulePairs:
    """``state -> ObstaclePairs`` of the robot's links (capsules of ``robot.link_radii``, or
    the bare segments when every radius is 0) against the scene's obstacles.

    A class rather than a closure so that the controller can recognise it and compute the
    pairs in the kernel of its kinematic state (:mod:`fps_qp.fast_tick`), from ``scene`` and
    ``radii`` (None: segments), the same values as :meth:`__call__`.
    """

    __slots__ = ("scene", "radii")

    def __init__(self, robot: Robot, scene: Scene) -> None:
        self.radii = robot.link_radii if robot.link_radii.any() else None
        self.scene = scene

    def __call__(self, state: KinematicState) -> ObstaclePairs:
        # an empty scene answers at once (its obstacles are read every call: they may be replaced)
        return link_obstacle_pairs(state, self.scene, self.radii) if self.scene.obstacles else _NO_PAIRS


_NO_PAIRS = ObstaclePairs.empty()


def capsule_pairs(robot: Robot, scene: Scene) -> Callable[[KinematicState], ObstaclePairs]:
    """``state -> ObstaclePairs`` of the robot's links against the scene's obstacles
    (:class:`CapsulePairs`)."""
    return CapsulePairs(robot, scene)


def _obstacle_fault(pairs: ObstaclePairs) -> tuple[str, str] | None:
    """``("collision", reason)`` for the deepest link inside an obstacle, else None."""
    if not len(pairs):
        return None
    worst = int(pairs.clearance.argmin())
    if pairs.clearance[worst] >= 0:
        return None
    k = int(pairs.obstacle[worst])
    return ("collision", f"link {pairs.link[worst] + 1} penetrates obstacle {k + 1} (scene.obstacles[{k}]) "
                         f"by {-pairs.clearance[worst] * 1e6:.1f} um")


def checks_self_collision(robot: Robot) -> bool:
    """Whether :func:`configuration_faults` looks for crossing links on this arm: three
    solid links or more (two, or two joints, never cross)."""
    return robot.n >= 3 and robot.solid_link_ends[0].size >= 3


def configuration_faults(robot: Robot, state: KinematicState, pairs: ObstaclePairs,
                         check_self: bool = True, min_clearance: float | None = math.nan,
                         self_hit: tuple[int, int] | None = None) -> tuple[str, str] | None:
    """``(reason_code, reason)`` if the configuration collides, else None.

    Self-collision: two non-adjacent links whose segments touch. Zero-length links (joints
    that share an origin, as a Panda's 1-2 and 5-6) are merged away first, so that links
    meeting at one joint count as adjacent.

    Args:
        min_clearance: The pairs' smallest clearance [m] when the caller has it (None: no
            pairs; NaN, the default: not known), so that a clear configuration is not
            searched again.
        self_hit: :func:`~fps_qp.geometry.first_chain_self_collision`'s answer on the solid
            links when the caller has it, ``(-1, -1)`` for none; None: not known.
    """
    if min_clearance is not None and not min_clearance >= 0:
        fault = _obstacle_fault(pairs)
        if fault is not None:
            return fault
    if check_self and checks_self_collision(robot):
        if self_hit is None:
            starts, ends = robot.solid_link_ends
            hit = first_chain_self_collision(state.joint_points, starts, ends)
        else:
            hit = None if self_hit[0] < 0 else self_hit
        if hit is not None:
            solid = robot.solid_links
            return ("self_collision", f"links {int(solid[hit[0]]) + 1} and {int(solid[hit[1]]) + 1} cross")
    return None
