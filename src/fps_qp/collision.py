"""Exact link-obstacle distances: the URDF's collision geometry against the obstacles.

The default obstacle task (:mod:`fps_qp.geometry`) sees each link as the segment between
consecutive joint origins. This module measures instead the distance between the URDF's
``<collision>`` shapes (meshes or primitives) and the obstacles with Pinocchio's geometry
model and coal (the library formerly called hpp-fcl), and returns the same
:class:`~fps_qp.geometry.ObstaclePairs` contract, so that ``pairs.rows(state)`` gives the
obstacle rows of the IK (the same :func:`~fps_qp.geometry.rows_kernel` as for capsules):

* ``link`` = the geometry's ``parentJoint - 1`` in the reduced model (link ``i`` is moved
  by joints ``0..i``, :attr:`~fps_qp.robot.KinematicState.support`);
* ``point`` = coal's witness point on the robot geometry (world frame);
* ``normal`` = unit vector from the obstacle's witness point to the robot's, the direction
  in which the clearance grows; the obstacles do not move, so
  ``d(clearance)/dt = normal . v(point) = -rows @ qdot``;
* ``clearance`` = coal's signed distance.

What coal (3.0) returns in penetration (``DistanceRequest.enable_signed_distance``, on by
default): for two convex shapes (primitives, and each triangle of a mesh) the distance is
*negative*, minus the penetration depth found by EPA, the witness points are the deepest
points (``p_obstacle = p_robot + distance * n_coal``), and ``n_coal`` (``DistanceResult.normal``)
still points from the first object (the robot) to the second; we return ``-n_coal``, which is
the direction that separates them in both regimes. A mesh, however, is a triangle soup with
no inside: an obstacle that crosses the mesh surface gets a negative distance (the deepest
penetration of one triangle), but one lying entirely *inside* a closed mesh without touching
a triangle gets the positive distance to the nearest triangle (a 2 mm sphere at the centre
of a Panda link mesh reports about +5 cm). Primitives (``sphere``, ``cylinder``, ``box``,
``capsule`` in the URDF) and meshes loaded with ``convex_hulls=True`` (coal ``Convex``) do
not have that blind spot.

A vertical cylinder obstacle (:class:`~fps_qp.scene.Obstacle`, infinite height) becomes a
``coal.Cylinder`` of height :data:`CYLINDER_HEIGHT` (20 m) centred at z = 0: coal has no
infinite cylinder, and a finite one whose caps lie 10 m above and below the base gives the
same distance as the infinite one for any robot geometry within |z| < 10 m minus the
cylinder radius (every arm fps-qp controls), while staying a convex primitive for which
coal has exact support functions.
"""

from __future__ import annotations

from pathlib import Path
from typing import Iterable, Sequence

import numpy as np
import pinocchio as pin

from .errors import UrdfError
from .example_robots import example_robot_data_dir
from .geometry import ObstaclePairs
from .chain import chain_lock
from .scene import Obstacle
from .shapes import coal_shape

try:  # coal is what Pinocchio's geometry module wraps; import it for the shapes.
    import coal
except ImportError:  # pragma: no cover - Pinocchio built against the old name
    import hppfcl as coal  # type: ignore[no-redef]

__all__ = ["CYLINDER_HEIGHT", "ExactDistances", "chain_lock", "check_same_joints", "erd_package_dir",
           "load_collision_model"]

#: Height [m] of the coal cylinder standing for a vertical (infinite) cylinder obstacle.
CYLINDER_HEIGHT = 20.0

#: GJK tolerance of the distance queries [m]. coal's default (1e-6) is coarser than the
#: change of distance over a 1e-6 rad finite-difference step; 1e-11 costs little more on these
#: shapes. Tighter (1e-12) makes GJK/EPA give up now and then (see ExactDistances._retry).
GJK_TOLERANCE = 1e-11


# -- loading --------------------------------------------------------------------------------------

def erd_package_dir() -> Path | None:
    """The folder ``package://example-robot-data/...`` mesh paths resolve against, or None."""
    root = example_robot_data_dir()
    return None if root is None else root.parent


def load_collision_model(urdf_path: str | Path, full_model: pin.Model, joints_to_lock: Sequence[int],
                         q_ref: np.ndarray, package_dirs: str | Path | Iterable[str | Path] | None = None,
                         *, convex_hulls: bool = False) -> tuple[pin.Model, pin.GeometryModel]:
    """The URDF's collision geometry, on the reduced chain.

    Builds the COLLISION geometry model of ``full_model`` from the URDF, then reduces both with
    ``pin.buildReducedModel(model, geom_model, joints_to_lock, q_ref)``, so that geometry on a
    locked joint (the Panda's fingers) is re-attached, at its ``q_ref`` placement, to the
    nearest joint left on the chain.

    Args:
        urdf_path: The URDF file.
        full_model: ``pin.buildModelFromUrdf(urdf_path)``, before any reduction.
        joints_to_lock: Joint ids of ``full_model`` to lock (see :func:`chain_lock`).
        q_ref: Configuration of ``full_model`` the locked joints are frozen at.
        package_dirs: Where ``package://`` mesh paths resolve; None: :func:`erd_package_dir`
            (if installed) and the URDF's own ancestors.
        convex_hulls: Replace every mesh by its convex hull (coal ``buildConvexHull``, qhull).
            Conservative (the hull contains the mesh, so clearances can only shrink), about 7x
            faster on the Panda's meshes (which are nearly convex: within 0.15 mm), and it
            removes the mesh blind spot of the module doc (a hull has an inside, EPA sees it).

    Returns:
        ``(reduced_model, reduced_geometry_model)``.

    Raises:
        UrdfError: The file is missing, has no ``<collision>`` element, or a mesh cannot be
            found or loaded.
    """
    path = Path(urdf_path)
    if not path.is_file():
        raise UrdfError(f"URDF file not found: {path}")
    if package_dirs is None:
        dirs = [d for d in [erd_package_dir()] if d is not None]
        dirs += [p for p in path.resolve().parents][:4]
    elif isinstance(package_dirs, (str, Path)):
        dirs = [Path(package_dirs)]
    else:
        dirs = [Path(d) for d in package_dirs]
    try:
        geom = pin.buildGeomFromUrdf(full_model, str(path), pin.GeometryType.COLLISION,
                                     package_dirs=[str(d) for d in dirs])
    except (RuntimeError, ValueError, OSError) as err:
        first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise UrdfError(f"{path}: collision geometry does not load ({first}); mesh paths are "
                        f"resolved against package_dirs = {[str(d) for d in dirs]}") from err
    if geom.ngeoms == 0:
        raise UrdfError(f"{path}: has no <collision> geometry; exact obstacle distances need it "
                        f"(use robot.collision: capsules)")
    for obj in geom.geometryObjects:
        if obj.geometry is None:
            raise UrdfError(f"{path}: collision geometry {obj.name!r} did not load "
                            f"(mesh {obj.meshPath!r} not found under {[str(d) for d in dirs]})")
    if convex_hulls:
        for obj in geom.geometryObjects:
            if hasattr(obj.geometry, "buildConvexHull"):      # a BVH mesh
                obj.geometry.buildConvexHull(True, "Qt")
                obj.geometry = obj.geometry.convex
    lock = [int(j) for j in joints_to_lock]
    if not lock:
        return full_model, geom
    model, geom = pin.buildReducedModel(full_model, geom, lock, np.asarray(q_ref, dtype=float))
    return model, geom


def check_same_joints(model: pin.Model, reference: pin.Model, source: str = "model") -> None:
    """Raise :class:`UrdfError` unless ``model`` has the joints of ``reference`` (names,
    types, parents, placements, index in q and v): the geometry's ``parentJoint`` must index
    the joints of the Robot whose :class:`~fps_qp.robot.KinematicState` the rows are built from.
    """
    def describe(m: pin.Model) -> list[tuple]:
        return [(m.names[j], m.joints[j].shortname(), int(m.parents[j]), m.joints[j].idx_q,
                 m.joints[j].idx_v) for j in range(m.njoints)]

    if describe(model) != describe(reference):
        raise UrdfError(f"{source}: the reduced collision model's joints "
                        f"{list(model.names)} differ from the robot's {list(reference.names)}")
    for j in range(1, model.njoints):
        a, b = model.jointPlacements[j], reference.jointPlacements[j]
        if not (np.allclose(a.translation, b.translation, rtol=0, atol=1e-12)
                and np.allclose(a.rotation, b.rotation, rtol=0, atol=1e-12)):
            raise UrdfError(f"{source}: joint {model.names[j]!r} is placed differently in the "
                            f"collision model and in the robot's model")


# -- distances ------------------------------------------------------------------------------------

def _obstacle_shape(obstacle: Obstacle, cylinder_height: float) -> tuple[object, pin.SE3]:
    """The coal shape of an obstacle and its world placement."""
    if obstacle.is_exact:            # box, capsule, finite cylinder, half-space, mesh
        geometry, placement = coal_shape(obstacle)
        return geometry, pin.SE3(placement.getRotation(), placement.getTranslation())
    if obstacle.shape == "sphere":
        return coal.Sphere(float(obstacle.radius)), pin.SE3(np.eye(3), np.asarray(obstacle.center, dtype=float))
    # coal.Cylinder(radius, length): axis z, centred on its placement (see the module doc).
    cx, cy = (float(v) for v in obstacle.center[:2])
    return coal.Cylinder(float(obstacle.radius), float(cylinder_height)), pin.SE3(np.eye(3), np.array([cx, cy, 0.0]))


class ExactDistances:
    """Signed distances from the robot's collision geometry to every obstacle.

    One coal object per obstacle (fixed to the universe) and one distance pair per
    (robot geometry on a moving joint, obstacle); geometry fixed to the base (``parentJoint``
    0) cannot be moved by the IK and is skipped. Pairs are ordered link-major, then by
    geometry object, then by obstacle.

    Not thread-safe: it holds one ``pin.GeometryData`` (and one ``pin.Data`` unless the
    caller passes one).

    Attributes:
        model: The reduced Pinocchio model (the joints of the Robot).
        geometry_model: A copy of the robot's collision geometry with the obstacles added.
        obstacles: The obstacles, in scene order.
        link: Link index of each pair, shape (p,).
        obstacle: Obstacle index of each pair, shape (p,).
    """

    def __init__(self, model: pin.Model, geometry_model: pin.GeometryModel,
                 obstacles: Sequence[Obstacle], *, cylinder_height: float = CYLINDER_HEIGHT,
                 gjk_tolerance: float = GJK_TOLERANCE) -> None:
        self.model = model
        self.data = model.createData()
        self.obstacles = tuple(obstacles)
        gm = geometry_model.copy()
        robot_ids = [g for g in range(gm.ngeoms) if gm.geometryObjects[g].parentJoint > 0]
        robot_ids.sort(key=lambda g: (gm.geometryObjects[g].parentJoint, g))   # link-major
        obstacle_ids = []
        for k, obs in enumerate(self.obstacles):
            shape, placement = _obstacle_shape(obs, cylinder_height)
            obj = pin.GeometryObject(f"obstacle_{k}_{obs.shape}", 0, 0, placement, shape)
            obstacle_ids.append(gm.addGeometryObject(obj))
        link, obstacle, names = [], [], []
        for g in robot_ids:
            for k, o in enumerate(obstacle_ids):
                gm.addCollisionPair(pin.CollisionPair(g, o))
                link.append(gm.geometryObjects[g].parentJoint - 1)
                obstacle.append(k)
                names.append(gm.geometryObjects[g].name)
        self.geometry_model = gm
        self.geometry_data = pin.GeometryData(gm)
        for req in self.geometry_data.distanceRequests:
            req.gjk_tolerance = gjk_tolerance
            req.enable_signed_distance = True
        # The robot geometry must be each pair's first object (coal's o1): that fixes the sign
        # of coal's normal. Pinocchio orders a pair by index, and the obstacles come last.
        if any(gm.collisionPairs[p].first != g for p, g in enumerate(np.repeat(robot_ids, len(obstacle_ids)))):
            raise AssertionError("a collision pair does not list the robot geometry first")
        # References into the GeometryData's result vector (never resized): read each call.
        self._results = list(self.geometry_data.distanceResults)
        self._pair_geoms = [(gm.collisionPairs[p].first, gm.collisionPairs[p].second)
                            for p in range(len(gm.collisionPairs))]
        self.link = np.array(link, dtype=int)
        self.obstacle = np.array(obstacle, dtype=int)
        self.link.setflags(write=False)
        self.obstacle.setflags(write=False)
        self._objects = tuple(names)
        self.robot_geometry = tuple(robot_ids)

    @classmethod
    def from_robot(cls, robot, obstacles: Sequence[Obstacle], urdf_path: str | Path | None = None,
                   package_dirs=None, locked_q: dict[str, float] | None = None,
                   convex_hulls: bool = False, **kwargs) -> "ExactDistances":
        """The exact distances of a :class:`~fps_qp.robot.Robot` loaded from a URDF.

        Args:
            robot: The Robot (its model decides the joints; checked with :func:`check_same_joints`).
            urdf_path: The URDF; None: ``robot.source``.
            locked_q: The values the Robot was built with (``Robot.from_urdf(..., locked_q)``).
            convex_hulls: See :func:`load_collision_model`.
            kwargs: ``cylinder_height``, ``gjk_tolerance``.
        """
        if urdf_path is None and robot.urdf_path is None:
            raise UrdfError(f"{robot.source}: exact distances need a robot loaded from a URDF "
                            "(robot.urdf or robot.example_robot_data), with collision geometry")
        path = Path(urdf_path if urdf_path is not None else robot.urdf_path)
        if not path.is_file():
            raise UrdfError(f"URDF file not found: {path}")
        full = pin.buildModelFromUrdf(str(path))
        to_lock, q_ref = chain_lock(full, robot.end_effector, locked_q if locked_q is not None else robot.locked_q)
        model, geom = load_collision_model(path, full, to_lock, q_ref, package_dirs, convex_hulls=convex_hulls)
        check_same_joints(model, robot.model, str(path))
        return cls(model, geom, obstacles, **kwargs)

    def __len__(self) -> int:
        return self.link.size

    @property
    def objects(self) -> tuple[str, ...]:
        """Name of the robot geometry object of each pair (``panda_link4_0``), for messages."""
        return self._objects

    def pairs(self, q_pin: np.ndarray, data: pin.Data | None = None, *,
              kinematics_done: bool = False) -> ObstaclePairs:
        """Every (robot geometry, obstacle) pair at ``q_pin``.

        Args:
            q_pin: Configuration of the reduced model (for revolute chains the Robot's ``q``).
            data: ``pin.Data`` to run the kinematics into (of :attr:`model` or of a model with
                the same joints, e.g. ``robot.data``); None: this object's own.
            kinematics_done: ``data`` already holds the forward kinematics of ``q_pin`` (e.g.
                ``robot.data`` right after ``robot.state(q_pin)``): only the geometry
                placements are updated.

        Returns:
            :class:`ObstaclePairs` with ``link`` = parent joint - 1, the witness point on the
            robot, the unit normal from the obstacle's witness point to the robot's, and the
            signed distance (negative in penetration, see the module doc).
        """
        model, gm, gd = self.model, self.geometry_model, self.geometry_data
        if data is None:
            data = self.data
        p = self.link.size
        if p == 0:
            return ObstaclePairs.empty()
        if kinematics_done:
            pin.updateGeometryPlacements(model, data, gm, gd)
            pin.computeDistances(gm, gd)
        else:
            pin.computeDistances(model, data, gm, gd, np.asarray(q_pin, dtype=float))
        results = self._results
        clearance = np.array([r.min_distance for r in results], dtype=float)
        point = np.array([r.getNearestPoint1() for r in results], dtype=float)
        # coal's normal points from the robot (o1) to the obstacle (o2); ours the other way.
        normal = np.negative(np.array([r.normal for r in results], dtype=float))
        failed = ~(np.abs(clearance) < 1e300)
        if failed.any():   # GJK/EPA did not converge at this tolerance: redo those pairs
            self._retry(np.flatnonzero(failed), clearance, point, normal)
        norm = np.sqrt(np.einsum("pi,pi->p", normal, normal))
        normal /= np.maximum(norm, 1e-300)[:, None]
        return ObstaclePairs(self.link, self.obstacle, point, normal, clearance)

    def _retry(self, index: np.ndarray, clearance: np.ndarray, point: np.ndarray,
               normal: np.ndarray) -> None:
        """Recompute the pairs ``index`` with coal's default GJK tolerance (1e-6), in place.

        A tight GJK tolerance occasionally makes GJK/EPA give up (coal then reports
        ``-DBL_MAX``) on two flat-sided shapes (a cylinder link against the cylinder
        obstacle); the default tolerance converges there.
        """
        gm, gd = self.geometry_model, self.geometry_data
        request = coal.DistanceRequest()
        request.enable_signed_distance = True
        for i in index:
            g1, g2 = self._pair_geoms[i]
            o1, o2 = gm.geometryObjects[g1], gm.geometryObjects[g2]
            t1 = coal.Transform3s(gd.oMg[g1].rotation, gd.oMg[g1].translation)
            t2 = coal.Transform3s(gd.oMg[g2].rotation, gd.oMg[g2].translation)
            res = coal.DistanceResult()
            d = coal.distance(o1.geometry, t1, o2.geometry, t2, request, res)
            if not abs(d) < 1e300:
                raise RuntimeError(f"coal found no distance between {o1.name!r} and {o2.name!r}")
            clearance[i] = d
            point[i] = res.getNearestPoint1()
            normal[i] = -res.normal

    def __repr__(self) -> str:
        return (f"ExactDistances({len(self.robot_geometry)} robot geometries x "
                f"{len(self.obstacles)} obstacles = {len(self)} pairs)")


def _benchmark(calls: int = 200) -> None:  # pragma: no cover - ``python -m fps_qp.collision``
    """Median cost of one :meth:`ExactDistances.pairs` on the Panda with 3 spheres."""
    import time

    from .robot import Robot

    pkg = erd_package_dir()
    if pkg is None:
        raise SystemExit("example-robot-data is not installed")
    urdf = pkg / "example-robot-data" / "robots" / "panda_description" / "urdf"
    obstacles = [Obstacle([0.4, 0.1, 0.5], 0.05, "sphere"), Obstacle([0.3, -0.3, 0.3], 0.04, "sphere"),
                 Obstacle([0.0, 0.4, 0.3], 0.05, "sphere")]
    for label, name, hulls in [("meshes", "panda.urdf", False), ("meshes, convex hulls", "panda.urdf", True),
                               ("primitives", "panda_collision.urdf", False)]:
        robot = Robot.from_urdf(urdf / name, "panda_hand_tcp")
        exact = ExactDistances.from_robot(robot, obstacles, convex_hulls=hulls)
        rng = np.random.default_rng(0)
        qs = [rng.uniform(robot.lower, robot.upper) for _ in range(calls)]
        for q in qs[:20]:
            exact.pairs(q)
        times = []
        for q in qs:
            t0 = time.perf_counter()
            exact.pairs(q)
            times.append(time.perf_counter() - t0)
        print(f"{label:22s} {len(exact):4d} pairs  median {1e6 * np.median(times):7.1f} us  "
              f"p90 {1e6 * np.quantile(times, 0.9):7.1f} us  ({calls} calls)")


if __name__ == "__main__":  # pragma: no cover
    _benchmark()
