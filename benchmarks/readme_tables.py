"""Print the README performance section's peer and solve-rate tables from the committed results.

    python benchmarks/readme_tables.py    # after peers.py and solve_rate.py; paste over the README's tables

Reads ``benchmarks/results/peers.json`` and ``solve_rate.json``; prints markdown.
"""

from __future__ import annotations

import json
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results"
PEERS = ["fps-qp", "reference loop", "Pink", "mink", "PlaCo"]
LABELS = {"planar5": "planar, 5 links", "planar20": "planar, 20 links", "planar50": "planar, 50 links",
          "panda": "Panda", "panda_spheres": "Panda, 3 spheres", "ur5": "UR5", "ur5_spheres": "UR5, 3 spheres",
          "case_study_1": "case study 1", "case_study_2": "case study 2"}


def _machine(doc: dict) -> str:
    m = doc["machine"]
    return (f"{m['cpu']}, {m['cores']} cores shared with other work, {m['date']}, load average "
            f"{doc['load_average_before'][0]:.1f}-{doc['load_average_after'][0]:.1f}")


def peers_table(doc: dict) -> list[str]:
    head = "| problem | " + " | ".join(PEERS) + " |"
    rule = "|---|" + "---:|" * len(PEERS)
    lines = [f"Per step, median [us] (peer / fps-qp) ({_machine(doc)}; `{doc['command']}`):", "", head, rule]
    for r in doc["rows"]:
        cells = []
        for p in PEERS:
            s = r["step"].get(p)
            cells.append("-" if s is None else f"{s['median_us']:.0f}"
                         + ("" if p == "fps-qp" else f" (x{s['ratio_to_fps_qp']:.2f})"))
        lines.append(f"| {LABELS.get(r['problem'], r['problem'])} | " + " | ".join(cells) + " |")
    lines += ["", "Whole path, CPU time [ms] and iterations (same run):", "", head, rule]
    for r in doc["rows"]:
        cells = []
        for p in PEERS:
            w = r["path"].get(p)
            cells.append("-" if w is None else f"{w['median_cpu_s'] * 1e3:.0f}, {w['iterations']} it")
        lines.append(f"| {LABELS.get(r['problem'], r['problem'])} | " + " | ".join(cells) + " |")
    return lines


def solve_rate_table(doc: dict) -> list[str]:
    solvers = list(dict.fromkeys(r["solver"] for r in doc["rows"]))
    lines = [f"Solved (median ticks, median ms to converge) of {doc['targets_per_arm']} random reachable targets "
             f"per arm, {doc['tolerance_m'] * 1e3:g} mm / {doc['orientation_tolerance_deg']:g} deg, cap "
             f"{doc['tick_cap']} ticks ({_machine(doc)}; `{doc['command']}`):", "",
             "| arm | task | " + " | ".join(solvers) + " |", "|---|---|" + "---:|" * len(solvers)]
    keys = list(dict.fromkeys((r["arm"], r["joints"], r["task"]) for r in doc["rows"]))
    for arm, joints, task in keys:
        cells = []
        for s in solvers:
            r = next((x for x in doc["rows"] if (x["arm"], x["task"], x["solver"]) == (arm, task, s)), None)
            if r is None or r["median_ticks"] is None:
                cells.append("-" if r is None else f"{r['success_rate'] * 100:.1f} %")
                continue
            cells.append(f"{r['success_rate'] * 100:.1f} % ({r['median_ticks']:.0f}, {r['median_ms']:.1f} ms)")
        lines.append(f"| {arm} ({joints}) | {task} | " + " | ".join(cells) + " |")
    return lines


def main() -> None:
    for name, table in (("peers.json", peers_table), ("solve_rate.json", solve_rate_table)):
        path = RESULTS / name
        if path.exists():
            print("\n".join(table(json.loads(path.read_text()))))
            print()


if __name__ == "__main__":
    main()
