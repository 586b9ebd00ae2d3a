""""Reached within limits" beside "reached", and ``limit_excess_fails`` (issue 14, item 7).

The scene is the harness's small 5-link one in the closed form without hard bounds: with
joints limited to +/-35 deg its WLN run reaches the goal 4 deg past a limit; at +/-100 deg
it stays inside.
"""

from __future__ import annotations

import math
import shutil

import pytest

from fps_qp.cli import main
from fps_qp.errors import ConfigError
from fps_qp.harness import load_spec
from fps_qp.harness.records import read_runs_csv
from fps_qp.harness.spec import LIMIT_TOLERANCE_RAD
from fps_qp.harness.summary import LIMIT_REASON_CODE, fail_limit_excess, undo_limit_failure, within_limits

from .conftest import write_spec

SPEC = """\
base: base.yaml
set:
  controller.method: wln
  controller.solver: closed-form
  controller.hard_joint_limits: false
{extra}axes:
  limits:
    key: robot.planar_chain.joint_limit_deg
    values: [35, 100]
    labels: [35 deg, 100 deg]
tables:
  - {{title: "Limits", rows: limits, metrics: [iterations, max_joint_limit_excess_rad]}}
"""

_REACHED_HEADER = "reached, reached within joint limits"


def _row(status: str, excess: float | None) -> dict:
    return {"status": status, "reason_code": None if status == "reached" else "budget", "reason": None,
            "max_joint_limit_excess_rad": excess}


@pytest.mark.parametrize("status, excess, inside", [
    ("reached", 0.0, True), ("reached", LIMIT_TOLERANCE_RAD, True), ("reached", 2 * LIMIT_TOLERANCE_RAD, False),
    ("reached", None, False), ("failed", 0.0, False),
])
def test_within_limits_and_the_failure_it_scores(status, excess, inside):
    row = _row(status, excess)
    assert within_limits(row) is inside
    scored = fail_limit_excess(row)
    if status == "reached" and not inside:
        assert scored["status"] == "failed" and scored["reason_code"] == LIMIT_REASON_CODE
        assert "joint passed its limit" in scored["reason"]
        assert undo_limit_failure(scored) == row   # the run's own outcome, exactly
    else:
        assert scored == row and undo_limit_failure(scored) == row


def _summary_cells(text: str) -> dict[str, str]:
    """The reached/within-limits table of a one-column summary: row label -> cell."""
    lines = text.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith(f"| {_REACHED_HEADER}"))
    cells = {}
    for line in lines[start + 2:]:
        if not line.startswith("| "):
            break
        label, cell = [c.strip() for c in line.strip("|").split("|")]
        cells[label] = cell
    return cells


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """The spec run without and with ``limit_excess_fails``, on the same runs."""
    from .conftest import BASE
    root = tmp_path_factory.mktemp("limits")
    (root / "base.yaml").write_text(BASE)
    plain = write_spec(root, SPEC.format(extra=""), "plain.yaml")
    strict = write_spec(root, SPEC.format(extra="limit_excess_fails: true\n"), "strict.yaml")
    assert main(["compare", str(plain), "--out", str(root / "plain"), "--quiet", "--no-charts"]) == 0
    shutil.copytree(root / "plain", root / "strict")   # same runs, scored by the other spec
    assert main(["compare", str(strict), "--out", str(root / "strict"), "--quiet", "--no-charts"]) == 0
    return root


def test_plain_spec_counts_reached_and_within_limits_side_by_side(runs):
    rows = {r["limits"]: r for r in read_runs_csv(runs / "plain" / "runs.csv")}
    assert rows["35 deg"]["status"] == rows["100 deg"]["status"] == "reached"
    assert rows["35 deg"]["max_joint_limit_excess_rad"] > math.radians(1)
    assert rows["100 deg"]["max_joint_limit_excess_rad"] <= LIMIT_TOLERANCE_RAD
    text = (runs / "plain" / "summary.md").read_text()
    assert _summary_cells(text) == {"35 deg": "1/1, 0/1", "100 deg": "1/1, 1/1"}
    assert "reached 2; reached within joint limits 1" in text
    assert "Runs that did not reach" not in text


def test_limit_excess_fails_scores_the_excess_run_failed(runs, capsys):
    rows = {r["limits"]: r for r in read_runs_csv(runs / "strict" / "runs.csv")}
    assert rows["35 deg"]["status"] == "failed" and rows["35 deg"]["reason_code"] == LIMIT_REASON_CODE
    assert rows["100 deg"]["status"] == "reached"
    text = (runs / "strict" / "summary.md").read_text()
    assert _summary_cells(text) == {"35 deg": "0/1, 0/1", "100 deg": "1/1, 1/1"}
    assert f"failure, 0/1 ({LIMIT_REASON_CODE})" in text
    assert "a limit excess counts as a failure" in text
    # The runs were the plain spec's (same keys): none ran again, and the runs' own files
    # keep their outcome, so that resuming from runs.csv alone still finds them complete.
    plain = read_runs_csv(runs / "plain" / "runs.csv")
    assert {r["session"] for r in rows.values()} == {r["session"] for r in plain}
    shutil.rmtree(runs / "strict" / "runs")
    assert main(["compare", str(runs / "strict.yaml"), "--out", str(runs / "strict"), "--quiet", "--no-charts"]) == 0
    assert "ran 0, kept 2" in capsys.readouterr().out
    again = {r["limits"]: r for r in read_runs_csv(runs / "strict" / "runs.csv")}
    assert again["35 deg"]["status"] == "failed" and again["100 deg"]["status"] == "reached"


def test_limit_excess_fails_must_be_a_bool(workdir):
    spec = write_spec(workdir, SPEC.format(extra="limit_excess_fails: yes please\n"))
    with pytest.raises(ConfigError, match="limit_excess_fails: must be true or false"):
        load_spec(spec)
    assert load_spec(write_spec(workdir, SPEC.format(extra=""))).limit_excess_fails is False


def test_the_relative_tables_name_time_and_iterations_in_their_own_words():
    from fps_qp.harness.summary import relative_change
    assert relative_change(0.8, 1.0) == "20.0 % faster"
    assert relative_change(80, 100, ("fewer", "more", "as many")) == "20.0 % fewer"
    assert relative_change(250, 100, ("fewer", "more", "as many")) == "2.50 x as many"
    assert relative_change(100, 100) == "same"
