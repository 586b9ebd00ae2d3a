"""The peers of ``benchmarks/peers.py``, one class each with ``step(q, target, tolerance) ->
(q_next, error at q)``: fps-qp's ``Controller``, the reference loop, Pink and mink in this
process, and PlaCo in its own environment behind :class:`PlacoProcess`.

Each is configured from a :class:`problems.Problem` with the same task, gain, damping and
limits (``peers.py``'s docstring and ``SETTINGS`` say where they differ).
"""

from __future__ import annotations

import json
import os
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from following import follow_path
from problems import Problem

HERE = Path(__file__).resolve().parent
PLACO_PYTHON = "/work/venvs/placo/bin/python"

# -- the peers in this process ----------------------------------------------------------------

class FpsQpPeer:
    """``fps_qp.Controller.step``: the whole tick of ``fps-qp run``'s loop."""

    name = "fps-qp"

    def __init__(self, prob: Problem) -> None:
        import fps_qp

        self.prob = prob
        self.controller = fps_qp.Controller.from_config(prob.config)
        self.dt = prob.c.dt
        self.rows = prob.rows
        self._target = None
        self.controller.warm_up(prob.q0, self.dt)

    def step(self, q, target, tolerance):
        key = target.tobytes()
        if key != self._target:
            self.controller.set_target(target[:self.rows])
            self._target = key
        step = self.controller.step(q, self.dt)
        return step.q_next, step.error_m

    def follow(self):
        """fps-qp's own loop over the path: ``(seconds, iterations, reached, trajectory, cpu seconds)``
        (the CPU time includes the loop's reset and warm-up, which its wall clock leaves out)."""
        from fps_qp.loop import run_loop
        from fps_qp.runner import loop_settings

        cpu = time.process_time()
        out = run_loop(self.controller, self.prob.path[:, :self.rows], loop_settings(self.prob.config))
        cpu = time.process_time() - cpu
        return out.wall_time_s, out.iterations, out.waypoints_reached, out.trajectory_q, cpu


class ReferencePeer:
    """``benchmarks/reference_loop.py``: FK, the tip's position Jacobian, daqp on the box."""

    name = "reference loop"

    def __init__(self, prob: Problem) -> None:
        import pinocchio as pin

        from reference_loop import ReferenceLoop

        c, w = prob.c, prob.config.weights
        self.loop = ReferenceLoop(pin.buildModelFromXML(prob.urdf), prob.tip, prob.rows, c.gain, w.primary,
                                  w.damping, c.dt, c.max_tip_speed)
        self.rows = prob.rows

    def step(self, q, target, tolerance):
        return self.loop.step(q, target[:self.rows], tolerance)


class PinkPeer:
    """Pink: FrameTask (position), ConfigurationLimit, SelfCollisionBarrier on robot-sphere pairs."""

    name = "Pink"

    def __init__(self, prob: Problem) -> None:
        import pink
        import pinocchio as pin
        from pink.limits import ConfigurationLimit
        from pink.tasks import FrameTask

        self.pin, self.pink = pin, pink
        self.model = model = pin.buildModelFromXML(prob.urdf)
        self.data = model.createData()
        self.dt = prob.c.dt
        self.tip = prob.tip
        self.rows = prob.rows
        self.task = FrameTask(prob.tip, position_cost=1.0, orientation_cost=0.0, gain=prob.c.gain * prob.c.dt)
        self.limits = [ConfigurationLimit(model, config_limit_gain=1.0)]
        self.damping = prob.damping_ratio
        self.barriers, self.geom, self.geom_data = [], None, None
        if prob.spheres:
            from pink.barriers import SelfCollisionBarrier

            geom = pin.buildGeomFromUrdfString(model, prob.urdf, pin.GeometryType.COLLISION)
            convex_hulls(geom)
            obstacles = [i for i, g in enumerate(geom.geometryObjects) if g.name.startswith("obstacle")]
            links = [i for i, g in enumerate(geom.geometryObjects) if i not in obstacles and g.parentJoint > 0]
            geom.removeAllCollisionPairs()
            for a in links:
                for b in obstacles:
                    geom.addCollisionPair(pin.CollisionPair(a, b))
            self.geom, self.geom_data = geom, pin.GeometryData(geom)
            c = prob.c
            # Pink's barrier gain is a rate [1/s]: fps-qp's step damper closes damper_gain of the
            # margin per dt; no safe-displacement term (fps-qp has none).
            self.barriers = [SelfCollisionBarrier(len(links) * len(obstacles), gain=c.damper_gain / c.dt,
                                                  safe_displacement_gain=0.0, d_min=c.safety_distance)]
        self._target = None

    def step(self, q, target, tolerance):
        pin = self.pin
        conf = self.pink.Configuration(self.model, self.data, q, copy_data=False,
                                       collision_model=self.geom, collision_data=self.geom_data)
        x = conf.get_transform_frame_to_world(self.tip).translation
        e = target - x
        error = float(np.sqrt(e[:self.rows] @ e[:self.rows]))
        if error <= tolerance:
            return q, error
        key = target.tobytes()
        if key != self._target:
            self.task.set_target(pin.SE3(np.eye(3), np.array(target, dtype=float)))
            self._target = key
        v = self.pink.solve_ik(conf, [self.task], self.dt, solver="daqp", damping=self.damping,
                               limits=self.limits, barriers=self.barriers or None, safety_break=False)
        return pin.integrate(self.model, q, v * self.dt), error


class MinkPeer:
    """mink on the MJCF MuJoCo's importer makes of the URDF: FrameTask (position),
    ConfigurationLimit, CollisionAvoidanceLimit between the arm's geoms and the spheres."""

    name = "mink"

    def __init__(self, prob: Problem) -> None:
        import mink
        import mujoco

        from models import OBSTACLE_LINK, mjcf_from_urdf

        self.mink = mink
        self.model = model = mujoco.MjModel.from_xml_string(mjcf_from_urdf(prob.urdf))
        self.conf = mink.Configuration(model)
        self.body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, prob.tip)
        self.dt = prob.c.dt
        self.rows = prob.rows
        self.task = mink.FrameTask(prob.tip, "body", position_cost=1.0, orientation_cost=0.0,
                                   gain=prob.c.gain * prob.c.dt)
        self.limits = [mink.ConfigurationLimit(model, gain=1.0)]
        if prob.spheres:
            names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b) for b in model.geom_bodyid]
            obstacles = [g for g, n in enumerate(names) if n.startswith(OBSTACLE_LINK.format(""))]
            links = [g for g, b in enumerate(model.geom_bodyid) if g not in obstacles and model.body_parentid[b] > 0
                     and model.body_jntnum[b] + sum(model.body_jntnum[p] for p in _ancestors(model, b)) > 0]
            c = prob.c
            self.limits.append(mink.CollisionAvoidanceLimit(model, [(links, obstacles)], gain=c.damper_gain,
                                                            minimum_distance_from_collisions=c.safety_distance,
                                                            collision_detection_distance=c.damper_influence))
        self.damping = prob.damping_ratio
        self._target = None

    def step(self, q, target, tolerance):
        conf = self.conf
        conf.update(q)
        e = target - conf.data.xpos[self.body]
        error = float(np.sqrt(e[:self.rows] @ e[:self.rows]))
        if error <= tolerance:
            return q, error
        key = target.tobytes()
        if key != self._target:
            mink = self.mink
            self.task.set_target(mink.SE3.from_rotation_and_translation(mink.SO3.identity(),
                                                                        np.array(target, dtype=float)))
            self._target = key
        v = self.mink.solve_ik(conf, [self.task], self.dt, "daqp", damping=self.damping, limits=self.limits)
        return conf.integrate(v, self.dt), error


def convex_hulls(geom) -> None:
    """Replace every mesh (a coal BVH) of a Pinocchio geometry model by the convex hull of its
    vertices, as MuJoCo collides meshes: 20-100x cheaper distances than the triangle soup.

    The hull is built from the vertices (``coal.Convex.convexHull``): coal's own
    ``buildConvexRepresentation`` gave the UR5's forearm a hull 0.27 m off MuJoCo's distance;
    this one agrees with MuJoCo to the digit on the Panda and the UR5.
    """
    import coal

    for obj in geom.geometryObjects:
        g = obj.geometry
        if isinstance(g, coal.BVHModelBase):
            vertices = [np.array(g.vertices(i)) for i in range(g.num_vertices)]
            obj.geometry = coal.Convex.convexHull(vertices, False, "")


def _ancestors(model, body):
    out = []
    while body > 0:
        body = model.body_parentid[body]
        out.append(body)
    return out


PEERS = {"fps-qp": FpsQpPeer, "reference loop": ReferencePeer, "Pink": PinkPeer, "mink": MinkPeer}


def follow(peer, prob: Problem, cap: int):
    """A peer following the whole path as fps-qp's loop does:
    ``(seconds, iterations, reached, trajectory, cpu seconds)``."""
    if hasattr(peer, "follow"):
        return peer.follow()
    seconds, cpu, iterations, reached, trajectory = follow_path(peer.step, prob.q0, prob.path, prob.c.tolerance, cap)
    return seconds, iterations, reached, trajectory, cpu


# -- PlaCo, in its own process ------------------------------------------------------------------

class PlacoProcess:
    """The PlaCo worker (``placo_worker.py``) in PlaCo's environment, one request at a time."""

    name = "PlaCo"

    def __init__(self, prob: Problem, python: str, cap: int) -> None:
        from models import OBSTACLE_LINK

        c = prob.c
        robot_links = sorted({link for link in _urdf_links_with_collision(prob.urdf)
                              if not link.startswith(OBSTACLE_LINK.format(""))})
        doc = {"urdf": prob.urdf, "tip": prob.tip, "joints": prob.joints, "rows": prob.rows,
               "spheres": [OBSTACLE_LINK.format(i) for i in range(len(prob.spheres))], "robot_links": robot_links,
               "dt": c.dt, "gain": c.gain, "max_tip_speed": c.max_tip_speed, "tolerance": c.tolerance,
               "damping_ratio": prob.damping_ratio, "safety_distance": c.safety_distance,
               "damper_influence": c.damper_influence, "cap": cap,
               "qs": prob.qs.tolist(), "targets": prob.targets.tolist(), "path": prob.path.tolist(),
               "q0": prob.q0.tolist()}
        self.file = tempfile.NamedTemporaryFile("w", suffix=".json", delete=False)
        json.dump(doc, self.file)
        self.file.close()
        env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
        # PlaCo prints its self-collision warnings (the arm's own pairs, unused here) to stderr: kept aside.
        self.stderr = tempfile.TemporaryFile("w+")
        self.proc = subprocess.Popen([python, str(HERE / "placo_worker.py"), self.file.name], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, stderr=self.stderr, text=True, env=env)
        self.info = self._read()

    def _read(self) -> dict:
        line = self.proc.stdout.readline()
        if not line:
            self.stderr.seek(0)
            tail = self.stderr.read()[-2000:]
            raise RuntimeError(f"the PlaCo worker exited (code {self.proc.wait()}): {tail}")
        return json.loads(line)

    def request(self, **req) -> dict:
        self.proc.stdin.write(json.dumps(req) + "\n")
        self.proc.stdin.flush()
        return self._read()

    def close(self) -> None:
        try:
            self.request(quit=True)
        except (RuntimeError, BrokenPipeError, json.JSONDecodeError):
            pass
        self.proc.wait(timeout=30)
        os.unlink(self.file.name)


def _urdf_links_with_collision(urdf: str) -> list[str]:
    import xml.etree.ElementTree as ET

    return [link.get("name") for link in ET.fromstring(urdf).findall("link") if link.find("collision") is not None]
