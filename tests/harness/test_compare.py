"""``fps-qp compare`` end to end, in-process through the CLI's main."""

from __future__ import annotations

import json
import re
import shutil
import statistics
from pathlib import Path

import pytest

from fps_qp.cli import main
from fps_qp.harness.records import read_runs_csv
from fps_qp.harness.summary import format_number

from .conftest import BASE, SMOKE, write_spec


@pytest.fixture(scope="module")
def smoke_run(tmp_path_factory) -> tuple[Path, Path, str]:
    """The smoke spec run once: (spec, output directory, stdout)."""
    root = tmp_path_factory.mktemp("smoke")
    (root / "base.yaml").write_text(BASE)
    spec = write_spec(root, SMOKE, "smoke.yaml")
    out = root / "out"
    import contextlib
    import io
    buffer = io.StringIO()
    with contextlib.redirect_stdout(buffer):
        code = main(["compare", str(spec), "--out", str(out), "--quiet"])
    assert code == 0
    return spec, out, buffer.getvalue()


def _result(out: Path, row: dict) -> dict:
    return json.loads((out / row["run_dir"] / "result.json").read_text())


def test_runs_csv_matches_each_result_json(smoke_run):
    _, out, stdout = smoke_run
    rows = read_runs_csv(out / "runs.csv")
    # 2 methods x 2 repeats, plus the constant-weight control of the FPS cell x 2 repeats.
    assert len(rows) == 6
    assert sorted((r["controller.method"], r["control"] or "", r["repeat"]) for r in rows) == [
        ("fps", "", 1), ("fps", "", 2), ("fps", "const", 1), ("fps", "const", 2), ("wln", "", 1), ("wln", "", 2)]
    assert "ran 6" in stdout
    for row in rows:
        doc = _result(out, row)
        assert row["status"] == doc["status"] == "reached"
        assert row["reason_code"] == doc["reason_code"]
        for key in ("iterations", "waypoints", "waypoints_reached", "wall_time_s", "time_per_iteration_s",
                    "final_error_m", "min_clearance_m", "max_joint_limit_excess_rad"):
            assert row[key] == doc[key], key
        assert row["arm"] == "5 links" and row["d0"] == "20 mm"
        assert doc["config"]["scene"]["obstacle_influence"] == 0.02
        expected_method = "wln" if row["control"] else row["controller.method"]
        assert doc["config"]["controller"]["method"] == expected_method
        assert (out / row["run_dir"] / "path.csv").is_file()
        assert not (out / row["run_dir"] / "trajectory.csv").exists()   # not kept by default


def test_control_runs_wln_at_the_final_fps_weights(smoke_run):
    _, out, _ = smoke_run
    rows = read_runs_csv(out / "runs.csv")
    fps = [r for r in rows if r["controller.method"] == "fps" and not r["control"]]
    control = [r for r in rows if r["control"] == "const"]
    scale = statistics.median(r["fps_final_scale"] for r in fps)
    for row in control:
        doc = _result(out, row)
        assert row["control_scale"] == pytest.approx(scale)
        assert doc["fps"] is None
        assert doc["config"]["weights"]["primary"] == pytest.approx(1.0e5 * scale)
        assert doc["config"]["weights"]["obstacle"] == pytest.approx(2.0e7)   # not an FPS task: unchanged


def _tables(text: str) -> dict[str, dict[str, dict[str, str]]]:
    """Markdown tables of summary.md by their header cell: {header: {row label: {column: cell}}}."""
    tables: dict[str, dict[str, dict[str, str]]] = {}
    lines = text.splitlines()
    for i, line in enumerate(lines):
        if line.startswith("| ") and i + 1 < len(lines) and lines[i + 1].startswith("|---"):
            header = [c.strip() for c in line.strip("|").split("|")]
            body = {}
            for row in lines[i + 2:]:
                if not row.startswith("| "):
                    break
                cells = [c.strip() for c in row.strip("|").split("|")]
                body[cells[0]] = dict(zip(header[1:], cells[1:]))
            tables[header[0]] = body
    return tables


def test_summary_cells_recomputed_from_runs_csv(smoke_run):
    _, out, _ = smoke_run
    rows = read_runs_csv(out / "runs.csv")
    text = (out / "summary.md").read_text()
    tables = _tables(text)
    assert "AMD" in text or "CPU" in text
    assert "2 run(s) at once" in text
    assert re.search(r"python \d+\.\d+", text) and "numpy" in text and "qpsolvers" in text and "pin" in text
    labels = {("fps", ""): "fps", ("fps", "const"): "fps, const (WLN at FPS's final weights)", ("wln", ""): "wln"}
    for metric, header, scale in (("wall_time_s", "time of the IK loop [s]", 1.0), ("iterations", "iterations", 1.0)):
        table = tables[header]
        for (method, control), label in labels.items():
            runs = [r for r in rows if r["controller.method"] == method and (r["control"] or "") == control]
            cell = table[label]["5 links"]
            values = [r[metric] * scale for r in runs if r["status"] == "reached"]
            median = format_number(statistics.median(values))
            assert cell.startswith(median), (cell, median)
            assert cell.endswith(f"{len(values)}/{len(runs)}")
            if len(set(values)) > 1:
                q1, q3 = statistics.quantiles(values, n=4, method="inclusive")[::2]
                assert f"({format_number(q1)}-{format_number(q3)})" in cell
    relative = tables["median time of the IK loop vs wln"]
    fps_t = statistics.median(r["wall_time_s"] for r in rows if r["controller.method"] == "fps" and not r["control"])
    wln_t = statistics.median(r["wall_time_s"] for r in rows if r["controller.method"] == "wln")
    change = (fps_t / wln_t - 1) * 100
    expected = (f"{fps_t / wln_t:.2f} x as long" if fps_t >= 2 * wln_t
                else f"{abs(change):.1f} % {'faster' if change < 0 else 'slower'}")
    assert relative["fps"]["5 links"] == expected
    fps_n = statistics.median(r["iterations"] for r in rows if r["controller.method"] == "fps" and not r["control"])
    wln_n = statistics.median(r["iterations"] for r in rows if r["controller.method"] == "wln")
    fewer = (fps_n / wln_n - 1) * 100
    assert tables["median iterations vs wln"]["fps"]["5 links"] == (
        "same" if fps_n == wln_n else f"{abs(fewer):.1f} % {'fewer' if fewer < 0 else 'more'}")
    assert (out / "smoke_wall_time_s.png").stat().st_size > 0
    assert (out / "smoke_iterations.png").stat().st_size > 0


def test_second_invocation_runs_nothing_new_and_force_reruns(smoke_run, tmp_path, capsys):
    spec, out, _ = smoke_run
    copy = tmp_path / "out"
    shutil.copytree(out, copy)
    before = read_runs_csv(copy / "runs.csv")
    assert main(["compare", str(spec), "--out", str(copy), "--quiet"]) == 0
    assert "ran 0, kept 6" in capsys.readouterr().out
    after = read_runs_csv(copy / "runs.csv")
    assert [(r["run_key"], r["repeat"], r["wall_time_s"], r["session"]) for r in after] == \
        [(r["run_key"], r["repeat"], r["wall_time_s"], r["session"]) for r in before]
    # runs.csv alone is enough to resume (the per-run directories may be deleted).
    shutil.rmtree(copy / "runs")
    assert main(["compare", str(spec), "--out", str(copy), "--quiet", "--no-charts"]) == 0
    assert "ran 0, kept 6" in capsys.readouterr().out
    assert main(["compare", str(spec), "--out", str(copy), "--quiet", "--force", "--no-charts"]) == 0
    assert "ran 6, kept 0" in capsys.readouterr().out
    forced = read_runs_csv(copy / "runs.csv")
    assert {r["session"] for r in forced} != {r["session"] for r in before} or \
        [r["wall_time_s"] for r in forced] != [r["wall_time_s"] for r in before]


def test_wall_time_budget_makes_a_failure_row(workdir, capsys):
    spec = write_spec(workdir, """\
        base: base.yaml
        budget_s: 0.0001
        axes:
          controller.method: [wln]
        """)
    assert main(["compare", str(spec), "--out", str(workdir / "out"), "--quiet", "--no-charts"]) == 0
    (row,) = read_runs_csv(workdir / "out" / "runs.csv")
    assert row["status"] == "failed" and row["reason_code"] == "budget"
    assert "wall-time budget" in row["reason"]
    assert "failure, 0/1 (budget)" in (workdir / "out" / "summary.md").read_text()


def test_process_outliving_its_budget_is_killed_and_fails(workdir, capsys):
    spec = write_spec(workdir, """\
        base: base.yaml
        budget_s: 0.01
        kill_margin_s: 0
        axes:
          controller.method: [wln]
        """)
    assert main(["compare", str(spec), "--out", str(workdir / "out"), "--quiet", "--no-charts"]) == 0
    (row,) = read_runs_csv(workdir / "out" / "runs.csv")
    assert row["status"] == "failed" and row["reason_code"] == "budget"
    assert row["reason"].startswith("killed after")


@pytest.mark.parametrize("text, message", [
    ("base: base.yaml\naxes: {controller.method: [fps]}\nrepeat: 3\n", "repeat: unknown key; did you mean 'repeats'?"),
    ("base: base.yaml\naxes: {controller.methd: [fps]}\n", "'controller.methd' is not a config key; did you mean"),
    ("base: base.yaml\naxes: {arm: {five: {robot.urdff: x.urdf}}}\n", "axes.arm.five.robot.urdff"),
    ("base: base.yaml\naxes: {controller.method: [fps]}\nrepeats: two\n", "repeats: must be an integer"),
    ("base: base.yaml\naxes: {controller.method: [fsp]}\n", "controller.method: must be one of"),
    ("base: missing.yaml\naxes: {controller.method: [fps]}\n", "base: config file 'missing.yaml' not found"),
    ("base: base.yaml\naxes: {controller.method: [fps]}\ntables: [{rows: method}]\n", "'method' is not an axis"),
    ("base: base.yaml\naxes: {controller.method: [fps]}\nexclude: [{controller.method: wln}]\n",
     "'wln' is not a value of axis"),
    ("base: base.yaml\naxes: {robot.initial_q_deg: [[0, 0]]}\n", "needs one value per joint"),
    ("base: base.yaml\naxes: {controller.method: [fps]\n", "YAML syntax error"),
])
def test_spec_errors_exit_2_with_one_line(workdir, capsys, text, message):
    spec = workdir / "bad.yaml"
    spec.write_text(text)
    assert main(["compare", str(spec), "--out", str(workdir / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("fps-qp: error: ") and err.count("\n") == 1, err
    assert message in err, err
    assert not (workdir / "out" / "runs.csv").exists()


def test_set_may_not_override_a_swept_key(smoke_spec, workdir, capsys):
    assert main(["compare", str(smoke_spec), "--out", str(workdir / "o"), "--set", "controller.method=wln"]) == 2
    assert "sweeps it" in capsys.readouterr().err


def test_unknown_set_key_is_an_input_error(smoke_spec, workdir, capsys):
    assert main(["compare", str(smoke_spec), "--out", str(workdir / "o"), "--set", "controller.gian=3"]) == 2
    err = capsys.readouterr().err
    assert "--set controller.gian" in err and "did you mean 'controller.gain'" in err
