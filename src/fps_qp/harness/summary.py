"""``summary.md``: the comparison's tables in the paper's layout, computed from ``runs.csv``.

A table cell gathers the repeats of one cell and reads ``median (spread), k/n``: the median
and the spread (quartiles, or min-max) of the metric over the ``k`` runs out of ``n`` that
reached the goal. A cell where every run failed reads ``failure`` and why. Controls (the
constant-weight runs of an FPS cell) are rows of their own, right below their FPS row.
Every table's block also counts the runs that reached and those that reached within
joint limits (:data:`~fps_qp.harness.spec.LIMIT_TOLERANCE_RAD`), side by side.
"""

from __future__ import annotations

import itertools
from collections import Counter
from typing import Any, Iterable, Mapping, NamedTuple

import numpy as np

from .spec import LIMIT_TOLERANCE_RAD, METRICS, CompareSpec, TableSpec

__all__ = ["Stats", "statistics", "format_number", "format_cell", "add_q_deviation", "render_summary",
           "table_blocks", "TableBlock", "row_keys", "column_keys", "row_label", "metric_values",
           "within_limits", "fail_limit_excess", "undo_limit_failure", "LIMIT_REASON_CODE"]

LIMIT_REASON_CODE = "joint_limit_excess"
"""Reason code of a reached run that ``limit_excess_fails`` counts as failed."""


class Stats(NamedTuple):
    """Median and spread of a metric over the reached runs of one table cell."""

    median: float
    low: float
    high: float
    reached: int
    total: int


def statistics(values: Iterable[float], reached: int, total: int, spread: str = "iqr") -> Stats | None:
    """``Stats`` of ``values`` (None when there are none); ``spread`` is ``iqr`` or ``range``."""
    data = np.asarray([v for v in values if v is not None], dtype=float)
    if data.size == 0:
        return None
    if spread == "iqr":
        low, high = np.percentile(data, [25, 75])
    else:
        low, high = data.min(), data.max()
    return Stats(float(np.median(data)), float(low), float(high), reached, total)


def format_number(value: float) -> str:
    """Three significant digits, without exponents for ordinary magnitudes."""
    a = abs(value)
    if a == 0:
        return "0"
    if a >= 100:
        return f"{value:.0f}"
    if a >= 10:
        return f"{value:.1f}"
    if a >= 1:
        return f"{value:.2f}"
    if a >= 1e-3:
        return f"{value:.3f}"
    return f"{value:.2e}"


def within_limits(row: Mapping[str, Any]) -> bool:
    """The run reached the goal with no joint past its limit by more than the tolerance."""
    excess = row.get("max_joint_limit_excess_rad")
    return row["status"] == "reached" and excess is not None and excess <= LIMIT_TOLERANCE_RAD


def fail_limit_excess(row: Mapping[str, Any]) -> dict[str, Any]:
    """``row`` scored under ``limit_excess_fails``: a reached run past the tolerance as failed."""
    row = dict(row)
    if row["status"] == "reached" and not within_limits(row):
        excess = row.get("max_joint_limit_excess_rad")
        row.update(status="failed", reason_code=LIMIT_REASON_CODE,
                   reason="reached the goal, but a joint passed its limit by "
                   + ("an unrecorded amount" if excess is None else f"{np.degrees(excess):.3g} deg")
                   + f" (more than {np.degrees(LIMIT_TOLERANCE_RAD):.3g} deg; the spec's limit_excess_fails)")
    return row


def undo_limit_failure(row: Mapping[str, Any]) -> dict[str, Any]:
    """The run's own outcome of a row :func:`fail_limit_excess` scored as failed (runs.csv on resume)."""
    row = dict(row)
    if row.get("reason_code") == LIMIT_REASON_CODE:
        row.update(status="reached", reason_code=None, reason=None)
    return row


def metric_values(rows: list[Mapping[str, Any]], metric: str) -> list[float]:
    scale = METRICS[metric].scale
    return [r[metric] * scale for r in rows if r["status"] == "reached" and r.get(metric) is not None]


def format_cell(rows: list[Mapping[str, Any]], metric: str, spread: str = "iqr") -> str:
    """The text of one table cell (module docstring); "" when there are no runs."""
    if not rows:
        return ""
    total = len(rows)
    reached = sum(r["status"] == "reached" for r in rows)
    if reached == 0:
        codes = Counter(r["reason_code"] or r["status"] for r in rows)
        why = ", ".join(f"{c}" if k == total else f"{c} x{k}" for c, k in codes.most_common())
        return f"failure, 0/{total} ({why})"
    stats = statistics(metric_values(rows, metric), reached, total, spread)
    if stats is None:
        return f"-, {reached}/{total}"
    if stats.low == stats.high == stats.median:
        return f"{format_number(stats.median)}, {reached}/{total}"
    return f"{format_number(stats.median)} ({format_number(stats.low)}-{format_number(stats.high)}), {reached}/{total}"


def add_q_deviation(rows: list[dict[str, Any]], spec: CompareSpec) -> None:
    """``q_deviation_rad``: max |q_final - q_final of the reference run| (same cell but the
    reference axis value, same control and repeat), for every row that has both."""
    if spec.reference is None:
        return
    axis, label = spec.reference.axis, spec.reference.label
    others = [a.name for a in spec.axes if a.name != axis]
    index = {}
    for r in rows:
        if r[axis] == label:
            index[(tuple(r[n] for n in others), r["control"] or "", r["repeat"])] = r
    for r in rows:
        ref = index.get((tuple(r[n] for n in others), r["control"] or "", r["repeat"]))
        r["q_deviation_rad"] = None
        if ref is None or not r.get("q_final_rad") or not ref.get("q_final_rad"):
            continue
        q = np.array(r["q_final_rad"].split(), dtype=float)
        q_ref = np.array(ref["q_final_rad"].split(), dtype=float)
        if q.shape == q_ref.shape:
            r["q_deviation_rad"] = float(np.max(np.abs(q - q_ref))) if q.size else 0.0


def row_keys(spec: CompareSpec, table: TableSpec, rows: list[Mapping[str, Any]]) -> list[tuple[str, str]]:
    """``(row label, control)`` in table order: each axis value, then its controls."""
    labels = [lab for lab in spec.axis(table.rows).labels if lab in table.where.get(table.rows, [lab])]
    controls = [c.name for c in spec.controls]
    keys = []
    for lab in labels:
        keys.append((lab, ""))
        for name in controls:
            if any(r[table.rows] == lab and (r["control"] or "") == name for r in rows):
                keys.append((lab, name))
    return keys


def column_keys(spec: CompareSpec, table: TableSpec) -> list[str | None]:
    if table.columns is None:
        return [None]
    return [lab for lab in spec.axis(table.columns).labels if lab in table.where.get(table.columns, [lab])]


class TableBlock(NamedTuple):
    """One rendered table's data: its title, the split values, and the runs of each cell."""

    title: str
    split: dict[str, str]
    rows: list[tuple[str, str]]
    columns: list[str | None]
    cells: dict[tuple[tuple[str, str], str | None], list[Mapping[str, Any]]]


def table_blocks(spec: CompareSpec, table: TableSpec, rows: list[Mapping[str, Any]]) -> list[TableBlock]:
    """One block per combination of the axes that are neither rows nor columns."""
    split_axes = [a for a in spec.axes if a.name not in (table.rows, table.columns)]
    choices = [[lab for lab in a.labels if lab in table.where.get(a.name, [lab])] for a in split_axes]
    blocks = []
    for n, combo in enumerate(itertools.product(*choices), start=1):
        split = {a.name: lab for a, lab in zip(split_axes, combo)}
        selected = [r for r in rows if all(r[k] == v for k, v in split.items())
                    and all(r[k] in allowed for k, allowed in table.where.items())]
        if not selected:
            continue
        rkeys = row_keys(spec, table, selected)
        ckeys = column_keys(spec, table)
        cells = {}
        for rk in rkeys:
            for ck in ckeys:
                cells[(rk, ck)] = [r for r in selected if r[table.rows] == rk[0] and (r["control"] or "") == rk[1]
                                   and (ck is None or r[table.columns] == ck)]
        title = table.title.replace("{n}", str(len(blocks) + 1))
        for k, v in split.items():
            title = title.replace("{" + k + "}", v)
        if split and title == table.title:
            title += " (" + ", ".join(f"{k} = {v}" for k, v in split.items()) + ")"
        blocks.append(TableBlock(title, split, rkeys, ckeys, cells))
    return blocks


def row_label(key: tuple[str, str]) -> str:
    """A row's text: the axis value, and for a control its name."""
    label, control = key
    return f"{label}, {control} (WLN at FPS's final weights)" if control else label


def _markdown(header: list[str], body: list[list[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(cell.replace("|", "/") for cell in row) + " |" for row in body]
    return lines


_WORDS = {"wall_time_s": ("faster", "slower", "as long"), "iterations": ("fewer", "more", "as many")}


def relative_change(value: float, base: float, words: tuple[str, str, str] = _WORDS["wall_time_s"]) -> str:
    """``value`` against ``base`` in words: "24.6 % faster", "12.0 % slower", "3.67 x as long"
    (``words``: less, more, the ratio's; for iterations "fewer", "more", "as many")."""
    if base == 0:
        return "-"
    ratio = value / base
    if ratio >= 2.0:
        return f"{ratio:.2f} x {words[2]}"
    change = (ratio - 1.0) * 100.0
    return f"{abs(change):.1f} % {words[0] if change < 0 else words[1]}" if change else "same"


def _relative(block: TableBlock, baseline: str, metric: str) -> list[str]:
    base_key = (baseline, "")
    body = []
    for rk in block.rows:
        if rk == base_key:
            continue
        line = [row_label(rk)]
        for ck in block.columns:
            ours = metric_values(block.cells[(rk, ck)], metric)
            base = metric_values(block.cells[(base_key, ck)], metric)
            if not ours or not base:
                line.append("-")
                continue
            line.append(relative_change(float(np.median(ours)), float(np.median(base)),
                                        _WORDS.get(metric, _WORDS["wall_time_s"])))
        body.append(line)
    header = [f"median {METRICS[metric].title.split(' [')[0]} vs {baseline}",
              *[c if c is not None else "all" for c in block.columns]]
    return _markdown(header, body)


def _reached_table(block: TableBlock) -> list[str]:
    """Runs that reached, and that reached within joint limits, per cell: ``k/n, j/n``."""
    body = []
    for rk in block.rows:
        line = [row_label(rk)]
        for ck in block.columns:
            runs = block.cells[(rk, ck)]
            n = len(runs)
            line.append(f"{sum(r['status'] == 'reached' for r in runs)}/{n}, {sum(map(within_limits, runs))}/{n}"
                        if n else "")
        body.append(line)
    header = [f"reached, reached within joint limits (excess <= {np.degrees(LIMIT_TOLERANCE_RAD):.3g} deg)",
              *[c if c is not None else "all" for c in block.columns]]
    return _markdown(header, body)


def _shown(path) -> str:
    """``path`` relative to the working directory when it lies below it."""
    from pathlib import Path
    try:
        return str(Path(path).resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(path)


def _machine_lines(sessions: Mapping[str, Any], used: list[str], rows: list[dict[str, Any]]) -> list[str]:
    """The "Machine and versions" section: each session the rows come from."""
    out = ["## Machine and versions", ""]
    for sid in used:
        s = sessions.get(sid, {})
        m = s.get("machine", {})
        n = sum(r.get("session") == sid for r in rows)
        out.append(f"- session `{sid}` ({n} runs): {m.get('date', '?')}, host {m.get('host', '?')}, "
                   f"CPU {m.get('cpu', '?')}, {m.get('logical_cpus', '?')} logical CPUs "
                   f"({m.get('usable_cpus', '?')} usable), load average at start {m.get('load_average')}; "
                   f"**{s.get('jobs', '?')} run(s) at once** ({s.get('executor', '?')} executor); "
                   f"command `{s.get('command') or '?'}`")
        v = s.get("versions", {})
        if v:
            out.append("  - versions: " + ", ".join(f"{k} {val}" for k, val in v.items()))
    sources = {sessions.get(sid, {}).get("versions", {}).get("fps_qp_source") for sid in used}
    if len(sources) > 1:
        out.append(f"- **warning: these runs come from {len(sources)} different fps_qp source trees** "
                   "(fps_qp_source differs between sessions); re-run with --force to time one version.")
    return out


def render_summary(spec: CompareSpec, rows: list[dict[str, Any]], sessions: Mapping[str, Any],
                   command: str, repeats: int) -> str:
    """The text of ``summary.md``."""
    add_q_deviation(rows, spec)
    used = sorted({r["session"] for r in rows if r.get("session")})
    out = [f"# {spec.name}", ""]
    if spec.description:
        out += [spec.description.strip(), ""]
    statuses = Counter(r["status"] for r in rows)
    out += [f"Spec `{spec.source.name}` on base config `{spec.base.name}`; {repeats} repeat(s) per cell; "
            f"{len(rows)} runs: " + ", ".join(f"{k} {v}" for k, v in sorted(statuses.items()))
            + f"; reached within joint limits {sum(within_limits(r) for r in rows)} (largest excess "
            f"<= {LIMIT_TOLERANCE_RAD:g} rad = {np.degrees(LIMIT_TOLERANCE_RAD):.3g} deg)"
            + ("; a limit excess counts as a failure (limit_excess_fails)" if spec.limit_excess_fails else "") + ".",
            "", f"Summary written by: `{command}` (the runs' own commands are in the session list below)", ""]
    if repeats != spec.repeats:
        out += [f"**Measured with {repeats} repeat(s) per cell instead of the spec's {spec.repeats}.** For "
                f"{spec.repeats}: `fps-qp compare {_shown(spec.source)} --repeats {spec.repeats}` (resumes: "
                "only the missing repeats run).", ""]
    out += ["Each cell reads `median (" + ("25th-75th percentile" if spec.spread == "iqr" else "min-max")
            + "), k/n`: over the k of n runs that reached the goal. `failure` where every run failed "
            "(the reason codes in brackets: `budget` = out of time, iterations, or stalled). Time is the "
            "wall time of the IK loop only (no start-up, no planning). Cells whose resolved configs are "
            "equivalent share their runs.", ""]
    if spec.notes:
        out += [spec.notes.strip(), ""]
    out += _machine_lines(sessions, used, rows)
    out.append("")
    for table in spec.tables:
        for block in table_blocks(spec, table, rows):
            out += [f"## {block.title}", ""]
            for metric in table.metrics:
                header = [f"{METRICS[metric].title}", *[c if c is not None else "all" for c in block.columns]]
                # A row that never has this metric (FPS's scale on a WLN row) is left out.
                shown = [rk for rk in block.rows
                         if any(r.get(metric) is not None or r["status"] != "reached"
                                for ck in block.columns for r in block.cells[(rk, ck)])]
                body = [[row_label(rk), *[format_cell(block.cells[(rk, ck)], metric, spec.spread)
                                          for ck in block.columns]] for rk in shown]
                out += _markdown(header, body) + [""]
            out += _reached_table(block) + [""]
            if table.baseline is not None:
                # The loop's time, and the iterations (the deterministic measure) when shown.
                relative = [m for m in ("wall_time_s", "iterations") if m in table.metrics] or [table.metrics[0]]
                for metric in relative:
                    out += _relative(block, table.baseline, metric) + [""]
    failures = [r for r in rows if r["status"] != "reached"]
    if failures:
        out += ["## Runs that did not reach the goal", ""]
        groups: dict[str, list[dict]] = {}
        for r in failures:
            title = ", ".join(f"{a.name}={r[a.name]}" for a in spec.axes)
            title += f" [{r['control']}]" if r.get("control") else ""
            groups.setdefault(title, []).append(r)
        for title, group in groups.items():
            codes = Counter(r["reason_code"] for r in group)
            out.append(f"- {title}: {len(group)} run(s), " + ", ".join(f"{c} x{k}" for c, k in codes.items())
                       + f"; e.g. {group[0]['reason']}")
        out.append("")
    return "\n".join(out)
