"""The arm's shapes and where they are at ``q``: the URDF's visual meshes, or capsules.

:func:`arm_bodies` gives the :class:`ArmBodies` of a :class:`~fps_qp.robot.Robot`:

* a URDF with ``<visual>`` meshes (the Panda, the UR5 of example-robot-data): every visual
  geometry on the chain, placed by Pinocchio's geometry model reduced to the robot's joints
  (the same reduction as the robot's own: :func:`fps_qp.chain.chain_lock`);
* otherwise (the generated planar chains): one capsule per link between consecutive joint
  origins, of the link's collision radius (``robot.link_radii``), or a thin one when the
  links are the paper's segments, and a pedestal from the robot's root to its first joint.

Poses are world positions [m] and quaternions ``(w, x, y, z)`` (viser's order). Nothing
here imports viser; trimesh builds the shapes.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..chain import chain_lock
from ..robot import Robot
from ..task_space import quaternion_of

__all__ = ["Body", "ArmBodies", "arm_bodies", "capsule_bodies", "mesh_bodies", "segment_pose",
           "thin_radius"]

#: The colour of the links drawn as capsules (RGB 0-255).
LINK_COLOR = (235, 140, 40)


@dataclass(frozen=True)
class Body:
    """One rigid shape of the arm.

    Attributes:
        name: Scene-node name (unique within the arm).
        mesh: A ``trimesh.Trimesh`` in the body's frame [m], or a ``trimesh.Scene`` that
            keeps the file's materials (a ``.dae``).
        color: RGB 0-255 for a mesh without materials; None when ``mesh`` carries its own.
    """

    name: str
    mesh: Any
    color: tuple[int, int, int] | None

    def solid(self) -> Any:
        """The shape as one ``trimesh.Trimesh`` (a scene's parts joined): what a ghost draws."""
        import trimesh

        if isinstance(self.mesh, trimesh.Scene):
            return self.mesh.to_geometry()
        return self.mesh


class ArmBodies:
    """The shapes of an arm and their world poses at a configuration.

    Attributes:
        kind: ``"meshes"`` (the URDF's visuals) or ``"capsules"``.
        bodies: The shapes, in the order :meth:`poses` returns.
    """

    kind = "capsules"

    def __init__(self, robot: Robot, bodies: list[Body]) -> None:
        self.robot = robot
        self.bodies = bodies

    def poses(self, q: np.ndarray, joint_points: np.ndarray | None = None) -> list[tuple[np.ndarray, np.ndarray]]:
        """``(position [m], wxyz)`` of every body at joint angles ``q`` [rad].

        Args:
            q: The configuration [rad].
            joint_points: The arm's joint points at ``q`` [m] when the caller has them
                (``KinematicState.joint_points``): capsules are placed from them, without a
                kinematics pass on the robot (whose Pinocchio data the Controller owns).
        """
        raise NotImplementedError


class _CapsuleBodies(ArmBodies):
    """Capsules between consecutive joint origins (and the pedestal), posed from the joint points."""

    kind = "capsules"

    def __init__(self, robot: Robot, bodies: list[Body], segments: list[tuple[int, int]], root: np.ndarray) -> None:
        super().__init__(robot, bodies)
        self.segments = segments      # (from, to) point indices; -1 is the root
        self.root = root

    def poses(self, q: np.ndarray, joint_points: np.ndarray | None = None) -> list[tuple[np.ndarray, np.ndarray]]:
        """Each capsule's midpoint and the turn of +z onto its axis."""
        points = joint_points if joint_points is not None else self.robot.state(np.asarray(q, dtype=float)).joint_points
        at = lambda k: self.root if k < 0 else points[k]   # noqa: E731
        return [segment_pose(at(a), at(b)) for a, b in self.segments]


class _MeshBodies(ArmBodies):
    """The URDF's visual geometry, posed by Pinocchio (``updateGeometryPlacements``)."""

    kind = "meshes"

    def __init__(self, robot: Robot, bodies: list[Body], model, geometry) -> None:
        super().__init__(robot, bodies)
        import pinocchio as pin

        self._pin = pin
        self.model, self.geometry = model, geometry
        self.data, self.geometry_data = model.createData(), pin.GeometryData(geometry)

    def poses(self, q: np.ndarray, joint_points: np.ndarray | None = None) -> list[tuple[np.ndarray, np.ndarray]]:
        """Each visual geometry's world placement (``oMg``); ``joint_points`` is not needed."""
        pin = self._pin     # its own model data: safe beside the Controller's
        pin.forwardKinematics(self.model, self.data, self.robot.pinocchio_q(np.asarray(q, dtype=float)))
        pin.updateGeometryPlacements(self.model, self.data, self.geometry, self.geometry_data)
        out = []
        for placement in self.geometry_data.oMg:
            xyzw = quaternion_of(placement.rotation)
            out.append((np.array(placement.translation), np.array([xyzw[3], *xyzw[:3]])))
        return out


def thin_radius(robot: Robot) -> float:
    """Radius [m] a link of no collision radius (the paper's segment) is drawn with: 1 % of the reach."""
    return max(0.01 * robot.reach, 1e-3)


def segment_pose(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(midpoint, wxyz)`` that takes a z-aligned shape centred at 0 onto the segment ``a``-``b``."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    axis = b - a
    length = float(np.linalg.norm(axis))
    return (a + b) / 2, _z_to(axis / length if length > 0 else np.array([0.0, 0.0, 1.0]))


def _z_to(direction: np.ndarray) -> np.ndarray:
    """Unit quaternion ``(w, x, y, z)`` turning +z onto the unit vector ``direction``."""
    z = np.array([0.0, 0.0, 1.0])
    w = 1.0 + float(z @ direction)
    if w < 1e-12:                      # pointing down: half a turn about x
        return np.array([0.0, 1.0, 0.0, 0.0])
    quat = np.array([w, *np.cross(z, direction)])
    return quat / np.linalg.norm(quat)


def capsule_bodies(robot: Robot, root: np.ndarray, q: np.ndarray) -> ArmBodies:
    """One capsule per link of non-zero length, of the link's radius (or :func:`thin_radius`),
    and a pedestal from ``root`` [m] to the first joint when they differ."""
    import trimesh

    points = robot.state(np.asarray(q, dtype=float)).joint_points
    radii = np.where(robot.link_radii > 0, robot.link_radii, thin_radius(robot))
    segments = [(-1, 0)] if np.linalg.norm(points[0] - root) > 1e-6 else []
    segments += [(int(k), int(k) + 1) for k in robot.solid_links]
    bodies = []
    for a, b in segments:
        start = root if a < 0 else points[a]
        length = float(np.linalg.norm(points[b] - start))
        radius = float(radii[max(a, 0)] if a >= 0 else 0.6 * radii.max())
        mesh = trimesh.creation.capsule(height=length, radius=radius, count=[16, 16])
        name = "pedestal" if a < 0 else f"link{b}"
        bodies.append(Body(name, mesh, (110, 110, 110) if a < 0 else LINK_COLOR))
    return _CapsuleBodies(robot, bodies, segments, np.asarray(root, dtype=float))


def mesh_bodies(robot: Robot) -> ArmBodies | None:
    """The visual meshes of ``robot``'s URDF on its chain, or None when it has none that load.

    Mesh paths (``package://``) resolve against example-robot-data's folder and the URDF's
    own ancestors, as the collision geometry's do (:func:`fps_qp.collision.load_collision_model`).
    """
    path = robot.urdf_path
    if path is None:
        return None
    import pinocchio as pin

    from ..collision import erd_package_dir

    dirs = [str(d) for d in [erd_package_dir(), *Path(path).resolve().parents][:5] if d is not None]
    full = pin.buildModelFromUrdf(str(path))
    try:
        geometry = pin.buildGeomFromUrdf(full, str(path), pin.GeometryType.VISUAL, package_dirs=dirs)
    except (RuntimeError, ValueError, OSError):
        return None
    if geometry.ngeoms == 0 or any(not obj.meshPath for obj in geometry.geometryObjects):
        return None
    lock, q_ref = chain_lock(full, robot.end_effector, robot.locked_q)
    model = full
    if lock:
        model, geometry = pin.buildReducedModel(full, geometry, lock, q_ref)
    bodies = [_load_mesh(obj) for obj in geometry.geometryObjects]
    if any(body is None for body in bodies):
        return None
    return _MeshBodies(robot, bodies, model, geometry)


def _load_mesh(obj) -> Body | None:
    """One visual geometry as a :class:`Body` (a ``.dae`` keeps its materials), or None."""
    import trimesh

    try:
        loaded = trimesh.load_scene(obj.meshPath)
    except (ValueError, OSError, KeyError, ImportError):
        return None
    loaded.apply_scale(np.asarray(obj.meshScale, dtype=float))
    if Path(obj.meshPath).suffix.lower() == ".dae":
        return Body(obj.name, loaded, None)
    color = tuple(int(round(255 * c)) for c in np.asarray(obj.meshColor)[:3])
    return Body(obj.name, loaded.to_geometry(), color)


def arm_bodies(robot: Robot, root: np.ndarray, q: np.ndarray, *, meshes: bool = True) -> ArmBodies:
    """The URDF's visual meshes when it has them (and ``meshes``), else capsules.

    Args:
        robot: The arm.
        root: Where its base stands [m] (:func:`fps_qp.plots.run_figures.robot_root`).
        q: A configuration [rad] (capsule lengths are read there; links are rigid).
        meshes: Try the URDF's meshes first.
    """
    found = mesh_bodies(robot) if meshes else None
    return found if found is not None else capsule_bodies(robot, root, q)
