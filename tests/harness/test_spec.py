"""Spec features: axes forms, named bundles, exclusions, run keys, reference deviation."""

from __future__ import annotations

from pathlib import Path

import pytest

from fps_qp.errors import ConfigError
from fps_qp.harness import build_cells, load_spec
from fps_qp.harness.summary import add_q_deviation, format_cell
from fps_qp.methods.solvers import available_solvers

from .conftest import write_spec


def test_axes_bundles_exclude_and_shared_keys(workdir):
    spec = load_spec(write_spec(workdir, """\
        base: base.yaml
        axes:
          method: {key: controller.method, values: [fps, wln]}
          arm:
            short: {robot.planar_chain.link_length: 0.06, robot.initial_q_deg: [30, 20, 20, 20, 10]}
            long: {robot.planar_chain.link_length: 0.067}
          fps.max_count: [20, 40]
        exclude:
          - {method: fps, arm: short}
        """))
    cells = build_cells(spec)
    assert len(cells) == 2 * 2 * 2 - 2
    by = {(c.labels["method"], c.labels["arm"], c.labels["fps.max_count"]): c for c in cells}
    assert by[("wln", "short", "20")].config.robot.planar_chain.link_length == 0.06
    assert by[("fps", "long", "40")].config.fps.max_count == 40
    # fps settings do not change a WLN run: those cells share their runs; FPS cells do not.
    assert by[("wln", "long", "20")].key == by[("wln", "long", "40")].key
    assert by[("fps", "long", "20")].key != by[("fps", "long", "40")].key


def test_installed_solvers_axis(workdir):
    spec = load_spec(write_spec(workdir, """\
        base: base.yaml
        axes:
          solver: {key: controller.solver, values: installed}
        """))
    assert spec.axis("solver").labels == available_solvers()


def test_run_key_ignores_the_urdf_path_but_not_its_content(workdir, tmp_path):
    from fps_qp import load_config
    from fps_qp.harness import run_key
    from fps_qp.urdf import planar_chain_urdf
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir(), b.mkdir()
    (a / "arm.urdf").write_text(planar_chain_urdf(5, 0.067, 100.0))
    (b / "arm.urdf").write_text(planar_chain_urdf(5, 0.067, 100.0))
    key_a = run_key(load_config(workdir / "base.yaml", {"robot.urdf": str(a / "arm.urdf")}))
    key_b = run_key(load_config(workdir / "base.yaml", {"robot.urdf": str(b / "arm.urdf")}))
    assert key_a == key_b
    (b / "arm.urdf").write_text(planar_chain_urdf(5, 0.06, 100.0))
    assert run_key(load_config(workdir / "base.yaml", {"robot.urdf": str(b / "arm.urdf")})) != key_a


def test_cell_that_cannot_run_is_rejected_before_anything_runs(workdir):
    spec = load_spec(write_spec(workdir, """\
        base: base.yaml
        axes:
          controller.solver: [closed-form]
          controller.hard_joint_limits: [true]
        """))
    with pytest.raises(ConfigError, match="hard constraints need the QP form.*in cell"):
        build_cells(spec)


def test_q_deviation_against_the_reference_value(workdir):
    spec = load_spec(write_spec(workdir, """\
        base: base.yaml
        axes:
          solver: {key: controller.solver, values: [closed-form, daqp]}
        reference: {solver: daqp}
        """))
    rows = [{"solver": "daqp", "control": "", "repeat": 1, "q_final_rad": "0.1 0.2"},
            {"solver": "closed-form", "control": "", "repeat": 1, "q_final_rad": "0.1 0.25"}]
    add_q_deviation(rows, spec)
    assert rows[0]["q_deviation_rad"] == 0.0
    assert rows[1]["q_deviation_rad"] == pytest.approx(0.05)


def test_format_cell_failure_and_partial():
    failed = [{"status": "failed", "reason_code": "collision", "wall_time_s": 1.0}] * 3
    assert format_cell(failed, "wall_time_s") == "failure, 0/3 (collision)"
    mixed = [{"status": "reached", "reason_code": None, "wall_time_s": 2.0},
             {"status": "failed", "reason_code": "budget", "wall_time_s": 9.0}]
    assert format_cell(mixed, "wall_time_s") == "2.00, 1/2"
