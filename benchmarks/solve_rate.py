"""Solve rate on random reachable targets, as TRAC-IK's README tabulates it.

    PYTHONPATH=src .venv/bin/python benchmarks/solve_rate.py [--targets 200] [--arms panda,ur5]

For each arm (the Panda, UR5, Kinova, xArm7 and z1 of example-robot-data), ``--targets``
random reachable targets: the forward kinematics (tip position, and tip pose) of random
configurations drawn uniformly inside the joint limits (continuous joints in [-pi, pi]),
seed ``--seed``. Each target is tracked from the arm's ready pose through
``fps_qp.Controller`` (built by ``Controller.from_config``, ``planner.algorithm: none``):
``set_target``, then ``Controller.track`` (``step``'s ticks until the target is within
tolerance, a fault, or the tick cap). A target is solved when it is within the tolerance
(5 mm; for a pose also 2 deg) after at most the cap's ticks; a fault (a link crossing
another, a solver failure) or the cap is a miss. Reported per arm,
task and solver: success rate, median ticks and median wall time to converge (successes).

WLN and FPS run on daqp with hard joint bounds at the K = 10 profile (``controller.gain``
10 1/s, ``dt`` 0.01 s, tip speed clipped at 0.5 m/s and 1 rad/s), and WLN twice more: with
those clips lifted, and at the library's default step rule (K = 0.5/dt, clips kept). Pink
runs the same way: the same
start, targets, ``dt``, tolerance, cap, the same fraction ``K dt`` of the error per tick
(FrameTask gain), damping lambda / W, ConfigurationLimit (gain 1), daqp; it has no tip
speed clip and checks no collision. ``--pink-gain 1`` adds Pink at its own default gain.
Results: ``benchmarks/results/solve_rate.json`` and ``solve_rate.md``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))
if str(ROOT / "src") not in sys.path:
    sys.path.insert(1, str(ROOT / "src"))

#: Ready pose [deg] of each arm: the SRDF's named state where example-robot-data has one
#: (Panda "default", Kinova "arm_up", xArm7 "hold-up", z1 "arm_up"), the UR5 experiment's start.
READY_DEG = {
    "panda": [0, -45, 0, -135, 0, 90, 45],
    "ur5": [0, -90, 90, -90, -90, 0],
    "kinova": [90, 150, 270, 180, 150, 0],     # the SRDF's -90 deg, inside the limits [19, 341] deg
    "xarm7": [0, 0, 0, 0, 0, -90, 0],
    "z1": [0, 15, -15, 0, 0, 0],
}
TOLERANCE_M = 0.005
ORIENTATION_TOLERANCE_DEG = 2.0


#: fps-qp's tip-speed clips lifted (Pink has none): the same step rule as Pink's, to tell the
#: clip's share of the ticks from the solver's.
UNCLIPPED = {"max_tip_speed": 1.0e3, "max_tip_angular_speed": 1.0e3}
DEFAULT_RULE = {"gain": None}     # the library's default step rule, K = 0.5/dt


def arm_config(arm: str, method: str, task: str, controller: dict | None = None):
    from fps_qp.config import config_from_dict

    doc = {"robot": {"example_robot_data": arm, "initial_q_deg": READY_DEG[arm]},
           "scene": {"goal": [0.3, 0.0, 0.3]},
           "planner": {"algorithm": "none"},
           "controller": {"method": method, "solver": "daqp", "hard_joint_limits": True, "task": task,
                          "tolerance": TOLERANCE_M, "orientation_tolerance_deg": ORIENTATION_TOLERANCE_DEG,
                          "gain": 10.0,   # pinned: the committed table's profile (the default before 0.5/dt)
                          **(controller or {})}}
    return config_from_dict(doc)


def random_targets(robot, count: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(configurations, positions, quaternions xyzw)`` of ``count`` random in-limit configurations."""
    import pinocchio as pin

    rng = np.random.default_rng(seed)
    lo = np.where(np.isfinite(robot.lower), robot.lower, -np.pi)
    hi = np.where(np.isfinite(robot.upper), robot.upper, np.pi)
    qs = rng.uniform(lo, hi, (count, robot.n))
    pos, quat = [], []
    for q in qs:
        state = robot.state(q)
        pos.append(state.tip.copy())
        quat.append(pin.Quaternion(state.tip_rotation).coeffs().copy())   # x, y, z, w
    return qs, np.array(pos), np.array(quat)


def run_fps_qp(config, positions, quats, task: str, cap: int) -> list[dict]:
    import fps_qp

    ctrl = fps_qp.Controller.from_config(config)
    dt = config.controller.dt
    q0 = np.array(ctrl.q0)
    ctrl.warm_up(q0, dt)
    out = []
    pc = time.perf_counter
    for p, quat in zip(positions, quats):
        ctrl.reset()
        t0 = pc()
        ctrl.set_target(p, quat if task == "pose" else None)
        track = ctrl.track(q0, dt, cap, measures=False)   # step's ticks until reached, a fault or the cap
        outcome = {"reached": "reached", "ticks": "cap"}.get(track.stop) or track.fault[0]
        out.append({"outcome": outcome, "ticks": track.ticks, "seconds": pc() - t0})
    return out


def run_pink(config, robot, positions, quats, task: str, cap: int, gain: float) -> list[dict]:
    import pink
    import pinocchio as pin
    from pink.limits import ConfigurationLimit
    from pink.tasks import FrameTask

    c, w = config.controller, config.weights
    model = robot.model
    data = model.createData()
    ratio = TOLERANCE_M / math.radians(ORIENTATION_TOLERANCE_DEG)   # fps-qp's default rotation-row factor, squared
    tip = FrameTask(robot.end_effector, position_cost=1.0, orientation_cost=ratio if task == "pose" else 0.0,
                    gain=gain)
    limits = [ConfigurationLimit(model, config_limit_gain=1.0)]
    damping = w.damping / w.primary
    dt = c.dt
    q0 = robot.pinocchio_q(np.radians(READY_DEG_OF[id(config)]))
    out = []
    pc = time.perf_counter
    fid = model.getFrameId(robot.end_effector)
    for p, quat in zip(positions, quats):
        t0 = pc()
        target = pin.SE3(pin.Quaternion(quat[3], *quat[:3]).matrix(), np.array(p))
        tip.set_target(target)
        q, outcome, ticks = q0.copy(), "cap", 0
        while True:     # as Controller.track: the reached check first, then the cap, then a tick
            conf = pink.Configuration(model, data, q, copy_data=False)
            here = data.oMf[fid]
            error = float(np.linalg.norm(p - here.translation))
            if task == "pose":
                angle = float(np.linalg.norm(pin.log3(here.rotation.T @ target.rotation)))
                error = max(error, angle * ratio)
            if error <= TOLERANCE_M:
                outcome = "reached"
                break
            if ticks >= cap:
                break
            try:
                v = pink.solve_ik(conf, [tip], dt, solver="daqp", damping=damping, limits=limits,
                                  safety_break=False)
            except Exception as err:  # noqa: BLE001: a failed solve is a miss
                outcome = type(err).__name__
                break
            q, ticks = pin.integrate(model, q, v * dt), ticks + 1
        out.append({"outcome": outcome, "ticks": ticks, "seconds": pc() - t0})
    return out


READY_DEG_OF: dict[int, list[float]] = {}


def summary(results: list[dict]) -> dict:
    ok = [r for r in results if r["outcome"] == "reached"]
    misses: dict[str, int] = {}
    for r in results:
        if r["outcome"] != "reached":
            misses[r["outcome"]] = misses.get(r["outcome"], 0) + 1
    return {"targets": len(results), "solved": len(ok), "success_rate": len(ok) / max(len(results), 1),
            "median_ticks": float(np.median([r["ticks"] for r in ok])) if ok else None,
            "median_ms": float(np.median([r["seconds"] for r in ok]) * 1e3) if ok else None,
            "ms_per_tick": (float(sum(r["seconds"] for r in results) / max(sum(max(r["ticks"], 1) for r in results), 1))
                            * 1e3),
            "misses": misses}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--targets", type=int, default=200, help="random targets per arm")
    ap.add_argument("--arms", default=",".join(READY_DEG), help="comma-separated: " + ", ".join(READY_DEG))
    ap.add_argument("--tasks", default="position,pose")
    ap.add_argument("--cap", type=int, default=1000, help="tick cap per target")
    ap.add_argument("--seed", type=int, default=12)
    ap.add_argument("--pink-gain", type=float, default=None, help="also run Pink at this task gain (e.g. 1)")
    ap.add_argument("--out", default=str(HERE / "results"))
    args = ap.parse_args(argv)
    import warnings

    warnings.filterwarnings("ignore")
    from fps_qp.robot import Robot
    from run import machine_info

    log = lambda msg: print(msg, flush=True)  # noqa: E731
    info = machine_info()
    load_before = os.getloadavg()
    t_start = time.time()
    rows = []
    for arm in args.arms.split(","):
        robot = Robot.from_example_robot_data(arm)
        _, positions, quats = random_targets(robot, args.targets, args.seed)
        for task in args.tasks.split(","):
            solvers = [("WLN", "wln"), ("FPS", "fps"), ("WLN, no speed clip", "wln unclipped"),
                       ("WLN, K = 0.5/dt", "wln default"), ("Pink", None)]
            if args.pink_gain is not None:
                solvers.append((f"Pink (gain {args.pink_gain:g})", args.pink_gain))
            for label, method in solvers:
                fps_method = method.split()[0] if isinstance(method, str) else "wln"
                variant = {"unclipped": UNCLIPPED, "default": DEFAULT_RULE}.get(str(method).split()[-1])
                config = arm_config(arm, fps_method, task, variant)
                t0 = time.time()
                if isinstance(method, str):
                    res = run_fps_qp(config, positions, quats, task, args.cap)
                else:
                    READY_DEG_OF[id(config)] = READY_DEG[arm]
                    gain = config.controller.gain * config.controller.dt if method is None else method
                    res = run_pink(config, robot, positions, quats, task, args.cap, gain)
                row = {"arm": arm, "joints": robot.n, "task": task, "solver": label, **summary(res)}
                rows.append(row)
                log(f"{arm:7s} {task:8s} {label:14s} {row['success_rate'] * 100:6.1f} %  "
                    f"ticks {row['median_ticks']}  {row['median_ms']} ms  misses {row['misses']}  "
                    f"({time.time() - t0:.0f} s)")
    doc = {"machine": info, "load_average_before": load_before, "load_average_after": os.getloadavg(),
           "duration_s": time.time() - t_start, "seed": args.seed, "targets_per_arm": args.targets,
           "tick_cap": args.cap, "tolerance_m": TOLERANCE_M, "orientation_tolerance_deg": ORIENTATION_TOLERANCE_DEG,
           "dt_s": 0.01, "ready_deg": READY_DEG,
           "command": f"PYTHONPATH=src .venv/bin/python benchmarks/solve_rate.py --targets {args.targets}", "rows": rows}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "solve_rate.json").write_text(json.dumps(doc, indent=2) + "\n")
    (out / "solve_rate.md").write_text(markdown(doc))
    log(f"wrote {out / 'solve_rate.json'} and solve_rate.md ({time.time() - t_start:.0f} s)")
    return 0


def markdown(doc: dict) -> str:
    m = doc["machine"]
    la = doc["load_average_before"]
    lines = ["# Solve rate on random reachable targets", "",
             f"Command: `{doc['command']}`  ",
             f"Machine: {m['cpu']} ({m['cores']} cores, shared), Python {m['python']}, {m['date']}; "
             f"load average {la[0]:.2f} before, {doc['load_average_after'][0]:.2f} after  ",
             f"{doc['targets_per_arm']} targets per arm (seed {doc['seed']}) from random in-limit configurations, "
             f"from the ready pose; tolerance {doc['tolerance_m'] * 1e3:g} mm (pose: and "
             f"{doc['orientation_tolerance_deg']:g} deg), cap {doc['tick_cap']} ticks of dt = {doc['dt_s']} s. "
             "Ticks and time: medians over the solved targets.", "",
             "| arm | task | solver | solved | median ticks | median time [ms] | misses |",
             "|---|---|---|---:|---:|---:|---|"]
    for r in doc["rows"]:
        ticks = "-" if r["median_ticks"] is None else f"{r['median_ticks']:.0f}"
        ms = "-" if r["median_ms"] is None else f"{r['median_ms']:.1f}"
        miss = ", ".join(f"{k} {v}" for k, v in sorted(r["misses"].items())) or "-"
        lines.append(f"| {r['arm']} ({r['joints']}) | {r['task']} | {r['solver']} | "
                     f"{r['success_rate'] * 100:.1f} % | {ticks} | {ms} | {miss} |")
    lines.append("")
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
