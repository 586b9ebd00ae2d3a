"""PlaCo's side of the peer benchmark, run in PlaCo's own environment (another Pinocchio).

    /work/venvs/placo/bin/python benchmarks/placo_worker.py PROBLEM.json

``benchmarks/peers.py`` starts it and talks to it through stdin/stdout, one JSON line per
request (``{"steps": true}``: time one pass over the step inputs; ``{"path": true}``: follow
the whole path once; ``{"quit": true}``), so that its blocks alternate with the other
peers' in time. It imports neither fps_qp nor the other peers. The problem file gives the
URDF (fingers fixed, the spheres as fixed links), the tip frame, the step inputs, the path,
``dt``, the gain, the tolerance and the weights.

PlaCo's position task asks for the whole error in one step; the gain of the others
(``J qdot = K (x_d - x)``) is given to it as a target ``x + K dt (x_d - x)`` (clipped to the
same tip speed), which is the same equation. Its QP solver is its own (eiquadprog-based),
not daqp.
"""

from __future__ import annotations

import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import placo
from following import follow_path


class PlacoPeer:
    """One PlaCo kinematics solver of the problem's arm."""

    def __init__(self, prob: dict) -> None:
        self.tmp = tempfile.TemporaryDirectory()
        urdf = Path(self.tmp.name) / "robot.urdf"
        urdf.write_text(prob["urdf"])
        spheres = prob["spheres"]
        flags = 0 if spheres else placo.Flags.ignore_collisions
        self.robot = robot = placo.RobotWrapper(str(urdf), flags)
        self.solver = solver = placo.KinematicsSolver(robot)
        solver.mask_fbase(True)
        solver.enable_joint_limits(True)
        solver.enable_velocity_limits(False)
        solver.dt = prob["dt"]
        self.tip = prob["tip"]
        self.idx = np.array([robot.get_joint_offset(name) for name in prob["joints"]])
        self.rows = prob["rows"]
        self.step_fraction = prob["gain"] * prob["dt"]
        self.max_step = prob["max_tip_speed"] * prob["dt"]
        self.task = solver.add_position_task(self.tip, np.zeros(3))
        self.task.configure("tip", "soft", 1.0)
        solver.add_regularization_task(prob["damping_ratio"])
        if spheres:
            pairs = Path(self.tmp.name) / "pairs.json"
            pairs.write_text(json.dumps([[link, obstacle] for link in prob["robot_links"] for obstacle in spheres]))
            robot.load_collision_pairs(str(pairs))
            convex_hulls(robot.collision_model)
            avoid = solver.add_avoid_self_collisions_constraint()
            avoid.self_collisions_margin = prob["safety_distance"]
            avoid.self_collisions_trigger = prob["damper_influence"]
            avoid.configure("obstacles", "hard", 1.0)
        robot.update_kinematics()

    def step(self, q: np.ndarray, target: np.ndarray, tolerance: float) -> tuple[np.ndarray, float]:
        """``(q_next, error at q)``; within ``tolerance`` nothing is solved."""
        robot = self.robot
        robot.state.q[self.idx] = q
        robot.update_kinematics()
        x = robot.get_T_world_frame(self.tip)[:3, 3]
        e = np.zeros(3)
        e[:self.rows] = target[:self.rows] - x[:self.rows]
        error = float(np.sqrt(e @ e))
        if error <= tolerance:
            return q, error
        d = self.step_fraction * e
        norm = float(np.sqrt(d @ d))
        if norm > self.max_step:
            d *= self.max_step / norm
        self.task.target_world = x + d
        self.solver.solve(True)
        return robot.state.q[self.idx].copy(), error


def convex_hulls(geom) -> None:
    """Meshes as the convex hulls of their vertices, as MuJoCo and Pink have them here
    (``peer_steppers.convex_hulls``, which this process cannot import: it needs fps-qp's path)."""
    import warnings

    import coal

    warnings.filterwarnings("ignore", category=DeprecationWarning)
    for obj in geom.geometryObjects:
        g = obj.geometry
        if isinstance(g, coal.BVHModelBase):
            vertices = coal.StdVec_Vec3s()   # this coal's binding takes its own vector type
            for i in range(g.num_vertices):
                vertices.append(np.array(g.vertices(i)))
            obj.geometry = coal.Convex.convexHull(vertices, False, "")


def time_steps(peer: PlacoPeer, qs: np.ndarray, targets: np.ndarray) -> list[float]:
    out = []
    pc = time.perf_counter
    for q, target in zip(qs, targets):
        t = pc()
        peer.step(q, target, 0.0)
        out.append(pc() - t)
    return out


def follow(peer: PlacoPeer, q0: np.ndarray, path: np.ndarray, tolerance: float, cap: int) -> dict:
    seconds, cpu, iterations, reached, trajectory = follow_path(peer.step, q0, path, tolerance, cap)
    return {"seconds": seconds, "cpu_seconds": cpu, "iterations": iterations, "reached": reached,
            "trajectory": trajectory.tolist()}


def main() -> int:
    prob = json.loads(Path(sys.argv[1]).read_text())
    peer = PlacoPeer(prob)
    qs, targets = np.array(prob["qs"]), np.array(prob["targets"])
    path, q0 = np.array(prob["path"]), np.array(prob["q0"])
    from importlib.metadata import version

    # The tip at every step input, for the caller to check the joint mapping against Pinocchio 4's.
    tips = []
    for q in qs:
        peer.robot.state.q[peer.idx] = q
        peer.robot.update_kinematics()
        tips.append(peer.robot.get_T_world_frame(peer.tip)[:3, 3].tolist())
    print(json.dumps({"ready": True, "placo": version("placo"), "pinocchio": version("pin"), "tips": tips}),
          flush=True)
    time_steps(peer, qs[:50], targets[:50])                  # warm-up
    for line in sys.stdin:
        req = json.loads(line)
        if req.get("quit"):
            break
        if req.get("steps"):
            reply = {"times": time_steps(peer, qs, targets)}
        else:
            reply = follow(peer, q0, path, prob["tolerance"], prob["cap"])
        print(json.dumps(reply), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
