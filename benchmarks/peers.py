"""fps-qp against its peers, side by side: Pink, mink, PlaCo and the 20-line reference loop.

    PYTHONPATH=src .venv/bin/python benchmarks/peers.py [--quick] [--only panda,ur5_spheres]

Problems (``benchmarks/problems.py``): planar 5/20/50 links; Panda and UR5 without and with
three spheres. For each, fps-qp plans and runs it once; then

- **per step**: every peer ticks from the same inputs (fps-qp's own loop's configurations,
  towards the waypoint it tracked there), in alternating blocks: one pass per peer per
  block, the peers' order rotating from block to block; medians and p90 over all steps;
- **per path**: every peer follows the whole planned path from the same start, waypoint by
  waypoint with the same tolerance (as ``fps-qp run``'s loop does; fps-qp is its
  ``run_loop``), alternating peers, ``--paths`` times; iterations, median time, time per
  iteration, and the smallest clearance of the peer's trajectory measured by fps-qp's own
  capsule model.

Pink, mink and the reference loop run in this process (ratios to fps-qp are of medians
measured side by side). PlaCo pins another Pinocchio: it runs in its own environment
(``--placo-python``, default ``/work/venvs/placo/bin/python``) as a second process, its
blocks alternating with this process's; its ratio is across processes.

The same tasks, gains and limits where a peer has them: a position task on the tip, the
fraction ``K dt`` of the error per tick (Pink's and mink's task gain; PlaCo's target moved
that far), damping lambda / W, the joint box at full gain (Pink's and mink's
ConfigurationLimit gain 1), daqp (Pink, mink, the loop; PlaCo has its own solver), and with
spheres each peer's hard collision constraint against the spheres at fps-qp's safety
distance and damper influence (Pink: SelfCollisionBarrier on added pairs; mink:
CollisionAvoidanceLimit; PlaCo: its self-collision constraint on added pairs), on the URDF's
collision meshes where fps-qp has capsules. Results: ``benchmarks/results/peers.json`` and
``peers.md``.
"""

from __future__ import annotations

import argparse
import json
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

from peer_steppers import PEERS, PLACO_PYTHON, PlacoProcess, follow  # noqa: E402
from problems import NAMES, Problem, build  # noqa: E402


# -- measuring ----------------------------------------------------------------------------------

def stats(times) -> dict:
    t = np.asarray(times) * 1e6
    return {"median_us": float(np.median(t)), "p90_us": float(np.percentile(t, 90)), "steps": int(t.size)}


def time_pass(peer, prob: Problem) -> list[float]:
    out = []
    pc = time.perf_counter
    for q, target in zip(prob.qs, prob.targets):
        t = pc()
        peer.step(q, target, 0.0)
        out.append(pc() - t)
    return out


def clearance(prob: Problem, trajectory) -> float | None:
    """Smallest link-obstacle clearance [m] over a trajectory by fps-qp's capsule model."""
    if not prob.config.scene.obstacles:
        return None
    import fps_qp

    ctrl = fps_qp.Controller.from_config(prob.config)
    values = [ctrl.evaluate(np.asarray(q)).min_clearance_m for q in trajectory]
    return float(min(values))


def mesh_clearance(prob: Problem, trajectory) -> float | None:
    """Smallest arm-sphere distance [m] over a trajectory on the peers' geometry: MuJoCo's
    collision of the URDF's meshes (convex hulls) and the spheres."""
    if not prob.spheres:
        return None
    import mujoco

    from models import OBSTACLE_LINK, mjcf_from_urdf

    model = mujoco.MjModel.from_xml_string(mjcf_from_urdf(prob.urdf))
    data = mujoco.MjData(model)
    names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b) for b in model.geom_bodyid]
    spheres = [g for g, n in enumerate(names) if n.startswith(OBSTACLE_LINK.format(""))]
    arm = [g for g, b in enumerate(model.geom_bodyid) if g not in spheres and model.body_weldid[b] != 0]
    fromto = np.zeros(6)
    best = np.inf
    for q in trajectory:
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        for a in arm:
            for b in spheres:
                best = min(best, mujoco.mj_geomDistance(model, data, a, b, 1.0, fromto))
    return float(best)


def final_error(prob: Problem, trajectory) -> float:
    import fps_qp

    ctrl = fps_qp.Controller.from_config(prob.config)
    tip = ctrl.evaluate(np.asarray(trajectory[-1])).state.tip
    return float(np.linalg.norm(tip[:prob.rows] - prob.path[-1, :prob.rows]))


def measure(prob: Problem, blocks: int, paths: int, placo: PlacoProcess | None, log) -> dict:
    peers = {}
    for name, cls in PEERS.items():
        try:
            peer = cls(prob)
            time_pass(peer, _head(prob, 20))      # warm-up
            peers[name] = peer
        except Exception as err:  # noqa: BLE001: a peer that cannot run is a result
            log(f"    {name}: cannot run ({type(err).__name__}: {err})")
    times = {name: [] for name in peers}
    times_placo: list[float] = []
    order = list(peers)
    for b in range(blocks):
        for name in order[b % len(order):] + order[:b % len(order)]:
            times[name] += time_pass(peers[name], prob)
        if placo is not None:
            times_placo += placo.request(steps=True)["times"]
    step_rows = {name: stats(t) for name, t in times.items()}
    if times_placo:
        step_rows["PlaCo"] = stats(times_placo)
    cap = 20 * max(prob.fps_iterations, 100)
    runs = {name: [] for name in peers}
    runs_placo = []
    for r in range(paths):
        for name in order[r % len(order):] + order[:r % len(order)]:
            runs[name].append(follow(peers[name], prob, cap))
        if placo is not None:
            rep = placo.request(path=True)
            runs_placo.append((rep["seconds"], rep["iterations"], rep["reached"], np.array(rep["trajectory"]),
                               rep["cpu_seconds"]))
    if runs_placo:
        runs["PlaCo"] = runs_placo
    path_rows = {}
    for name, rs in runs.items():
        seconds = [r[0] for r in rs]
        cpu = [r[4] for r in rs]
        _, iterations, reached, trajectory, _ = rs[0]
        med = float(np.median(seconds))
        med_cpu = float(np.median(cpu))
        path_rows[name] = {"median_s": med, "median_cpu_s": med_cpu, "iterations": int(iterations),
                           "reached": int(reached), "waypoints": len(prob.path),
                           "per_iteration_us": med / max(iterations, 1) * 1e6,
                           "per_iteration_cpu_us": med_cpu / max(iterations, 1) * 1e6,
                           "min_clearance_m": clearance(prob, trajectory),
                           "min_mesh_clearance_m": mesh_clearance(prob, trajectory),
                           "final_error_mm": final_error(prob, trajectory) * 1e3, "runs": len(rs),
                           "all_s": seconds, "all_cpu_s": cpu}
    ours = step_rows["fps-qp"]["median_us"]
    for name, row in step_rows.items():
        row["ratio_to_fps_qp"] = row["median_us"] / ours
        row["fps_qp_over_peer"] = ours / row["median_us"]
    for name, row in path_rows.items():
        row["fps_qp_over_peer"] = path_rows["fps-qp"]["median_s"] / row["median_s"]
        row["fps_qp_cpu_over_peer"] = path_rows["fps-qp"]["median_cpu_s"] / row["median_cpu_s"]
        row["fps_qp_per_iteration_over_peer"] = path_rows["fps-qp"]["per_iteration_us"] / row["per_iteration_us"]
    for name in step_rows:
        p = path_rows.get(name, {})
        log(f"    {name:15s} step {step_rows[name]['median_us']:8.1f} us (p90 {step_rows[name]['p90_us']:8.1f})"
            f"  path {p.get('median_s', float('nan')) * 1e3:8.1f} ms (CPU {p.get('median_cpu_s', float('nan')) * 1e3:.1f}),"
            f" {p.get('iterations')} it,"
            f" {p.get('reached')}/{len(prob.path)} wp, clearance {p.get('min_clearance_m')}")
    return {"problem": prob.name, "links": len(prob.joints), "spheres": len(prob.spheres), "waypoints": len(prob.path),
            "step_inputs": len(prob.qs), "blocks": blocks, "path_runs": paths, "step": step_rows, "path": path_rows}


def _head(prob: Problem, k: int) -> Problem:
    import dataclasses

    return dataclasses.replace(prob, qs=prob.qs[:k], targets=prob.targets[:k])


def tip_checks(probs: list[Problem]) -> list[dict]:
    """MuJoCo's tip pose (the converted MJCF) against Pinocchio's, random configurations."""
    import mujoco
    import pinocchio as pin

    from models import mjcf_from_urdf, tip_check

    out = []
    for prob in probs:
        model = pin.buildModelFromXML(prob.urdf)
        mj = mujoco.MjModel.from_xml_string(mjcf_from_urdf(prob.urdf))
        out.append({"problem": prob.name, **tip_check(model, prob.tip, mj, prob.tip)})
    return out


def placo_tip_check(prob: Problem, tips) -> dict:
    """PlaCo's tip (its Pinocchio, its joint order) against fps-qp's at the step inputs."""
    import fps_qp

    ctrl = fps_qp.Controller.from_config(prob.config)
    ours = np.array([ctrl.robot.state(q).tip for q in prob.qs])
    return {"samples": len(ours), "max_position_m": float(np.abs(ours - np.array(tips)).max())}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", default=",".join(NAMES), help="comma-separated problems: " + ", ".join(NAMES))
    ap.add_argument("--blocks", type=int, default=12, help="alternating blocks of per-step passes")
    ap.add_argument("--paths", type=int, default=7, help="whole-path runs per peer")
    ap.add_argument("--quick", action="store_true", help="2 blocks, 1 path run, 100 step inputs")
    ap.add_argument("--placo-python", default=PLACO_PYTHON, help="python of PlaCo's environment ('' to skip)")
    ap.add_argument("--out", default=str(HERE / "results"))
    args = ap.parse_args(argv)
    import warnings

    warnings.filterwarnings("ignore")
    from run import machine_info

    blocks, paths, max_steps = (2, 1, 100) if args.quick else (args.blocks, args.paths, 1000)
    names = args.only.split(",")
    log = lambda msg: print(msg, flush=True)  # noqa: E731
    load_before = os.getloadavg()
    info = machine_info()
    info["versions"].update(_versions())
    rows, probs, placo_info, placo_checks = [], [], None, []
    t_start = time.time()
    for name in names:
        log(f"{name}")
        prob = build(name, max_steps)
        probs.append(prob)
        placo = None
        if args.placo_python and Path(args.placo_python).exists():
            try:
                placo = PlacoProcess(prob, args.placo_python, 20 * max(prob.fps_iterations, 100))
                placo_info = placo.info
                placo_checks.append({"problem": name, **placo_tip_check(prob, placo.info.pop("tips"))})
            except Exception as err:  # noqa: BLE001
                log(f"    PlaCo: cannot run ({type(err).__name__}: {err})")
        try:
            rows.append(measure(prob, blocks, paths, placo, log))
        finally:
            if placo is not None:
                placo.close()
    checks = tip_checks([p for p in probs if not p.name.startswith("planar") or p.name == "planar5"])
    for c in checks:
        log(f"  tip check {c['problem']}: max position difference {c['max_position_m']:.2e} m, "
            f"rotation {c['max_rotation_rad']:.2e} rad ({c['samples']} configurations)")
    if placo_info:
        info["versions"].update({"placo": placo_info["placo"], "pinocchio (PlaCo's env)": placo_info["pinocchio"]})
    doc = {"machine": info, "load_average_before": load_before, "load_average_after": os.getloadavg(),
           "duration_s": time.time() - t_start, "quick": args.quick,
           "command": "PYTHONPATH=src .venv/bin/python benchmarks/peers.py" + (" --quick" if args.quick else ""),
           "rows": rows, "tip_checks": checks, "placo_tip_checks": placo_checks}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "peers.json").write_text(json.dumps(doc, indent=2) + "\n")
    (out / "peers.md").write_text(markdown(doc))
    log(f"wrote {out / 'peers.json'} and peers.md ({time.time() - t_start:.0f} s)")
    return 0


def _versions() -> dict:
    from importlib.metadata import PackageNotFoundError, version

    out = {}
    for dist in ("mink", "mujoco", "pin-pink", "pin", "daqp", "example-robot-data"):
        try:
            out[dist] = version(dist)
        except PackageNotFoundError:
            pass
    return out


PEER_ORDER = ["fps-qp", "reference loop", "Pink", "mink", "PlaCo"]

SETTINGS = [
    "Common: the tip's position task, the fraction K dt = 0.1 of the error per tick (K = 10 1/s, dt = 10 ms), "
    "damping lambda / W = 5e-4 (fps-qp's weights), the joint box at full gain, tolerance 5 mm on the path.",
    "- **fps-qp**: `Controller.step` (planar and 3-D problems: WLN; case studies: the experiment's FPS) on daqp's warm "
    "path: the tip, joint-limit potential, damping and obstacle tasks, the hard joint box, the tip speed clipped at "
    "0.5 m/s, the collision checks at `q_next` every tick; with spheres also velocity dampers (rate 0.5 / dt, "
    "safety 2 mm, influence 3 cm) on its link capsules (Panda 6 cm, UR5 4 cm radius). Per path: `run_loop`.",
    "- **reference loop**: the tip task, damping and the box only; `daqp.solve` cold (a new workspace per call); no "
    "obstacles, no checks.",
    "- **Pink**: FrameTask (position cost 1, orientation 0, gain K dt), ConfigurationLimit (gain 1), daqp through "
    "qpsolvers; with spheres SelfCollisionBarrier on the link-sphere pairs (rate 0.5 / dt, d_min 2 mm, no "
    "safe-displacement term, every pair every tick: Pink has no influence distance).",
    "- **mink**: FrameTask (the same), ConfigurationLimit (gain 1), daqp through qpsolvers; with spheres "
    "CollisionAvoidanceLimit between the arm's geoms and the spheres (gain 0.5, minimum distance 2 mm, detection "
    "distance 3 cm).",
    "- **PlaCo** (own process): a soft position task (weight 1) whose target is moved K dt of the error (clipped to "
    "the same tip speed), a regularization task lambda / W, its joint limits, its own QP solver (not daqp); with "
    "spheres its self-collision constraint on the link-sphere pairs (margin 2 mm, trigger 3 cm), which closes "
    "the whole margin in one step (no rate).",
    "- Collision geometry: Pink, mink and PlaCo collide the URDF's collision meshes as convex hulls (MuJoCo's "
    "own treatment of meshes; Pink's and PlaCo's meshes are replaced by their hulls), fps-qp its capsules. Clearances "
    "in the path table are all measured on fps-qp's capsules, so a peer that keeps its thinner meshes clear of a "
    "sphere can show a negative one there.",
    "- Case studies: the peers follow fps-qp's planned path with no obstacle constraint (the planar URDF has no "
    "collision geometry); their clearance is what that path gives.",
]


def markdown(doc: dict) -> str:
    m = doc["machine"]
    la = doc["load_average_before"]
    lines = ["# fps-qp against its peers", "",
             f"Command: `{doc['command']}`  ",
             f"Machine: {m['cpu']} ({m['cores']} cores, shared), Python {m['python']}, {m['date']}; "
             f"load average {la[0]:.2f} before, {doc['load_average_after'][0]:.2f} after  ",
             "Versions: " + ", ".join(f"{k} {v}" for k, v in m["versions"].items()), "",
             "Per step: median (p90) in us over every step of the alternating blocks, each peer from the same "
             "configurations towards the same waypoints; ratio = peer / fps-qp (< 1: the peer is faster). "
             "PlaCo runs in its own process (another Pinocchio): its ratio is across processes.", "",
             "| problem | " + " | ".join(PEER_ORDER) + " |", "|---|" + "---:|" * len(PEER_ORDER)]
    for r in doc["rows"]:
        cells = []
        for p in PEER_ORDER:
            s = r["step"].get(p)
            cells.append("-" if s is None else f"{s['median_us']:.0f} ({s['p90_us']:.0f})"
                         + ("" if p == "fps-qp" else f" x{s['ratio_to_fps_qp']:.2f}"))
        lines.append(f"| {r['problem']} | " + " | ".join(cells) + " |")
    lines += ["", "Whole path: median CPU time [ms] of following the planned path from the same start (the "
              "process's CPU time: on a loaded machine a path's wall time also counts the time the process "
              "waited for a core; both are in peers.json), iterations, CPU time per iteration, and the smallest "
              "clearance [mm] of each peer's trajectory on fps-qp's capsules (and on the peers' convex-hull "
              "meshes, by MuJoCo's distance).", "",
              "| problem | " + " | ".join(PEER_ORDER) + " |", "|---|" + "---:|" * len(PEER_ORDER)]
    for r in doc["rows"]:
        cells = []
        for p in PEER_ORDER:
            s = r["path"].get(p)
            if s is None:
                cells.append("-")
                continue
            txt = f"{s['median_cpu_s'] * 1e3:.1f} ms, {s['iterations']} it ({s['per_iteration_cpu_us']:.0f} us/it)"
            if s["reached"] < s["waypoints"]:
                txt += f", {s['reached']}/{s['waypoints']} wp"
            if s["min_clearance_m"] is not None:
                txt += f", {s['min_clearance_m'] * 1e3:.0f} mm"
            if s.get("min_mesh_clearance_m") is not None:
                txt += f" (meshes {s['min_mesh_clearance_m'] * 1e3:.0f} mm)"
            cells.append(txt)
        lines.append(f"| {r['problem']} | " + " | ".join(cells) + " |")
    lines += ["", "## Settings, and where the peers differ", "", *SETTINGS, ""]
    lines += ["", "MJCF for mink: MuJoCo's URDF importer on the same URDF (collision meshes, fingers fixed); tip pose "
              "against Pinocchio's at random configurations:", ""]
    for c in doc["tip_checks"]:
        lines.append(f"- {c['problem']}: max {c['max_position_m']:.1e} m, {c['max_rotation_rad']:.1e} rad "
                     f"({c['samples']} configurations)")
    for c in doc.get("placo_tip_checks", []):
        lines.append(f"- PlaCo's tip against fps-qp's, {c['problem']}: max {c['max_position_m']:.1e} m "
                     f"({c['samples']} step inputs)")
    lines.append("")
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
