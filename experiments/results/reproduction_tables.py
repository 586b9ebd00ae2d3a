"""Print the tables of REPRODUCTION.md from the committed ``runs.csv`` files.

    python experiments/results/reproduction_tables.py            # every table
    python experiments/results/reproduction_tables.py claim3     # one of them (names below)
    python experiments/results/reproduction_tables.py --path-clearance RUN_DIR ...

Every number REPRODUCTION.md derives (medians, changes against WLN, ratios to the paper's
times) is computed here from ``experiments/results/<spec>/runs.csv``; the paper's own
numbers are the constants below (its Sec. 5.1-5.2 and Tables 1-4). Medians are over the
runs of a cell that reached the goal; iterations are the same in every repeat of a cell.
"""

from __future__ import annotations

import csv
import statistics
import sys
from pathlib import Path

RESULTS = Path(__file__).resolve().parent
LIMIT_TOLERANCE_RAD = 1e-3   # fps_qp.harness.spec.LIMIT_TOLERANCE_RAD (this script needs no install)

# The paper's times [s] (MATLAB, i7-3770): Tables 1-4, (5 links, 20 links); None = failure.
PAPER_TABLES = {
    "10 mm": {"FPS": (0.99, 45.51), "WLN": (1.11, 49.38), "GGPM": (19.15, 92.62), "CLIK": (18.21, 52.14)},
    "20 mm": {"FPS": (1.24, 44.54), "WLN": (1.57, 49.61), "GGPM": (19.94, None), "CLIK": (18.39, None)},
    "30 mm": {"FPS": (1.29, 45.52), "WLN": (1.82, 69.96), "GGPM": (28.80, None), "CLIK": (26.79, None)},
    "40 mm": {"FPS": (1.51, 50.61), "WLN": (2.41, 140.79), "GGPM": (31.09, None), "CLIK": (28.72, None)},
}
PAPER_CASE_STUDIES = {"20 links (case study 1)": (46.37, 34.94), "5 links (case study 2)": (8.81, 5.63)}  # WLN, FPS
ARMS = ("5 links", "20 links")
D0 = ("10 mm", "20 mm", "30 mm", "40 mm")


def rows(spec: str) -> list[dict[str, str]]:
    with open(RESULTS / spec / "runs.csv", newline="") as fh:
        return list(csv.DictReader(fh))


def select(data: list[dict[str, str]], control: str = "", **labels: str) -> list[dict[str, str]]:
    """The runs of one cell (``control`` "" for the cell itself, "const" for its control)."""
    return [r for r in data if r["control"] == control and all(r[k] == v for k, v in labels.items())]


def median(runs: list[dict[str, str]], column: str) -> float | None:
    values = [float(r[column]) for r in runs if r["status"] == "reached" and r[column] != ""]
    return statistics.median(values) if values else None


def within(runs: list[dict[str, str]]) -> int:
    return sum(r["status"] == "reached" and r["max_joint_limit_excess_rad"] != ""
               and float(r["max_joint_limit_excess_rad"]) <= LIMIT_TOLERANCE_RAD for r in runs)


def outcome(runs: list[dict[str, str]]) -> str:
    """``k/n`` reached, ``j/n`` within joint limits."""
    n = len(runs)
    return f"{sum(r['status'] == 'reached' for r in runs)}/{n}, {within(runs)}/{n}"


def change(ours: float | None, base: float | None) -> str:
    if ours is None or base is None:
        return "-"
    pct = (ours / base - 1.0) * 100.0
    return f"{pct:+.1f} %" if abs(pct) < 100 else f"{ours / base:.2f} x"


def num(value: float | None, digits: int = 3) -> str:
    if value is None:
        return "failure"
    if value >= 100:
        return f"{value:.0f}"
    return f"{value:.{digits}g}"


def table(header: list[str], body: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return "\n".join(lines + ["| " + " | ".join(row) + " |" for row in body])


# -- claim 1 ---------------------------------------------------------------------------------

PROFILES = ("K = 0.5/dt (default)", "K = 10 1/s", "K = 1 1/s (slow profile)")   # case_studies.yaml's


def claim1() -> str:
    data = rows("case_studies")
    body = []
    for arm, (paper_wln, paper_fps) in PAPER_CASE_STUDIES.items():
        body.append([arm, "**paper** (MATLAB, i7-3770)", f"{paper_wln}", f"{paper_fps}",
                     f"**{change(paper_fps, paper_wln)}**", "-", "-", "-", "-", "-", "-"])
        for profile in PROFILES:
            for form in ("QP + hard bounds (daqp)", "closed form (Eq. 22)"):
                cell = dict(profile=profile, form=form, arm=arm)
                wln, fps = select(data, method="WLN", **cell), select(data, method="FPS", **cell)
                const = select(data, "const", method="FPS", **cell)
                t_w, t_f = median(wln, "wall_time_s"), median(fps, "wall_time_s")
                n_w, n_f = median(wln, "iterations"), median(fps, "iterations")
                body.append([arm, f"{profile.split(' (')[0]}, {form.split(' (')[0]}", num(t_w), num(t_f), change(t_f, t_w),
                             num(n_w), num(n_f), f"**{change(n_f, n_w)}**",
                             f"{num(median(const, 'iterations'))}, {num(median(const, 'wall_time_s'))}",
                             f"{median(fps, 'fps_final_scale'):g}",
                             f"{outcome(wln)} / {outcome(fps)}"])
    return table(["arm", "setting", "WLN time [s]", "FPS time [s]", "FPS vs WLN, time", "WLN iterations",
                  "FPS iterations", "FPS vs WLN, iterations", "control: iterations, time [s]",
                  "FPS final scale of W", "reached, within limits: WLN / FPS"], body)


# -- Tables 1-4 --------------------------------------------------------------------------------

def tables_1_4(spec: str) -> str:
    data = rows(spec)
    out = []
    for metric, title in (("wall_time_s", "Time of the IK loop [s], 5 / 20 links (the paper's in brackets)"),
                          ("iterations", "Iterations, 5 / 20 links")):
        body = []
        for d0 in D0:
            line = [d0]
            for method in ("FPS", "WLN", "GGPM", "CLIK"):
                ours = [num(median(select(data, method=method, d0=d0, arm=arm), metric)) for arm in ARMS]
                text = " / ".join(ours)
                if metric == "wall_time_s":
                    paper = PAPER_TABLES[d0][method]
                    text += " (" + " / ".join(num(p) for p in paper) + ")"
                line.append(text)
            line.append(" / ".join(num(median(select(data, "const", method="FPS", d0=d0, arm=arm), metric))
                                   for arm in ARMS))
            body.append(line)
        out.append(f"{title}:\n\n" + table(["d0", "FPS", "WLN", "GGPM", "CLIK", "FPS const"], body))
    body = []
    for arm in ARMS:
        for d0 in D0:
            body.append([f"{arm}, {d0}", *[outcome(select(data, method=m, d0=d0, arm=arm))
                                           for m in ("FPS", "WLN", "GGPM", "CLIK")],
                         outcome(select(data, "const", method="FPS", d0=d0, arm=arm))])
    out.append("Runs reached, reached within joint limits (excess <= 1e-3 rad = 0.057 deg):\n\n"
               + table(["arm, d0", "FPS", "WLN", "GGPM", "CLIK", "FPS const"], body))
    body = []
    for d0 in D0:
        line = [d0]
        for method in ("FPS", "WLN", "GGPM", "CLIK"):
            values = []
            for arm in ARMS:
                excess = [float(r["max_joint_limit_excess_rad"]) for r in select(data, method=method, d0=d0, arm=arm)]
                values.append(f"{max(excess) * 57.29577951308232:.1f}" if excess else "-")
            line.append(" / ".join(values))
        body.append(line)
    out.append("Largest joint-limit excess [deg], 5 / 20 links:\n\n" + table(["d0", "FPS", "WLN", "GGPM", "CLIK"], body))
    return "\n\n".join(out)


def times_against_paper() -> str:
    """How many times shorter our loop times are than the paper's, per cell with a paper time."""
    ratios = {}
    for spec in ("paper_tables", "paper_tables_k10", "paper_tables_default_profile"):
        data = rows(spec)
        for d0 in D0:
            for method, paper in PAPER_TABLES[d0].items():
                for arm, p in zip(ARMS, paper):
                    ours = median(select(data, method=method, d0=d0, arm=arm), "wall_time_s")
                    if p is not None and ours:
                        ratios[(spec, d0, method, arm)] = p / ours
    data = rows("case_studies")
    for arm, paper in PAPER_CASE_STUDIES.items():
        for method, p in zip(("WLN", "FPS"), paper):
            for profile in PROFILES:
                for form in ("QP + hard bounds (daqp)", "closed form (Eq. 22)"):
                    ours = median(select(data, method=method, arm=arm, profile=profile, form=form), "wall_time_s")
                    ratios[("case_studies", profile, form, method, arm)] = p / ours
    body = []
    for spec in ("paper_tables", "paper_tables_k10", "paper_tables_default_profile", "case_studies"):
        values = [v for k, v in ratios.items() if k[0] == spec]
        low = min(ratios, key=lambda k: ratios[k] if k[0] == spec else float("inf"))
        high = max(ratios, key=lambda k: ratios[k] if k[0] == spec else 0.0)
        body.append([spec, str(len(values)), f"{min(values):.3g} ({', '.join(low[1:])})",
                     f"{statistics.median(values):.3g}", f"{max(values):.4g} ({', '.join(high[1:])})"])
    return table(["results", "cells with a paper time", "paper / ours, smallest", "median", "largest"], body)


# -- claim 3: the verdict from every profile ------------------------------------------------------

def claim3() -> str:
    slow, fast, variants = rows("paper_tables"), rows("paper_tables_k10"), rows("fps_variants")
    one_step = rows("paper_tables_default_profile")
    default = "max 40, min 5, x1.5 (default)"
    body = []
    for d0 in D0:
        paper = [change(PAPER_TABLES[d0]["FPS"][i], PAPER_TABLES[d0]["WLN"][i]) for i in range(2)]
        line = [d0, " / ".join(paper)]
        for data in (one_step, fast, slow):
            parts = []
            for arm in ARMS:
                wln = median(select(data, method="WLN", d0=d0, arm=arm), "iterations")
                fps = median(select(data, method="FPS", d0=d0, arm=arm), "iterations")
                const = median(select(data, "const", method="FPS", d0=d0, arm=arm), "iterations")
                parts.append(f"{change(fps, wln)} ({change(const, wln) if const is not None else 'fails'})")
            line.append(" / ".join(parts))
        parts = []
        for arm in ARMS:
            wln = median(select(variants, rule="WLN", d0=d0, arm=arm, counts=default), "iterations")
            up = select(variants, rule="W up when slow", d0=d0, arm=arm, counts=default)
            const = select(variants, "const", rule="W up when slow", d0=d0, arm=arm, counts=default)
            parts.append(f"{change(median(up, 'iterations'), wln)} ({change(median(const, 'iterations'), wln)})")
        line.append(" / ".join(parts))
        body.append(line)
    return table(["d0", "paper: FPS vs WLN, time, 5 / 20 links",
                  "K = 0.5/dt (default), literal rule: FPS (const) vs WLN, iterations",
                  "K = 10, literal rule: FPS (const) vs WLN, iterations",
                  "K = 1, literal rule: FPS (const) vs WLN, iterations",
                  "K = 1, raise W when slow: FPS (const) vs WLN, iterations"], body)


def claim3_times() -> str:
    slow, fast = rows("paper_tables"), rows("paper_tables_k10")
    body = []
    for d0 in D0:
        line = [d0]
        for data in (fast, slow):
            parts = []
            for arm in ARMS:
                wln = median(select(data, method="WLN", d0=d0, arm=arm), "wall_time_s")
                fps = median(select(data, method="FPS", d0=d0, arm=arm), "wall_time_s")
                parts.append(change(fps, wln))
            line.append(" / ".join(parts))
        line.append(" / ".join(f"{median(select(slow, method='FPS', d0=d0, arm=arm), 'fps_final_scale'):g}"
                               for arm in ARMS))
        body.append(line)
    return table(["d0", "K = 10: FPS vs WLN, time", "K = 1: FPS vs WLN, time", "K = 1: FPS final scale of W"], body)


# -- claim 2: the harder scene ---------------------------------------------------------------------

CLAIM2_METHODS = ("FPS", "WLN", "GGPM", "CLIK (K_P = K, no feed-forward)", "CLIK (K_P = 10, feed-forward)")


def claim2() -> str:
    data = rows("claim2")
    out = []
    for scene in ("path 10.5 / 11.0 mm", "path 10.5 / 14.5 mm"):
        for arm in ("20 links", "5 links"):
            body = []
            for method in CLAIM2_METHODS:
                line = [method]
                for d0 in D0:
                    runs = select(data, method=method, d0=d0, arm=arm, scene=scene)
                    if not runs:
                        line.append("")
                        continue
                    r = runs[0]
                    if r["status"] == "reached":
                        excess = float(r["max_joint_limit_excess_rad"]) * 57.29577951308232
                        text = f"{r['iterations']} it, {float(r['min_clearance_m']) * 1000:.1f} mm"
                        text += "" if within(runs) else f", **{excess:.1f} deg past a limit**"
                    else:
                        text = f"**{r['reason_code']}** at it {r['iterations']}"
                    line.append(text)
                body.append(line)
            out.append(f"{scene}, {arm}:\n\n" + table(["method", *D0], body))
    return "\n\n".join(out)


# -- FPS rules -------------------------------------------------------------------------------------

def variants() -> str:
    data = rows("fps_variants")
    rules = ("literal (W down when slow)", "W up when slow", "secondary down when slow")
    out = []
    counts = ("max 40, min 5, x1.5 (default)", "max 20, min 5, x1.5", "max 80, min 10, x1.5", "max 40, min 5, x2")
    for arm in ARMS:
        wln = median(select(data, rule="WLN", d0="20 mm", arm=arm, counts=counts[0]), "iterations")
        body = []
        for rule in rules:
            line = [rule]
            for c in counts:
                fps = select(data, rule=rule, d0="20 mm", arm=arm, counts=c)
                const = select(data, "const", rule=rule, d0="20 mm", arm=arm, counts=c)
                n = median(fps, "iterations")
                line.append(f"{num(n)} ({change(n, wln)}) / {num(median(const, 'iterations'))}; "
                            f"x{median(fps, 'fps_final_scale'):.3g}")
            body.append(line)
        out.append(f"{arm}, d0 = 20 mm (WLN: {num(wln)} iterations):\n\n" + table(["rule", *counts], body))
    body = []
    for d0 in D0:
        line = [d0]
        for arm in ARMS:
            wln = median(select(data, rule="WLN", d0=d0, arm=arm, counts=counts[0]), "iterations")
            for rule in rules[:2]:
                n = median(select(data, rule=rule, d0=d0, arm=arm, counts=counts[0]), "iterations")
                line.append(f"{num(n)} ({change(n, wln)})")
            line.append(num(wln))
        body.append(line)
    out.append("Over d0, default counter setting: iterations (change against WLN):\n\n"
               + table(["d0", "5 links: literal", "5 links: W up", "5 links: WLN",
                        "20 links: literal", "20 links: W up", "20 links: WLN"], body))
    return "\n\n".join(out)


def arms_3d(spec: str) -> str:
    data = rows(spec)
    methods = ("FPS (raise W when slow)", "FPS (literal)", "WLN", "GGPM", "CLIK")
    solvers = ("closed form (Eq. 22)", "daqp + hard bounds", "osqp + hard bounds", "proxqp + hard bounds")
    body = []
    for method in methods:
        line = [method]
        for solver in solvers:
            runs = select(data, method=method, solver=solver)
            line.append(f"{num(median(runs, 'iterations'))} it, {num(median(runs, 'wall_time_s'))} s, "
                        f"{median(runs, 'min_clearance_m') * 1000:.1f} mm; {outcome(runs)}" if runs else "-")
        body.append(line)
    return table(["method", *solvers], body)


TABLES = {"claim1": claim1, "tables_k1": lambda: tables_1_4("paper_tables"),
          "tables_k10": lambda: tables_1_4("paper_tables_k10"),
          "tables_default": lambda: tables_1_4("paper_tables_default_profile"), "claim3": claim3,
          "claim3_times": claim3_times, "claim2": claim2, "variants": variants,
          "times_against_paper": times_against_paper, "panda": lambda: arms_3d("panda"),
          "ur5": lambda: arms_3d("ur5")}


def path_clearance(run_dir: str) -> str:
    """The planned tip path's distance from each obstacle surface [mm], from a run folder's
    ``path.csv`` and ``result.json`` (planar obstacles: cylinders, their axis distance)."""
    import json
    doc = json.loads((Path(run_dir) / "result.json").read_text())
    with open(Path(run_dir) / "path.csv", newline="") as fh:
        path = [(float(r["x"]), float(r["y"])) for r in csv.DictReader(fh)]
    parts = []
    for i, obstacle in enumerate(doc["config"]["scene"]["obstacles"]):
        cx, cy = obstacle["center"][:2]
        gap = min(((x - cx) ** 2 + (y - cy) ** 2) ** 0.5 for x, y in path) - obstacle["radius"]
        parts.append(f"obstacle {i + 1} at ({cx * 1000:g}, {cy * 1000:g}) mm: {gap * 1000:.1f} mm")
    return f"{run_dir}: " + "; ".join(parts)


def main(names: list[str]) -> None:
    if names[:1] == ["--path-clearance"]:
        for run_dir in names[1:]:
            print(path_clearance(run_dir))
        return
    for name in names or list(TABLES):
        print(f"## {name}\n\n{TABLES[name]()}\n")


if __name__ == "__main__":
    main(sys.argv[1:])
