"""Per step with self-collision avoidance on: fps-qp beside mink, on the Panda's SRDF pairs.

    PYTHONPATH=src .venv/bin/python benchmarks/self_collision_peers.py [--blocks 12] [--problem panda_spheres]

The problem is ``benchmarks/problems.py``'s (default ``panda_spheres``: the Panda, WLN on daqp
warm, hard joint box, the three spheres with fps-qp's dampers and mink's arm-sphere
CollisionAvoidanceLimit, as ``peers.py`` runs it); the step inputs are fps-qp's own loop's
configurations and the waypoints it tracked there. Four steppers tick from them in
alternating blocks (one pass each per block, the order rotating), medians and p90:

- **fps-qp**: ``Controller.step`` (``peer_steppers.FpsQpPeer``), and the same with
  ``controller.self_collision_avoidance: true``: a ``SelfCollisionDamper`` on the link-capsule
  pairs of ``fps_qp.self_collision.self_collision_pairs`` (the SRDF's pairs);
- **mink**: ``peer_steppers.MinkPeer`` (same position task, same joint box), and the same
  with one more ``CollisionAvoidanceLimit`` on the geoms of the same pairs (gain
  ``damper_gain``, minimum distance ``self_collision_distance``, detection distance
  ``self_collision_influence``).

Mapping (:func:`mink_self_pairs`): fps-qp's link ``i`` is the capsule of joint ``i``; the URDF
bodies it stands for are the bodies attached to that joint (``fps_qp.self_collision``'s
``_link_bodies``; the last link also carries the hand and the fingers). The MJCF that
``models.py`` converts from the same URDF keeps every body under its URDF name, so each
fps-qp pair ``(a, b)`` becomes every geom pair between a body of ``a`` and a body of ``b``
whose body pair the SRDF does not disable. Results: ``benchmarks/results/self_collision.json``
and ``.md``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
if str(HERE.parent / "src") not in sys.path:
    sys.path.insert(1, str(HERE.parent / "src"))

from peer_steppers import FpsQpPeer, MinkPeer  # noqa: E402
from peers import _head, _versions, stats, time_pass  # noqa: E402
from problems import build  # noqa: E402

COMMAND = "PYTHONPATH=src .venv/bin/python benchmarks/self_collision_peers.py"


def self_damper(controller):
    """The Controller's ``SelfCollisionDamper`` (its ``model`` holds the checked pairs)."""
    from fps_qp.limits import SelfCollisionDamper

    return next(limit for limit in controller.limits if isinstance(limit, SelfCollisionDamper))


def mink_self_pairs(model, robot, first, second) -> tuple[list, list[dict]]:
    """mink's geom groups for fps-qp's link pairs ``(first, second)``: one ``(geoms, geoms)``
    group per body pair the SRDF leaves enabled, and a description of the mapping."""
    import mujoco

    from fps_qp.self_collision import _link_bodies, find_srdf, srdf_disabled_pairs

    srdf = find_srdf(robot)
    disabled = srdf_disabled_pairs(srdf)[0] if srdf is not None else set()
    bodies = _link_bodies(robot)

    def geoms(body):
        bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, body)
        return [int(g) for g in np.flatnonzero(model.geom_bodyid == bid)] if bid >= 0 else []

    groups, described = [], []
    for a, b in zip(first.tolist(), second.tolist()):
        pairs = []
        for x in sorted(bodies[a]):
            for y in sorted(bodies[b]):
                gx, gy = geoms(x), geoms(y)
                if frozenset((x, y)) in disabled or not gx or not gy:
                    continue
                groups.append((gx, gy))
                pairs.append({"bodies": [x, y], "geom_pairs": len(gx) * len(gy)})
        described.append({"fps_qp_links": [a + 1, b + 1], "bodies": [sorted(bodies[a]), sorted(bodies[b])],
                          "mink_body_pairs": pairs})
    return groups, described


def steppers(prob):
    """The four steppers, and the pairs each side checks."""
    import mink

    on = dataclasses.replace(prob, config=prob.config.replace({"controller.self_collision_avoidance": True}))
    fps_off, fps_on = FpsQpPeer(prob), FpsQpPeer(on)
    damper = self_damper(fps_on.controller)
    pairs = damper.model
    mink_off, mink_on = MinkPeer(prob), MinkPeer(prob)
    groups, mapping = mink_self_pairs(mink_on.model, fps_on.controller.robot, pairs.first, pairs.second)
    c = on.c
    limit = mink.CollisionAvoidanceLimit(mink_on.model, groups, gain=c.damper_gain,
                                         minimum_distance_from_collisions=c.self_collision_distance,
                                         collision_detection_distance=c.self_collision_influence)
    mink_on.limits.append(limit)
    peers = {"fps-qp": fps_off, "fps-qp + self-collision": fps_on, "mink": mink_off,
             "mink + self-collision": mink_on}
    info = {"fps_qp_pairs": len(pairs), "fps_qp_pair_source": pairs.source,
            "fps_qp_link_pairs": [[int(a) + 1, int(b) + 1] for a, b in zip(pairs.first, pairs.second)],
            "mink_geom_pairs": len(limit.geom_id_pairs), "mapping": mapping,
            "safety_distance_m": c.self_collision_distance, "influence_m": c.self_collision_influence,
            "gain": c.damper_gain}
    return peers, info, limit


def clearances(prob, fps_on, mink_on, limit) -> dict:
    """Smallest self clearance [m] over the step inputs on each side's geometry (fps-qp's
    capsules, mink's convex-hull meshes), and the steps with a pair inside the influence."""
    import mujoco

    model = self_damper(fps_on.controller).model
    influence = prob.c.self_collision_influence
    robot = fps_on.controller.robot
    mj, data = mink_on.model, mujoco.MjData(mink_on.model)
    fromto = np.zeros(6)
    fps_min, mink_min, fps_near, mink_near = [], [], 0, 0
    for q in prob.qs:
        c = model.pairs(robot.state(q)).clearance
        fps_min.append(c.min())
        fps_near += bool((c < influence).any())
        data.qpos[:] = q
        mujoco.mj_kinematics(mj, data)
        d = [mujoco.mj_geomDistance(mj, data, a, b, 1.0, fromto) for a, b in limit.geom_id_pairs]
        mink_min.append(min(d))
        mink_near += bool(min(d) < influence)
    return {"fps_qp_min_clearance_m": float(min(fps_min)), "mink_min_distance_m": float(min(mink_min)),
            "fps_qp_steps_within_influence": int(fps_near), "mink_steps_within_influence": int(mink_near)}


def step_difference(off, on, prob) -> float:
    """Largest ``|q_next(on) - q_next(off)|`` [rad] over the step inputs."""
    return float(max(np.abs(np.asarray(on.step(q, t, 0.0)[0]) - np.asarray(off.step(q, t, 0.0)[0])).max()
                     for q, t in zip(prob.qs, prob.targets)))


def measure(prob, blocks: int, log) -> dict:
    peers, info, limit = steppers(prob)
    for peer in peers.values():
        time_pass(peer, _head(prob, 20))     # warm-up
    times = {name: [] for name in peers}
    order = list(peers)
    for b in range(blocks):
        for name in order[b % len(order):] + order[:b % len(order)]:
            times[name] += time_pass(peers[name], prob)
    rows = {name: stats(t) for name, t in times.items()}
    for side in ("fps-qp", "mink"):
        rows[f"{side} + self-collision"]["ratio_to_off"] = (rows[f"{side} + self-collision"]["median_us"]
                                                            / rows[side]["median_us"])
    for name, row in rows.items():
        row["ratio_to_fps_qp_same_setting"] = row["median_us"] / rows[
            "fps-qp + self-collision" if name.endswith("self-collision") else "fps-qp"]["median_us"]
        log(f"  {name:25s} {row['median_us']:8.1f} us (p90 {row['p90_us']:8.1f})")
    info.update(clearances(prob, peers["fps-qp + self-collision"], peers["mink + self-collision"], limit))
    info["fps_qp_step_change_rad"] = step_difference(peers["fps-qp"], peers["fps-qp + self-collision"], prob)
    info["mink_step_change_rad"] = step_difference(peers["mink"], peers["mink + self-collision"], prob)
    return {"problem": prob.name, "step_inputs": len(prob.qs), "blocks": blocks, "step": rows, "pairs": info}


def markdown(doc: dict) -> str:
    r, m = doc["result"], doc["machine"]
    p = r["pairs"]
    lines = ["# Self-collision avoidance per step: fps-qp and mink", "",
             f"`{doc['command']}`, {m['date']}, {m['cpu']} ({m['cores']} cores), load average "
             f"{doc['load_average_before'][0]:.2f} before, {doc['load_average_after'][0]:.2f} after; "
             + ", ".join(f"{k} {v}" for k, v in m["versions"].items()), "",
             f"Problem `{r['problem']}` (benchmarks/problems.py), {r['step_inputs']} step inputs (fps-qp's own loop's "
             f"configurations and waypoints), {r['blocks']} alternating blocks; per step [us], median (p90):", "",
             "| stepper | median | p90 | with / without | / fps-qp (same setting) |", "|---|---:|---:|---:|---:|"]
    for name, s in r["step"].items():
        ratio = f"{s['ratio_to_off']:.2f}" if "ratio_to_off" in s else "-"
        lines.append(f"| {name} | {s['median_us']:.0f} | {s['p90_us']:.0f} | {ratio} | "
                     f"{s['ratio_to_fps_qp_same_setting']:.2f} |")
    lines += ["", f"Pairs: fps-qp {p['fps_qp_pairs']} link-capsule pairs ({p['fps_qp_pair_source']}): links "
              + ", ".join(f"{a}-{b}" for a, b in p["fps_qp_link_pairs"])
              + f"; mink {p['mink_geom_pairs']} geom pairs (convex-hull meshes) after its own filter, one group per "
              "body pair of those links that the SRDF leaves enabled:", ""]
    for e in p["mapping"]:
        body_pairs = "; ".join(f"{x['bodies'][0]} / {x['bodies'][1]}" for x in e["mink_body_pairs"]) or "none"
        lines.append(f"- links {e['fps_qp_links'][0]} and {e['fps_qp_links'][1]}: {body_pairs}")
    lines += ["", f"Settings: gain {p['gain']}, safety (minimum) distance {p['safety_distance_m'] * 1e3:.0f} mm, "
              f"influence (detection) distance {p['influence_m'] * 1e3:.0f} mm on both sides. Over the step inputs: "
              f"smallest self clearance {p['fps_qp_min_clearance_m'] * 1e3:.0f} mm on fps-qp's capsules, "
              f"{p['mink_min_distance_m'] * 1e3:.0f} mm on mink's meshes; steps with a pair inside the influence: "
              f"fps-qp {p['fps_qp_steps_within_influence']}, mink {p['mink_steps_within_influence']}; largest change "
              f"of q_next when the constraint is on: fps-qp {p['fps_qp_step_change_rad']:.1e} rad, "
              f"mink {p['mink_step_change_rad']:.1e} rad.", ""]
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--problem", default="panda_spheres", help="a problem of benchmarks/problems.py (a Panda)")
    ap.add_argument("--blocks", type=int, default=12, help="alternating blocks of per-step passes")
    ap.add_argument("--steps", type=int, default=1000, help="step inputs at most")
    ap.add_argument("--out", default=str(HERE / "results"))
    args = ap.parse_args(argv)
    import warnings

    warnings.filterwarnings("ignore")
    from run import machine_info

    log = lambda msg: print(msg, flush=True)  # noqa: E731
    load_before = os.getloadavg()
    info = machine_info()
    info["versions"].update(_versions())
    t0 = time.time()
    result = measure(build(args.problem, args.steps), args.blocks, log)
    doc = {"machine": info, "load_average_before": load_before, "load_average_after": os.getloadavg(),
           "duration_s": time.time() - t0, "command": COMMAND, "result": result}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "self_collision.json").write_text(json.dumps(doc, indent=2) + "\n")
    (out / "self_collision.md").write_text(markdown(doc))
    log(f"wrote {out / 'self_collision.json'} and self_collision.md ({time.time() - t0:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
