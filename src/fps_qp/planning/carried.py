"""Pose paths the whole hand can follow: the volume the end-effector carries, checked along
a planned path, and the path planned again with more room where it does not fit.

The grid planner plans for the tip (a point). With a pose task the orientation along the
path is prescribed (turned in proportion to the arc length, :func:`~fps_qp.task_space.slerp_path`),
so the hand's placement at every waypoint is known before the loop: the bodies rigid with
the end-effector frame (:class:`CarriedVolume`: the last link's capsule, or the URDF's
collision geometry on the last joint) are placed at each pose and measured against the
obstacles through coal. Where they come closer than a margin, :func:`plan_pose_path` plans
again with the planner's clearance grown by the shortfall (the tip kept farther from
everything), a few times at most. All lengths in metres.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import TYPE_CHECKING, Sequence

import numpy as np
import pinocchio as pin

from fps_qp.planning.budget import Deadline
from fps_qp.planning.planner import plan_path
from fps_qp.planning.settings import PlannerSettings
from fps_qp.scene import Obstacle

if TYPE_CHECKING:
    from fps_qp.robot import Robot

try:  # coal is what Pinocchio's geometry module wraps
    import coal
except ImportError:  # pragma: no cover - Pinocchio built against the old name
    import hppfcl as coal  # type: ignore[no-redef]

__all__ = ["CARRIED_MARGIN", "REPLANS", "CarriedVolume", "carried_clearance", "plan_pose_path"]

#: Least distance [m] the carried volume keeps from every obstacle along a pose path.
CARRIED_MARGIN = 0.02
#: Plans after the first, each with the clearance grown by the last one's shortfall.
REPLANS = 4


@dataclass(frozen=True)
class CarriedVolume:
    """The bodies rigid with the end-effector frame, placed in that frame.

    Attributes:
        shapes: coal geometries.
        placements: Placement of each in the end-effector frame (``pin.SE3``).
    """

    shapes: tuple
    placements: tuple

    @classmethod
    def for_robot(cls, robot: "Robot", collision: str = "capsules") -> "CarriedVolume":
        """What the IK's own model gives the hand: the last capsule (``robot.collision:
        capsules``) or the URDF's collision geometry on the last joint (``urdf``)."""
        if collision == "capsules":
            return cls.last_capsule(robot)
        from fps_qp.collision import load_collision_model
        from fps_qp.chain import chain_lock

        full = pin.buildModelFromUrdf(str(robot.urdf_path))
        lock, q_ref = chain_lock(full, robot.end_effector, robot.locked_q)
        return cls.from_geometry(robot, load_collision_model(robot.urdf_path, full, lock, q_ref)[1])

    @classmethod
    def last_capsule(cls, robot: "Robot") -> "CarriedVolume":
        """The last link's capsule (joint n's origin to the end-effector, ``link_radii[-1]``),
        the volume the capsule model gives the hand; empty for a zero-length last link."""
        state = robot.state(np.clip(np.zeros(robot.n), robot.lower, robot.upper))
        rotation = state.tip_rotation
        start = rotation.T @ (state.joint_points[-2] - state.tip)          # in the end-effector frame
        length = float(np.linalg.norm(start))
        if length < 1e-9:
            return cls((), ())
        axis = start / length
        turn = pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), axis).toRotationMatrix()
        shape = coal.Capsule(float(robot.link_radii[-1]), length)
        return cls((shape,), (pin.SE3(turn, 0.5 * start),))

    @classmethod
    def from_geometry(cls, robot: "Robot", geometry_model: pin.GeometryModel) -> "CarriedVolume":
        """The collision geometry on the last joint (the hand, the fingers), from a geometry
        model of the robot's joints (:func:`fps_qp.collision.load_collision_model`)."""
        data = robot.model.createData()
        q = robot.pinocchio_q(np.clip(np.zeros(robot.n), robot.lower, robot.upper))
        pin.framesForwardKinematics(robot.model, data, q)
        joint = robot.model.njoints - 1
        tip_to_joint = data.oMf[robot.frame_id].inverse() * data.oMi[joint]
        shapes, placements = [], []
        for obj in geometry_model.geometryObjects:
            if obj.parentJoint == joint:
                shapes.append(obj.geometry)
                placements.append(tip_to_joint * obj.placement)
        return cls(tuple(shapes), tuple(placements))


def _obstacle_geometry(obstacle: Obstacle):
    from fps_qp.collision import _obstacle_shape, CYLINDER_HEIGHT

    shape, placement = _obstacle_shape(obstacle, CYLINDER_HEIGHT)
    return shape, coal.Transform3s(placement.rotation, placement.translation)


def carried_clearance(carried: CarriedVolume, obstacles: Sequence[Obstacle], poses: np.ndarray) -> np.ndarray:
    """Least distance [m] from the carried volume to any obstacle at each pose (negative
    inside), ``+inf`` without obstacles or carried bodies.

    Args:
        poses: Waypoints ``(x, y, z, qx, qy, qz, qw)``, shape (r, 7).
    """
    poses = np.atleast_2d(np.asarray(poses, dtype=float))
    out = np.full(poses.shape[0], np.inf)
    if not carried.shapes or not obstacles:
        return out
    targets = [_obstacle_geometry(o) for o in obstacles]
    request = coal.DistanceRequest()
    request.enable_signed_distance = True
    for r, pose in enumerate(poses):
        x, y, z, w = pose[3:] / np.linalg.norm(pose[3:])
        tip = pin.SE3(pin.Quaternion(w, x, y, z).toRotationMatrix(), pose[:3])
        for shape, placement in zip(carried.shapes, carried.placements):
            world = tip * placement
            frame = coal.Transform3s(world.rotation, world.translation)
            for target, where in targets:
                d = coal.distance(shape, frame, target, where, request, coal.DistanceResult())
                out[r] = min(out[r], d)
    return out


def plan_pose_path(start: np.ndarray, goal: np.ndarray, obstacles: Sequence[Obstacle], settings: PlannerSettings,
                   carried: CarriedVolume, base: np.ndarray | None = None, deadline: Deadline | None = None,
                   margin: float = CARRIED_MARGIN, replans: int = REPLANS) -> np.ndarray:
    """A pose path whose carried volume keeps ``margin`` from every obstacle where it can.

    Plans the tip's path (:func:`~fps_qp.planning.plan_path`), turns the orientation along it
    (:func:`~fps_qp.task_space.slerp_path`), and measures the carried volume at every
    waypoint but the two ends (the start is where the arm is, the goal is given). While it
    comes closer than ``margin``, plans again with ``settings.clearance`` grown by the
    shortfall plus one cell, at most ``replans`` times; a plan that finds no path then ends
    the search, and the best path so far is returned.

    Args:
        start, goal: Poses ``(x, y, z, qx, qy, qz, qw)`` [m], shape (7,).
        carried: What the end-effector carries (:class:`CarriedVolume`).
        margin: Least distance [m] the carried volume should keep.

    Returns:
        The pose waypoints, shape (r, 7).

    Raises:
        NoPathFound, PlannerStalled, PlanningTimeout: From the first plan, as ``plan_path``.
    """
    from fps_qp.errors import PlanningError
    from fps_qp.planning.budget import PlanningTimeout
    from fps_qp.task_space import slerp_path

    start, goal = np.asarray(start, dtype=float), np.asarray(goal, dtype=float)
    best, best_clearance = None, -np.inf
    clearance = settings.clearance
    for attempt in range(replans + 1):
        try:
            positions = plan_path(start[:3], goal[:3], obstacles, dataclasses.replace(settings, clearance=clearance),
                                  base, deadline=deadline)
        except (PlanningError, PlanningTimeout):
            if best is None:
                raise
            break
        poses = slerp_path(positions, start[3:], goal[3:])
        inner = carried_clearance(carried, obstacles, poses[1:-1])
        worst = float(inner.min()) if inner.size else np.inf
        if worst > best_clearance:
            best, best_clearance = poses, worst
        if worst >= margin:
            break
        clearance += (margin - worst) + settings.resolution
    return best
