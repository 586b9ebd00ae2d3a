"""How punctual ``fps-qp live`` is: ticks late by more than 5 ms at 50 Hz, with a moving target.

Not part of ``make test`` (timing belongs here, not in tests). For each case a
:class:`fps_qp.viz.live.LiveSession` (the code ``fps-qp live`` runs) serves its scene while
a second thread moves the target gizmo around a circle through the server, as a browser
drag does, 30 times a second; the loop ticks at ``--rate`` for ``--seconds`` and logs every
tick (when due, when started, compute time). Cases: the Panda among spheres
(experiments/panda_spheres.yaml) and the 5-link arm (case_study_2.yaml), each ``--repeat``
times, then the 5-link arm against the virtual AX-12 rig in closed loop.

    .venv/bin/python benchmarks/live_timing.py [--seconds 30] [--rate 50] [--repeat 2] [--out DIR]

Last, the same schedule with no work per tick (``null_loop``): how late this machine starts
a sleeping Python loop's ticks at all, under the load of the moment.

Writes ``DIR/<case>_<k>.csv`` (the tick logs) and ``DIR/summary.json``; prints one line per run.
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import sys
import threading
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
#: (case, config, centre of the target's circle [m], its radius [m], its plane's two axes)
CASES = [
    ("panda_spheres", "experiments/panda_spheres.yaml", (0.35, 0.0, 0.50), 0.08, (0, 1)),
    ("case_study_2", "experiments/case_study_2.yaml", (0.27, 0.02, 0.0), 0.03, (0, 1)),
]
CIRCLE_PERIOD_S = 6.0
DRAG_HZ = 30.0


def drag_in_circles(session, centre, radius, axes, stop: threading.Event) -> None:
    """Move the gizmo around the circle, DRAG_HZ times a second, until ``stop``."""
    centre = np.asarray(centre, dtype=float)
    start = time.perf_counter()
    while not stop.wait(1.0 / DRAG_HZ):
        angle = 2 * math.pi * (time.perf_counter() - start) / CIRCLE_PERIOD_S
        where = centre.copy()
        where[axes[0]] += radius * math.cos(angle)
        where[axes[1]] += radius * math.sin(angle)
        session.move_target(where)


def one_run(config_path: str, centre, radius, axes, seconds: float, rate: float, log: Path, rig: bool) -> dict:
    from fps_qp.config import load_config
    from fps_qp.viz.live import LiveSession

    config = load_config(ROOT / config_path)
    virtual = None
    rig_config = None
    if rig:
        from fps_qp.rig.config import rig_config_from_mapping
        from fps_qp.rig.virtual import VirtualRig

        virtual = VirtualRig((1, 2, 3, 4, 5))
        virtual.start()
        rig_config = rig_config_from_mapping({"port": virtual.device_path, "return_delay_us": 0})
    session = LiveSession(config, port=0, rate_hz=rate, rig=rig_config, tick_log=log)
    session.move_target(np.asarray(centre) + radius * np.eye(3)[axes[0]])   # the circle's start
    stop = threading.Event()
    dragger = threading.Thread(target=drag_in_circles, args=(session, centre, radius, axes, stop), daemon=True)
    try:
        dragger.start()
        summary = session.run(duration_s=seconds)
    finally:
        stop.set()
        dragger.join()
        session.close()
        if virtual is not None:
            virtual.stop()
    late = session.log.lateness
    compute = np.asarray(session.log.compute)
    error = np.asarray(session.log.error)
    return {"ticks": summary.ticks, "duration_s": round(summary.duration_s, 3),
            "late_fraction_5ms": summary.late_fraction, "late_ticks_5ms": int(np.sum(late > 0.005)),
            "lateness_ms_median": round(float(np.median(late)) * 1e3, 3),
            "lateness_ms_p99": round(float(np.percentile(late, 99)) * 1e3, 3),
            "lateness_ms_max": round(float(late.max()) * 1e3, 3),
            "compute_ms_median": round(float(np.median(compute)) * 1e3, 3),
            "compute_ms_p99": round(float(np.percentile(compute, 99)) * 1e3, 3),
            "tracking_error_mm_median": round(float(np.median(error[len(error) // 5:])) * 1e3, 2),
            "fault_ticks": summary.faults, "rig": summary.rig, "stopped": summary.stopped, "log": log.name}


def null_loop(seconds: float, rate: float) -> dict:
    """The same schedule with nothing to do per tick, run beside the cases: how late this
    machine (its load, its scheduler) starts a sleeping Python loop's ticks anyway."""
    period, late = 1.0 / rate, []
    start = time.perf_counter()
    due = start
    while due - start < seconds:
        now = time.perf_counter()
        if now < due:
            time.sleep(due - now)
            now = time.perf_counter()
        elif now - due > period:
            due = now
        late.append(now - due)
        due += period
    late = np.asarray(late)
    return {"case": "null_loop", "run": 1, "ticks": len(late), "late_fraction_5ms": float(np.mean(late > 0.005)),
            "late_ticks_5ms": int(np.sum(late > 0.005)), "lateness_ms_p99": round(float(np.percentile(late, 99)) * 1e3, 3),
            "lateness_ms_max": round(float(late.max()) * 1e3, 3)}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=30.0, help="length of each run [s]")
    parser.add_argument("--rate", type=float, default=50.0, help="control rate [Hz]")
    parser.add_argument("--repeat", type=int, default=2, help="runs of each case without the rig")
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "live_timing"), help="output folder")
    parser.add_argument("--no-rig", action="store_true", help="skip the closed loop on the virtual rig")
    parser.add_argument("--rig-only", action="store_true", help="only the closed loop on the virtual rig")
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    runs = []
    plan = [(name, cfg, c, r, a, k, False) for k in range(0 if args.rig_only else args.repeat)
            for name, cfg, c, r, a in CASES]
    if not args.no_rig:
        name, cfg, c, r, a = CASES[1]
        plan.append((name + "_virtual_rig", cfg, c, r, a, 0, True))
    for name, cfg, centre, radius, axes, k, rig in plan:
        result = one_run(cfg, centre, radius, axes, args.seconds, args.rate, out / f"{name}_{k + 1}.csv", rig)
        result.update(case=name, run=k + 1)
        runs.append(result)
        print(f"{name} run {k + 1}: {result['ticks']} ticks in {result['duration_s']} s, "
              f"{result['late_fraction_5ms']:.2%} late by > 5 ms ({result['late_ticks_5ms']} ticks), lateness median "
              f"{result['lateness_ms_median']} ms / p99 {result['lateness_ms_p99']} ms / max {result['lateness_ms_max']} ms, "
              f"compute median {result['compute_ms_median']} ms, tracking error median "
              f"{result['tracking_error_mm_median']} mm, {result['fault_ticks']} fault tick(s)"
              + (f"; {result['rig']}" if result["rig"] else ""), flush=True)
    baseline = null_loop(args.seconds, args.rate)
    runs.append(baseline)
    print(f"null loop (no Controller, no viewer): {baseline['late_fraction_5ms']:.2%} late by > 5 ms "
          f"({baseline['late_ticks_5ms']} of {baseline['ticks']} ticks), p99 {baseline['lateness_ms_p99']} ms, "
          f"max {baseline['lateness_ms_max']} ms", flush=True)
    with open("/proc/loadavg") as fh:
        load = fh.read().split()[:3]
    summary = {"rate_hz": args.rate, "seconds": args.seconds, "machine": platform.platform(),
               "load_average_at_end": load, "runs": runs}
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
