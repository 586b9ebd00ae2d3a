"""Before/after timings measured side by side: two fps_qp trees, alternating runs.

    PYTHONPATH=src python benchmarks/compare.py --before /path/to/old/src [--rounds 5]

Each round runs case studies 1-2 (the paper profile, gain 1, closed form, and daqp with
hard bounds) once in a fresh process per tree, the trees alternating, so that the
machine's noise hits both alike; the medians over rounds go to
``benchmarks/results/compare.json``. ``--before`` is a directory holding an ``fps_qp``
package (for example a copy of ``src/`` from an earlier commit).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent

CASES = [
    ("case_study_2", "paper profile, closed form",
     ["controller.gain=1", "controller.solver=closed-form", "controller.hard_joint_limits=false"]),
    ("case_study_2", "paper profile, daqp + bounds", ["controller.gain=1"]),
    ("case_study_1", "paper profile, closed form",
     ["controller.gain=1", "controller.solver=closed-form", "controller.hard_joint_limits=false"]),
    ("case_study_2", "K = 10 profile, closed form",
     ["controller.solver=closed-form", "controller.hard_joint_limits=false"]),
]

CHILD = r"""
import json, sys, time
import fps_qp
case, overrides = sys.argv[1], sys.argv[2:]
cfg = fps_qp.load_config(case, overrides)
res = fps_qp.run(cfg)
print(json.dumps({"iterations": res.iterations, "loop_s": res.wall_time_s, "status": res.status,
                  "final_q": [float(v) for v in res.trajectory_q[-1]]}))
"""


def run_once(src: str, case: str, overrides: list[str]) -> dict:
    env = dict(os.environ, PYTHONPATH=str(Path(src).resolve()))
    out = subprocess.run([sys.executable, "-c", CHILD, str(ROOT / "experiments" / f"{case}.yaml"), *overrides],
                         env=env, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--before", required=True, help="directory holding the old fps_qp package")
    ap.add_argument("--after", default=str(ROOT / "src"), help="directory holding the new fps_qp package")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--out", default=str(HERE / "results" / "compare.json"))
    args = ap.parse_args(argv)
    rows = []
    for case, label, overrides in CASES:
        runs = {"before": [], "after": []}
        for _ in range(args.rounds):
            for which in ("before", "after"):
                runs[which].append(run_once(getattr(args, which), case, overrides))
        med = {w: sorted(r["loop_s"] for r in runs[w])[len(runs[w]) // 2] for w in runs}
        it = {w: runs[w][0]["iterations"] for w in runs}
        same = runs["before"][0]["final_q"] == runs["after"][0]["final_q"]
        row = {"case": case, "profile": label, "iterations_before": it["before"], "iterations_after": it["after"],
               "loop_s_before": med["before"], "loop_s_after": med["after"],
               "per_iteration_us_before": med["before"] / it["before"] * 1e6,
               "per_iteration_us_after": med["after"] / it["after"] * 1e6,
               "speedup": med["before"] / med["after"], "final_q_bitwise_equal": same}
        rows.append(row)
        print(f"{case} [{label}]: {it['before']} -> {it['after']} it, "
              f"{row['per_iteration_us_before']:.1f} -> {row['per_iteration_us_after']:.1f} us/it "
              f"(x{row['speedup']:.2f}), final q identical: {same}", flush=True)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps({"rounds": args.rounds, "rows": rows}, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
