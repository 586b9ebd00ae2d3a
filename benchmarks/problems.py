"""The problems of the peer benchmark: an fps-qp config, and what every peer needs of it.

Planar 5/20/50 links (the paper's 335 mm arm, no obstacles); the Panda of
``experiments/panda_spheres.yaml`` without and with its three spheres; the UR5 of
``experiments/ur5_shelf.yaml`` (its start and goal, its posts and hanging sphere removed)
without and with three spheres placed as the Panda's: one across the straight line from
the start tip to the goal, one above the arm's sweep, one below and beyond. fps-qp runs WLN on daqp
(warm) with hard joint bounds, and with the spheres its obstacle task plus velocity
dampers (``controller.obstacle_dampers``), the peers' hard collision constraints.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

PANDA_SPHERES = [((0.42, 0.17, 0.40), 0.05), ((0.15, 0.40, 0.55), 0.06), ((0.60, 0.05, 0.25), 0.05)]
UR5_SPHERES = [((0.39, 0.32, 0.37), 0.05), ((0.25, 0.25, 0.62), 0.06), ((0.55, 0.35, 0.22), 0.05)]
"""One across the straight line from the UR5's start tip to its goal, one above the arm's
sweep, one below and beyond (as the Panda's)."""

NAMES = ["planar5", "planar20", "planar50", "panda", "panda_spheres", "ur5", "ur5_spheres",
         "case_study_1", "case_study_2"]
"""``case_study_*``: the experiment as it is (FPS on daqp, its obstacles as fps-qp's obstacle
task); the peers follow its planned path without obstacles (the planar URDF has no collision
geometry), as issue 12 compares Pink on it."""


@dataclass
class Problem:
    """One benchmark problem, planned and run once by fps-qp.

    Attributes:
        name: e.g. ``panda_spheres``.
        config: fps-qp's config.
        urdf: The peers' URDF (fingers fixed, absolute mesh paths, spheres as fixed links).
        tip: Tip frame (a body in MuJoCo).
        joints: Joint names, root to tip.
        rows: Position rows of the task (2 planar, 3 in 3-D).
        spheres: ``((x, y, z), r)`` obstacles.
        q0: Start [rad]; path: waypoints (r, 3) [m] (z = 0 on a planar arm).
        qs, targets: The per-step inputs: fps-qp's own loop's configurations and the
            waypoint it tracked at each (as 3-vectors).
    """

    name: str
    config: object
    urdf: str
    tip: str
    joints: list
    rows: int
    spheres: list
    q0: np.ndarray
    path: np.ndarray
    qs: np.ndarray
    targets: np.ndarray
    fps_iterations: int

    @property
    def c(self):
        return self.config.controller

    @property
    def damping_ratio(self) -> float:
        """lambda / W: the damping of Pink, mink and PlaCo, whose task cost is 1."""
        return self.config.weights.damping / self.config.weights.primary


def _config(name: str):
    import fps_qp
    from fps_qp.config import config_from_dict

    if name.startswith("case_study"):
        return fps_qp.load_config(ROOT / "experiments" / f"{name}.yaml"), []
    common = {"controller.method": "wln", "controller.solver": "daqp", "controller.hard_joint_limits": True}
    if name.startswith("planar"):
        links = int(name.removeprefix("planar"))
        q0 = [150.0 / links] * links
        doc = {"robot": {"planar_chain": {"links": links, "link_length": 0.335 / links, "joint_limit_deg": 100.0},
                         "initial_q_deg": q0},
               "scene": {"goal": [0.002, 0.14]},
               "controller": {"method": "wln", "solver": "daqp", "hard_joint_limits": True, "gain": 10.0}}
        return config_from_dict(doc), []
    base = "panda_spheres" if name.startswith("panda") else "ur5_shelf"
    spheres = (PANDA_SPHERES if name.startswith("panda") else UR5_SPHERES) if name.endswith("_spheres") else []
    obstacles = [{"shape": "sphere", "center": list(c), "radius": r} for c, r in spheres]
    overrides = dict(common, **{"scene.obstacles": obstacles,
                                "controller.obstacle_dampers": bool(spheres)})
    return fps_qp.load_config(ROOT / "experiments" / f"{base}.yaml", overrides), spheres


def build(name: str, max_steps: int = 1000) -> Problem:
    """Plan and run the problem once with fps-qp: its path and its loop's configurations."""
    import fps_qp
    from fps_qp.example_robots import example_robot_data_dir
    from fps_qp.urdf import planar_chain_urdf

    from models import robot_urdf_text

    config, spheres = _config(name)
    controller = fps_qp.Controller.from_config(config)
    robot = controller.robot
    if name.startswith("planar"):
        chain = config.robot.planar_chain
        text = planar_chain_urdf(chain.links, chain.link_length, chain.joint_limit_deg)
        robots_dir = None
    else:
        text = Path(robot.urdf_path).read_text()
        robots_dir = None if name.startswith("case_study") else example_robot_data_dir() / "robots"
    urdf = robot_urdf_text(text, robots_dir, spheres, robot.joint_names)
    result = fps_qp.run(config, controller=controller)
    if result.status != "success" and result.status != "reached":
        print(f"  note: fps-qp's run of {name}: {result.status} ({result.reason})", flush=True)
    rows = len(controller.space.rows)
    path = np.zeros((len(result.path), 3))
    path[:, :rows] = result.path[:, :rows]
    traj = np.asarray(result.trajectory_q)[:-1]
    wps = np.asarray(result.trajectory_waypoint)[1:]
    targets = path[np.minimum(wps, len(path) - 1)]
    pick = np.linspace(0, len(traj) - 1, min(max_steps, len(traj))).astype(int)
    return Problem(name, config, urdf, robot.end_effector, list(robot.joint_names), rows, spheres,
                   np.array(controller.q0), path, traj[pick], targets[pick], int(result.iterations))
