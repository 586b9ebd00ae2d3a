"""The ``view`` and ``live`` subcommands: help on every option, one-line errors, no viser at import."""

from __future__ import annotations

import argparse
import subprocess
import sys
import threading

import numpy as np
import pytest

pytest.importorskip("viser")
pytest.importorskip("trimesh")
from hypothesis import given, settings
from hypothesis import strategies as st

from fps_qp.cli import build_parser, main
from fps_qp.viz.panels import marked_series

from .conftest import ROOT


def subparser(name: str) -> argparse.ArgumentParser:
    parser = build_parser()
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return action.choices[name]


@pytest.mark.parametrize("name", ["view", "live"])
def test_every_option_has_help(name: str) -> None:
    for action in subparser(name)._actions:
        assert action.help, f"fps-qp {name} {action.option_strings or action.dest} has no help"


def one_line_error(capsys, argv: list[str]) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("fps-qp: error: ")
    return err


def test_bad_inputs_are_one_line(capsys, tmp_path, cs2_run) -> None:
    assert "no such run folder" in one_line_error(capsys, ["view", str(tmp_path / "missing")])
    assert "no result.json" in one_line_error(capsys, ["view", str(tmp_path)])
    assert "--port: a port is 0..65535" in one_line_error(capsys, ["view", str(cs2_run), "--port", "70000"])
    assert "--port: not a port number" in one_line_error(capsys, ["view", str(cs2_run), "--port", "http"])
    assert "--at" in one_line_error(capsys, ["view", str(cs2_run), "--at", "-1"])
    config = str(ROOT / "experiments" / "case_study_2.yaml")
    assert "--rate" in one_line_error(capsys, ["live", config, "--rate", "0"])
    assert "--rate" in one_line_error(capsys, ["live", config, "--rate", "5000"])
    assert "--tick-log" in one_line_error(capsys, ["live", config, "--port", "0", "--tick-log", str(tmp_path)])
    assert "--port-serial: give --rig" in one_line_error(capsys, ["live", config, "--port-serial", "/dev/null"])
    rig = tmp_path / "rig.yaml"
    rig.write_text("ids: [1, 2, 3]\n")
    assert "3 servo(s)" in one_line_error(capsys, ["live", config, "--rig", str(rig), "--port", "0"])


def test_without_viser_the_commands_say_how_to_install_it(capsys, monkeypatch, cs2_run) -> None:
    monkeypatch.setitem(sys.modules, "viser", None)     # import viser raises ImportError
    err = one_line_error(capsys, ["view", str(cs2_run)])
    assert "fps-qp view needs the viz extra: pip install 'fps-qp[viz]'" in err
    err = one_line_error(capsys, ["live", str(ROOT / "experiments" / "case_study_2.yaml")])
    assert "fps-qp live needs the viz extra" in err


def test_save_writes_the_recording_and_exits(capsys, tmp_path, cs2_run) -> None:
    out = tmp_path / "replay.viser"
    assert main(["view", str(cs2_run), "--port", "0", "--save", str(out)]) == 0
    assert out.stat().st_size > 1000
    assert "playbackPath=replay.viser" in capsys.readouterr().out


def test_view_prints_the_url_and_stops(capsys, cs2_run) -> None:
    from fps_qp.viz.cli import cmd_view

    stop = threading.Event()
    args = subparser("view").parse_args([str(cs2_run), "--port", "0", "--at", "1.5"])
    stop.set()     # serve, print, and stop at the first check
    assert cmd_view(args, stop) == 0
    out = capsys.readouterr().out
    assert " at http://localhost:" in out and "(Ctrl-C stops)" in out


def test_live_runs_for_its_duration(capsys, tmp_path) -> None:
    log = tmp_path / "ticks.csv"
    argv = ["live", str(ROOT / "experiments" / "case_study_2.yaml"), "--port", "0", "--duration", "0.2",
            "--tick-log", str(log)]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "fps-qp live: " in out and " ticks in " in out
    assert len(log.read_text().splitlines()) >= 2


def test_the_parser_does_not_import_viser() -> None:
    code = ("import sys, fps_qp, fps_qp.cli as c; c.build_parser(); "
            "print(sorted(m for m in ('viser', 'trimesh', 'websockets') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-1e3, 1e3), min_size=2, max_size=30), st.floats(0, 1))
def test_the_mark_is_a_vertical_line_and_the_curves_are_unchanged(values, where) -> None:
    t = np.arange(len(values), dtype=float) * 0.1
    y = np.array(values)
    at = where * t[-1]
    out_t, out_y, mark = marked_series(t, [y], at)
    assert len(out_t) == len(out_y) == len(mark) == len(t) + 3
    assert np.all(np.diff(out_t) >= 0) and np.all(np.isfinite(out_y)) and np.all(np.isfinite(mark))
    # One sample of the mark is 1 (the top of its scale), at `at`, between two at 0 there:
    # a vertical line; the curve passes through its value at `at` there.
    (top,) = np.flatnonzero(mark)
    inserted = [top - 1, top, top + 1]
    assert np.all(out_t[inserted] == at) and mark[top] == 1.0
    np.testing.assert_allclose(out_y[inserted], np.interp(at, t, y))
    # Every original sample is kept, in order.
    kept = np.delete(np.arange(len(out_t)), inserted)
    np.testing.assert_array_equal(out_t[kept], t)
    np.testing.assert_array_equal(out_y[kept], y)
