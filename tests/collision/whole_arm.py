"""An independent whole-arm collision check of a run: the URDF's collision meshes (their
convex hulls, which contain them) through Pinocchio and coal, against obstacles built here from the config's numbers, and against
each other (the pairs the SRDF does not disable), at every iteration of trajectory.csv.

Nothing of fps-qp's own distance code is used: not the capsules, not fps_qp.shapes, not
fps_qp.collision; only the config reader and the URDF / SRDF paths.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import coal
import numpy as np
import pinocchio as pin

from fps_qp.config import Config
from fps_qp.example_robots import example_robot_data_dir, example_robot_urdf

#: Height [m] of the coal cylinder standing for a vertical (infinite) cylinder.
TALL = 20.0


def _quaternion(q) -> np.ndarray:
    x, y, z, w = np.asarray(q, dtype=float) / np.linalg.norm(q)
    return pin.Quaternion(w, x, y, z).toRotationMatrix()


def _turn_z_to(axis) -> np.ndarray:
    axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    return pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), axis).toRotationMatrix()


def obstacle_geometry(entry) -> tuple[object, pin.SE3]:
    """A coal shape and its placement from one ``scene.obstacles`` entry."""
    shape, c = entry.shape, np.asarray(entry.center, dtype=float)
    if shape == "sphere":
        return coal.Sphere(entry.radius), pin.SE3(np.eye(3), c)
    if shape == "cylinder" and entry.length is None:
        return coal.Cylinder(entry.radius, TALL), pin.SE3(np.eye(3), np.array([c[0], c[1], 0.0]))
    if shape in ("cylinder", "capsule"):
        kind = coal.Cylinder if shape == "cylinder" else coal.Capsule
        return kind(entry.radius, entry.length), pin.SE3(_turn_z_to(entry.axis or (0, 0, 1)), c)
    if shape == "box":
        turn = np.eye(3) if entry.orientation is None else _quaternion(entry.orientation)
        return coal.Box(*entry.size), pin.SE3(turn, c)
    if shape == "halfspace":
        n = np.asarray(entry.normal, dtype=float) / np.linalg.norm(entry.normal)
        return coal.Halfspace(n, float(n @ c)), pin.SE3.Identity()
    raise ValueError(f"the check does not build {shape} obstacles")


@dataclass
class Check:
    """Per iteration: the least robot-obstacle and robot-robot mesh distance [m]."""

    obstacle: np.ndarray
    self: np.ndarray
    worst_obstacle: tuple[str, str]
    worst_self: tuple[str, str]


def check_run(config: Config, run_dir: str | Path) -> Check:
    """The whole-arm check of the run in ``run_dir`` (``config``: its config)."""
    name = config.robot.example_robot_data
    urdf, _ = example_robot_urdf(name)
    model = pin.buildModelFromUrdf(str(urdf))
    package = str(example_robot_data_dir().parent)
    geom = pin.buildGeomFromUrdf(model, str(urdf), pin.GeometryType.COLLISION, package_dirs=[package])
    for obj in geom.geometryObjects:      # the convex hull contains the mesh: a stricter check, and faster
        if hasattr(obj.geometry, "buildConvexHull"):
            obj.geometry.buildConvexHull(True, "Qt")
            obj.geometry = obj.geometry.convex
    robot_ids = [g for g in range(geom.ngeoms)]
    # robot-robot: every pair, minus the SRDF's disabled ones, minus geometry on one joint
    geom.addAllCollisionPairs()
    srdf = urdf.parent.parent / "srdf" / f"{urdf.stem.replace('_robot', '')}.srdf"
    pin.removeCollisionPairs(model, geom, str(srdf))
    self_pairs = [(p.first, p.second) for p in geom.collisionPairs
                  if geom.geometryObjects[p.first].parentJoint != geom.geometryObjects[p.second].parentJoint]
    geom.removeAllCollisionPairs()
    obstacle_ids = []
    for k, entry in enumerate(config.scene.obstacles):
        shape, placement = obstacle_geometry(entry)
        obstacle_ids.append(geom.addGeometryObject(pin.GeometryObject(f"obstacle{k}", 0, 0, placement, shape)))
    moving = [g for g in robot_ids if geom.geometryObjects[g].parentJoint > 0]   # the base cannot move
    for g in moving:
        for o in obstacle_ids:
            geom.addCollisionPair(pin.CollisionPair(g, o))
    for a, b in self_pairs:
        geom.addCollisionPair(pin.CollisionPair(a, b))
    n_obstacle_pairs = len(moving) * len(obstacle_ids)
    data, gdata = model.createData(), pin.GeometryData(geom)
    names = [model.names[j] for j in range(1, model.njoints)]
    with open(Path(run_dir) / "trajectory.csv") as f:
        rows = list(csv.DictReader(f))
    q = pin.neutral(model)
    obstacle_min, self_min = np.empty(len(rows)), np.empty(len(rows))
    worst = [(np.inf, None), (np.inf, None)]
    for r, row in enumerate(rows):
        for j, joint in enumerate(names):
            if joint in row:
                q[model.joints[j + 1].idx_q] = float(row[joint])
        pin.computeDistances(model, data, geom, gdata, q)
        d = np.array([res.min_distance for res in gdata.distanceResults])
        obstacle_min[r] = d[:n_obstacle_pairs].min() if n_obstacle_pairs else np.inf
        self_min[r] = d[n_obstacle_pairs:].min() if d.size > n_obstacle_pairs else np.inf
        for which, part, offset in ((0, d[:n_obstacle_pairs], 0), (1, d[n_obstacle_pairs:], n_obstacle_pairs)):
            if part.size and part.min() < worst[which][0]:
                pair = geom.collisionPairs[offset + int(np.argmin(part))]
                worst[which] = (part.min(), (geom.geometryObjects[pair.first].name, geom.geometryObjects[pair.second].name))
    return Check(obstacle_min, self_min, worst[0][1], worst[1][1])
