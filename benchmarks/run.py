"""fps-qp benchmark suite: per-step latency, profile breakdown, Pink, case studies.

Not part of the test suite (timing belongs here, not in tests). One command::

    PYTHONPATH=src python benchmarks/run.py            # full: 10,000 steps per cell
    PYTHONPATH=src python benchmarks/run.py --quick    # 1,000 steps per cell, smaller grid

Writes ``benchmarks/results/*.json`` and ``benchmarks/results/README.md``. Every figure
of one run is measured in the same process, side by side, so ratios are meaningful on a
shared, noisy machine even where absolute times drift.

``--src DIR`` imports ``fps_qp`` from another tree (for before/after comparisons, see
``benchmarks/compare.py``); ``--only step,profile,pink,cases`` runs a subset.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent


def _import(src: str | None):
    if src:
        sys.path.insert(0, str(Path(src).resolve()))
    elif str(ROOT / "src") not in sys.path:
        sys.path.insert(0, str(ROOT / "src"))
    import fps_qp  # noqa: F401
    return fps_qp


# -- one benchmark cell ---------------------------------------------------------------------

LINK_LENGTH_TOTAL = 0.335  # the paper's 5 x 67 mm arm; every arm has the same reach


def make_case(links: int, obstacles: int, method: str, solver: str, hard: bool, seed: int = 0):
    """A config of the runner for this cell, plus the configurations the steps visit.

    ``solver`` may end in ``+warm``: the backend's warm path (see :class:`Stepper`).
    """
    from fps_qp.config import config_from_dict

    solver = solver.removesuffix("+warm")

    rng = np.random.default_rng(seed)
    reach = LINK_LENGTH_TOTAL
    # Obstacles spread over the upper half-plane of the workspace, small enough to leave room.
    ang = rng.uniform(0.1, np.pi - 0.1, obstacles)
    rad = rng.uniform(0.3, 0.9, obstacles) * reach
    obs = [{"center": [float(r * np.cos(a)), float(r * np.sin(a))], "radius": 0.008}
           for r, a in zip(rad, ang)]
    doc = {
        "robot": {"planar_chain": {"links": links, "link_length": reach / links, "joint_limit_deg": 100.0}},
        "scene": {"goal": [0.002, 0.14], "obstacles": obs, "obstacle_influence": 0.02},
        # gain pinned: the committed tables' profile (the default before K = 0.5/dt)
        "controller": {"method": method, "solver": solver, "hard_joint_limits": hard, "gain": 10.0},
    }
    config = config_from_dict(doc)
    # Configurations: a smooth random walk from a curled start (bent 60% of the limit range
    # in total), as a loop would visit; cycled through by the timed steps.
    base = np.full(links, np.radians(150.0) / links)
    walk = np.cumsum(rng.normal(0, 0.01, (256, links)), axis=0)
    qs = np.clip(base + walk, np.radians(-99), np.radians(99))
    return config, qs


class Stepper:
    """One tick of the ``Controller`` (what one iteration of ``run_loop`` does), timed as a
    whole or by phase."""

    def __init__(self, config, target=None, warm: bool = False):
        import fps_qp

        self.controller = fps_qp.Controller.from_config(config)
        method = self.controller.method
        if warm:
            import dataclasses
            method.profile = dataclasses.replace(method.profile, warm=True)
        self.dt = config.controller.dt
        if target is not None:
            self.controller.set_target(target)

    def step(self, q):
        """One tick from ``q``; returns the configuration to tick from next: ``q_next``, as a
        control loop would (its kinematics are then reused), or None after a fault or a reach
        (the caller restarts from its own list)."""
        step = self.controller.step(q, self.dt)
        return step.q_next if step.moved and step.fault is None and not step.reached else None

    def phases(self, q):
        """Per-phase times [s] of one tick: kinematics, geometry, checks, assembly, solve."""
        from fps_qp.faults import configuration_faults
        from fps_qp.methods.wln import WeightedLeastNorm
        from fps_qp.tasks import Tick, assemble_objective

        c = self.controller
        pc = time.perf_counter
        t0 = pc()
        state = c.robot.state(q)
        t1 = pc()
        pairs = c.obstacle_pairs(state)
        t2 = pc()
        configuration_faults(c.robot, state, pairs, c.self_collision)
        t3 = pc()
        tick = Tick(state, pairs, self.dt)
        if isinstance(c.method, WeightedLeastNorm):   # it assembles the objective; GGPM/CLIK do not
            assemble_objective(c.tasks, tick)
        t4 = pc()
        c.method.step(tick, c.tasks, c.limits)
        t5 = pc()
        # method.step assembles again and solves: its solve share is the step minus the objective.
        return t1 - t0, t2 - t1, t3 - t2, t4 - t3, max((t5 - t4) - (t4 - t3), 0.0)


def time_steps(stepper: Stepper, qs: np.ndarray, steps: int, warmup: int = 50) -> np.ndarray:
    """Per-step wall times [s] of ``steps`` ticks (after ``warmup`` untimed ones), each from
    the last tick's ``q_next`` (restarting from the next of ``qs`` after a fault or a reach)."""
    for k in range(min(warmup, steps)):
        stepper.step(qs[k % len(qs)])
    out = np.empty(steps)
    pc = time.perf_counter
    m = len(qs)
    q = qs[0]
    for k in range(steps):
        t = pc()
        q_next = stepper.step(q)
        out[k] = pc() - t
        q = q_next if q_next is not None else qs[(k + 1) % m]
    return out


def stats(times: np.ndarray) -> dict:
    return {"median_us": float(np.median(times) * 1e6), "p95_us": float(np.percentile(times, 95) * 1e6),
            "steps": int(times.size)}


# -- sections -------------------------------------------------------------------------------

def warm_backends() -> list[str]:
    """Backends with a warm path in the imported tree (none before it had one)."""
    try:
        from fps_qp.methods.warm import WARM_BACKENDS
    except ImportError:
        return []
    return sorted(WARM_BACKENDS)


def method_cells(solvers: list[str]) -> list[tuple[str, str, bool]]:
    cells = [("wln", "closed-form", False)]
    warm = warm_backends()
    for s in solvers:
        cells += [("wln", s, False), ("wln", s, True)]
        if s in warm:
            cells += [("wln", s + "+warm", False), ("wln", s + "+warm", True)]
    cells += [("fps", "closed-form", False)]
    if "daqp" in solvers:
        cells += [("fps", "daqp", True)]
        if "daqp" in warm:
            cells += [("fps", "daqp+warm", True)]
    cells += [("ggpm", "closed-form", False), ("clik", "closed-form", False)]
    return cells


def section_steps(links_list, obstacles_list, solvers, steps, log, chunk: int = 250) -> list[dict]:
    """Every cell's per-step times, the cells interleaved in chunks of ``chunk`` steps.

    Round-robin over the cells rather than one cell after the other, so that a burst of
    load on the shared machine spreads over all the cells instead of skewing a few.
    """
    cells = []
    for links in links_list:
        for k in obstacles_list:
            for method, solver, hard in method_cells(solvers):
                config, qs = make_case(links, k, method, solver, hard)
                key = {"links": links, "obstacles": k, "method": method, "solver": solver, "hard_bounds": hard}
                n_steps = steps if not (solver.startswith("osqp") and links >= 50) else max(steps // 10, 200)
                try:
                    stepper = Stepper(config, warm=solver.endswith("+warm"))
                    time_steps(stepper, qs, 50)   # warm-up (and a first failure, if any)
                except Exception as err:  # noqa: BLE001: a backend failing is a result, not a crash
                    cells.append({"key": key, "error": f"{type(err).__name__}: {err}"})
                    continue
                cells.append({"key": key, "stepper": stepper, "qs": qs, "left": n_steps, "times": []})
    log(f"  {len(cells)} cells, {steps} steps each, interleaved in chunks of {chunk}")
    while any(c.get("left", 0) > 0 for c in cells):
        for c in cells:
            if c.get("left", 0) <= 0:
                continue
            n = min(chunk, c["left"])
            try:
                c["times"].append(time_steps(c["stepper"], c["qs"], n, warmup=0))
            except Exception as err:  # noqa: BLE001
                c["error"] = f"{type(err).__name__}: {err}"
                c["left"] = 0
                continue
            c["left"] -= n
    rows = []
    for c in cells:
        key = c["key"]
        tag = (f"  {key['links']:3d} links {key['obstacles']:2d} obs {key['method']:5s} {key['solver']:12s} "
               f"hard={key['hard_bounds']!s:5s}")
        if "error" in c:
            rows.append({**key, "error": c["error"]})
            log(f"{tag}  FAILED {c['error']}")
            continue
        row = {**key, **stats(np.concatenate(c["times"]))}
        rows.append(row)
        log(f"{tag}  median {row['median_us']:8.1f} us  p95 {row['p95_us']:8.1f} us")
    return rows


def section_profile(links_list, steps, log) -> list[dict]:
    rows = []
    for links in links_list:
        cells = [("wln", "closed-form", False), ("wln", "daqp", True)]
        if "daqp" in warm_backends():
            cells.append(("wln", "daqp+warm", True))
        for method, solver, hard in cells:
            config, qs = make_case(links, 5, method, solver, hard)
            st = Stepper(config, warm=solver.endswith("+warm"))
            for k in range(50):
                st.phases(qs[k % len(qs)])
            acc = np.array([st.phases(qs[k % len(qs)]) for k in range(steps)])
            med = np.median(acc, axis=0) * 1e6
            row = {"links": links, "obstacles": 5, "method": method, "solver": solver, "hard_bounds": hard,
                   **{name: float(v) for name, v in zip(
                       ("kinematics_us", "geometry_us", "checks_us", "assembly_us", "solve_us"), med)}}
            rows.append(row)
            log(f"  profile {links:3d} links {solver:12s}: " + ", ".join(
                f"{k[:-3]} {v:.1f}" for k, v in row.items() if k.endswith("_us")))
    return rows


def section_pink(links_list, steps, log) -> list[dict]:
    try:
        import pink
        import pinocchio as pin
        from pink.limits import ConfigurationLimit
        from pink.tasks import FrameTask, PostureTask
    except ImportError:
        log("  pink not installed (pip install pin-pink): skipped")
        return []
    rows = []
    for links in links_list:
        config, qs = make_case(links, 0, "wln", "daqp", True)
        warm = "daqp" in warm_backends()
        ours = Stepper(config, warm=warm)
        model = ours.controller.robot.model
        data = model.createData()
        tip = FrameTask("tip", position_cost=1.0, orientation_cost=0.0)
        tip.set_target(pin.SE3(np.eye(3), np.array([0.002, 0.14, 0.0])))
        posture = PostureTask(cost=1e-3)
        posture.set_target(qs[0])
        limits = [ConfigurationLimit(model)]
        dt = ours.dt

        def pink_step(q):
            configuration = pink.Configuration(model, data, q, copy_data=False)
            return pink.solve_ik(configuration, [tip, posture], dt, solver="daqp", limits=limits)

        for k in range(50):
            pink_step(qs[k % len(qs)])
            ours.step(qs[k % len(qs)])
        # Interleave the two so that machine noise hits both alike.
        t_ours = np.empty(steps)
        t_pink = np.empty(steps)
        pc = time.perf_counter
        q = qs[0]
        for k in range(steps):       # both tick from the same q: fps-qp's own q_next, as in a loop
            t = pc()
            q_next = ours.step(q)
            t_ours[k] = pc() - t
            t = pc()
            pink_step(q)
            t_pink[k] = pc() - t
            q = q_next if q_next is not None else qs[(k + 1) % len(qs)]
        row = {"links": links, "obstacles": 0, "ours": stats(t_ours), "pink": stats(t_pink),
               "ratio_median": float(np.median(t_ours) / np.median(t_pink)),
               "ours_solver": "daqp+warm" if warm else "daqp",
               "pink_version": getattr(pink, "__version__", "?")}
        rows.append(row)
        log(f"  pink {links:3d} links: ours {row['ours']['median_us']:.1f} us, pink {row['pink']['median_us']:.1f} us,"
            f" ratio {row['ratio_median']:.2f}")
    return rows


def section_cases(log) -> list[dict]:
    import fps_qp

    rows = []
    variants = [
        ("paper profile, closed form", {"controller.gain": 1, "controller.solver": "closed-form",
                                        "controller.hard_joint_limits": False}),
        ("K = 10 profile, closed form", {"controller.solver": "closed-form", "controller.hard_joint_limits": False}),
        ("paper profile, daqp + bounds", {"controller.gain": 1}),
        ("K = 10 profile, daqp + bounds", {}),
    ]
    for case in ("case_study_1", "case_study_2"):
        for label, overrides in variants:
            cfg = fps_qp.load_config(ROOT / "experiments" / f"{case}.yaml", dict(overrides))
            t = time.perf_counter()
            res = fps_qp.run(cfg)
            total = time.perf_counter() - t
            per_wp = np.asarray(res.iterations_per_waypoint, dtype=float)
            row = {"case": case, "profile": label, "gain": cfg.controller.gain, "dt": cfg.controller.dt,
                   "solver": res.solver, "status": res.status, "iterations": res.iterations,
                   "waypoints": res.waypoints, "loop_time_s": res.wall_time_s, "run_time_s": total,
                   "per_iteration_us": res.wall_time_s / max(res.iterations, 1) * 1e6,
                   "iterations_per_waypoint_median": float(np.median(per_wp)) if per_wp.size else None,
                   "iterations_per_waypoint_max": float(per_wp.max()) if per_wp.size else None,
                   "final_error_mm": res.final_error_m * 1000}
            rows.append(row)
            log(f"  {case} [{label}]: {res.status}, {res.iterations} it, loop {res.wall_time_s:.3f} s,"
                f" {row['per_iteration_us']:.1f} us/it")
    return rows


def machine_info() -> dict:
    cpu = "?"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    versions = {}
    for mod in ("numpy", "pinocchio", "qpsolvers", "daqp", "osqp", "proxsuite", "quadprog", "clarabel",
                "pink", "numba"):
        try:
            m = __import__(mod)
            versions[mod] = str(getattr(m, "__version__", "installed"))
        except Exception:  # noqa: BLE001
            pass
    return {"cpu": cpu, "cores": os.cpu_count(), "python": platform.python_version(),
            "platform": platform.platform(), "versions": versions,
            "date": time.strftime("%Y-%m-%d %H:%M:%S %Z")}


def slope(rows: list[dict], method: str, solver: str, hard: bool, obstacles: int) -> dict | None:
    pts = sorted((r["links"], r["median_us"]) for r in rows if "median_us" in r and r["method"] == method
                 and r["solver"] == solver and r["hard_bounds"] == hard and r["obstacles"] == obstacles)
    if len(pts) < 2:
        return None
    x, y = np.array(pts, dtype=float).T
    b, a = np.polyfit(x, y, 1)
    return {"us_per_link": float(b), "intercept_us": float(a),
            "ratio_last_first": float(y[-1] / y[0]), "links_ratio": float(x[-1] / x[0])}


# -- report ---------------------------------------------------------------------------------

def write_readme(out: Path, info: dict, doc: dict, command: str) -> None:
    lines = ["# fps-qp benchmark results", "",
             f"Command: `{command}`  ", f"Machine: {info['cpu']} ({info['cores']} cores), Python {info['python']}, "
             f"{info['date']}  ",
             "Versions: " + ", ".join(f"{k} {v}" for k, v in info["versions"].items()), "",
             "Times are per step (one loop iteration: kinematics, obstacle pairs, collision checks, "
             "assembly, solve), median and p95 in microseconds, all measured in one process run.", ""]
    steps = doc.get("steps") or []
    if steps:
        lines += ["## Per-step latency", "",
                  "| links | obstacles | method | solver | hard bounds | median [us] | p95 [us] |",
                  "|---:|---:|---|---|---|---:|---:|"]
        for r in steps:
            if "median_us" in r:
                lines.append(f"| {r['links']} | {r['obstacles']} | {r['method']} | {r['solver']} | "
                             f"{'yes' if r['hard_bounds'] else 'no'} | {r['median_us']:.1f} | {r['p95_us']:.1f} |")
            else:
                lines.append(f"| {r['links']} | {r['obstacles']} | {r['method']} | {r['solver']} | "
                             f"{'yes' if r['hard_bounds'] else 'no'} | failed | {r['error'][:40]} |")
        lines.append("")
        sl = doc.get("slopes") or {}
        if sl:
            lines += ["Cost against links (5 obstacles, linear fit of the medians):", ""]
            for k, v in sl.items():
                if v:
                    lines.append(f"- {k}: {v['us_per_link']:.2f} us/link (intercept {v['intercept_us']:.1f} us); "
                                 f"x{v['ratio_last_first']:.2f} for x{v['links_ratio']:.0f} links")
            lines.append("")
    prof = doc.get("profile") or []
    if prof:
        lines += ["## Where the time goes (median per phase, 5 obstacles)", "",
                  "| links | solver | kinematics | geometry | checks | assembly | solve |",
                  "|---:|---|---:|---:|---:|---:|---:|"]
        for r in prof:
            lines.append(f"| {r['links']} | {r['solver']}{' + bounds' if r['hard_bounds'] else ''} | "
                         f"{r['kinematics_us']:.1f} | {r['geometry_us']:.1f} | {r['checks_us']:.1f} | "
                         f"{r['assembly_us']:.1f} | {r['solve_us']:.1f} |")
        lines.append("")
    pink_rows = doc.get("pink") or []
    if pink_rows:
        lines += ["## Against Pink (same arm, same process, interleaved steps)", "",
                  "Pink: FrameTask on the tip (position only), PostureTask, ConfigurationLimit, daqp. "
                  "fps-qp: the full step (all four tasks, collision checks) as a QP on daqp with hard "
                  "joint bounds, no obstacles.", "",
                  "| links | fps-qp median [us] | Pink median [us] | ratio |", "|---:|---:|---:|---:|"]
        for r in pink_rows:
            lines.append(f"| {r['links']} | {r['ours']['median_us']:.1f} | {r['pink']['median_us']:.1f} | "
                         f"{r['ratio_median']:.2f} |")
        lines.append("")
    cases = doc.get("cases") or []
    if cases:
        lines += ["## Case studies (whole run)", "",
                  "| case | profile | gain | status | iterations | it/waypoint (median, max) | loop [s] | per iteration [us] |",
                  "|---|---|---:|---|---:|---|---:|---:|"]
        for r in cases:
            lines.append(f"| {r['case']} | {r['profile']} | {r['gain']:g} | {r['status']} | {r['iterations']} | "
                         f"{r['iterations_per_waypoint_median']:.0f}, {r['iterations_per_waypoint_max']:.0f} | "
                         f"{r['loop_time_s']:.3f} | {r['per_iteration_us']:.1f} |")
        lines.append("")
    (out / "README.md").write_text("\n".join(lines))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="1,000 steps per cell and a smaller grid")
    ap.add_argument("--steps", type=int, default=None, help="steps per cell (default 10,000; 1,000 with --quick)")
    ap.add_argument("--only", default="step,profile,pink,cases", help="comma-separated sections")
    ap.add_argument("--src", default=None, help="import fps_qp from this directory instead of ./src")
    ap.add_argument("--out", default=str(HERE / "results"), help="output directory")
    ap.add_argument("--no-readme", action="store_true", help="write the JSON only")
    args = ap.parse_args(argv)
    import warnings
    warnings.filterwarnings("ignore")   # qpsolvers' dense-to-sparse notes for OSQP, once per cell
    _import(args.src)
    import qpsolvers

    steps = args.steps or (1000 if args.quick else 10_000)
    sections = set(args.only.split(","))
    solvers = sorted(qpsolvers.available_solvers)
    links_list = [5, 20] if args.quick else [5, 10, 20, 50]
    obstacles_list = [0, 5] if args.quick else [0, 5, 20]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    def log(msg: str) -> None:
        print(msg, flush=True)

    info = machine_info()
    doc: dict = {"machine": info, "steps_per_cell": steps, "quick": args.quick}
    if "step" in sections:
        log("per-step latency")
        doc["steps"] = section_steps(links_list, obstacles_list, solvers, steps, log)
        doc["slopes"] = {f"{m}/{s}{' + bounds' if h else ''}": slope(doc["steps"], m, s, h, 5)
                         for m, s, h in [("wln", "closed-form", False), ("wln", "daqp", True),
                                         ("wln", "daqp+warm", True)]}
    if "profile" in sections:
        log("profile breakdown")
        doc["profile"] = section_profile(links_list, max(steps // 5, 200), log)
    if "pink" in sections:
        log("pink comparison")
        doc["pink"] = section_pink(links_list, max(steps // 2, 500), log)
    if "cases" in sections:
        log("case studies")
        doc["cases"] = section_cases(log)
    for key in ("steps", "profile", "pink", "cases"):
        if key in doc:
            (out / f"{key}.json").write_text(json.dumps({"machine": info, "rows": doc[key],
                                                         **({"slopes": doc["slopes"]} if key == "steps" else {})},
                                                        indent=2) + "\n")
    (out / "machine.json").write_text(json.dumps(info, indent=2) + "\n")
    if not args.no_readme:
        cmd = "PYTHONPATH=src python benchmarks/run.py" + (" --quick" if args.quick else "")
        write_readme(out, info, doc, cmd)
    return 0


if __name__ == "__main__":
    sys.exit(main())
