"""The README's shell commands run as written, each block in a fresh folder.

The quick start is ``make demo`` / ``make test``, which create a virtualenv: too costly for
a test. What is tested instead: the Makefile's ``demo`` recipe is the ``fps-qp run``
command the README describes (config, output folder, figures), and that command, run in a
temporary folder, prints the README's line and writes the files the README lists. Every
``fps-qp`` line of the README's ``sh`` and ``bash`` blocks runs in a temporary folder holding
``experiments/`` and ``urdf/`` (the commands of one block in order, as a reader types
them), with the current interpreter's ``fps-qp`` for ``.venv/bin/fps-qp``. Two kinds are
shortened: a ``compare`` of a whole spec takes minutes, so each spec is checked to resolve
every cell, and the smallest one (``solvers.yaml``) runs end to end at one repeat; a
``play`` or ``live`` on a serial port needs the rig, and is left out; a ``view`` that serves
until Ctrl-C is left to ``tests/viz`` (which replays a run headless), and a ``live`` runs for
one second on any free port.
"""

from __future__ import annotations

import json
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from fps_qp.harness import build_cells, load_spec
from fps_qp.harness.records import read_runs_csv

from ..conftest import REPO

README = (REPO / "README.md").read_text()
FPS_QP = str(Path(sys.executable).with_name("fps-qp"))
PNG = b"\x89PNG\r\n\x1a\n"


def _sh_blocks(text: str) -> list[list[str]]:
    """The commands of each ``sh`` or ``bash`` block: continuation lines joined, comments dropped."""
    blocks = []
    for body in re.findall(r"```(?:sh|bash)\n(.*?)```", text, re.S):
        commands = []
        for line in body.replace("\\\n", " ").splitlines():
            words = shlex.split(line, comments=True)
            if words:
                commands.append(words)
        blocks.append(commands)
    return blocks


BLOCKS = _sh_blocks(README)
FPS_QP_BLOCKS = [b for b in BLOCKS if any(c[0].endswith("fps-qp") for c in b)]


def _folder(tmp_path: Path) -> Path:
    """A reader's working folder: the repository's experiments and URDFs, nothing else."""
    for name in ("experiments", "urdf"):
        (tmp_path / name).symlink_to(REPO / name)
    return tmp_path


def _fps_qp(args: list[str], cwd: Path, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([FPS_QP, *args], cwd=cwd, capture_output=True, text=True, timeout=timeout)


# -- the quick start -----------------------------------------------------------------------

def _demo_recipe() -> list[str]:
    makefile = (REPO / "Makefile").read_text()
    recipe = re.search(r"^demo:.*\n((?:\t.*\n)+)", makefile, re.M)
    assert recipe, "the Makefile has a demo target"
    (line,) = recipe.group(1).strip().splitlines()
    return shlex.split(line.replace("$(BIN)/", ""))


def test_the_quick_start_is_make_demo_and_make_test():
    assert [c for c in BLOCKS[0]] == [["make", "demo"], ["make", "test"]]
    assert re.search(r"^test: .*\n\t\$\(BIN\)/python -m pytest ", (REPO / "Makefile").read_text(), re.M)


def test_make_demo_runs_the_command_the_readme_names():
    recipe = _demo_recipe()
    assert recipe == ["fps-qp", "run", "experiments/case_study_2.yaml", "--out", "runs/case_study_2", "--plots"]
    assert "runs case study 2 -> runs/case_study_2/" in README
    example = re.search(r"`make demo` prints one line, for example\n\n```\n(.*?)\n```", README).group(1)
    assert example.endswith("-> runs/case_study_2")


def test_the_demo_command_prints_the_readme_line_and_writes_its_files(tmp_path):
    cwd = _folder(tmp_path)
    out = _fps_qp(_demo_recipe()[1:], cwd)
    assert out.returncode == 0, out.stderr
    example = re.search(r"`make demo` prints one line, for example\n\n```\n(.*?)\n```", README).group(1)
    # Everything but the loop's wall time, which is the machine's.
    mask = re.compile(r"\d+\.\d+ s,")
    assert mask.sub("T s,", out.stdout.strip()) == mask.sub("T s,", example)
    run = cwd / "runs" / "case_study_2"
    listed = re.search(r"and writes (.*?) and the figures", README, re.S).group(1)
    for name in re.findall(r"`([a-z_]+\.(?:json|csv))`", listed):
        assert (run / name).stat().st_size > 0, name
    result = json.loads((run / "result.json").read_text())
    assert result["status"] == "reached" and result["iterations"] == 623
    figures = sorted(run.glob("*.png"))
    assert {"potential_field", "arm_snapshots", "joint_angles", "tip_error"} <= {p.stem for p in figures}
    for figure in figures:
        data = figure.read_bytes()
        assert data.startswith(PNG) and len(data) > 10_000, figure.name


# -- every other fps-qp command of the README ----------------------------------------------

def test_the_readme_shows_fps_qp_commands():
    kinds = {c[1] for b in FPS_QP_BLOCKS for c in b if c[0].endswith("fps-qp")}
    assert {"run", "compare", "play"} <= kinds


def _compare_args(words: list[str]) -> tuple[str, list[str]]:
    """The spec and the ``--set`` overrides of a ``compare`` command line."""
    spec = next(w for w in words[2:] if w.endswith(".yaml"))
    sets = [words[i + 1] for i, w in enumerate(words) if w == "--set"]
    return spec, sets


@pytest.mark.parametrize("index", range(len(FPS_QP_BLOCKS)))
def test_a_readme_block_of_fps_qp_commands_runs(index: int, tmp_path):
    cwd = _folder(tmp_path)
    for words in FPS_QP_BLOCKS[index]:
        assert words[0] == ".venv/bin/fps-qp", words
        args = words[1:]
        if (args[0] == "play" and "--port" in args) or "--port-serial" in args:
            continue   # a serial port and a rig: tests/rig/test_rig_hardware.py, with FPS_QP_RIG_PORT
        if args[0] == "view" and "--save" not in args:
            continue   # serves until Ctrl-C: tests/viz/ replays runs through a headless client
        if args[0] == "live":
            args = [*args, "--duration", "1", "--port", "0"]
        if args[0] == "compare":
            spec_path, sets = _compare_args(words)
            spec = load_spec(cwd / spec_path)
            overrides = dict(s.split("=", 1) for s in sets)
            assert build_cells(spec, overrides), spec_path   # every cell resolves to a valid config
            if spec.name != "solvers":
                continue
            args = [*args, "--repeats", "1", "--jobs", "2", "--quiet", "--out", "runs/compare/solvers"]
        out = _fps_qp(args, cwd)
        assert out.returncode == 0, (words, out.stdout[-2000:], out.stderr[-2000:])
        if args[0] == "run":
            target = args[args.index("--out") + 1] if "--out" in args else f"runs/{Path(args[1]).stem}"
            assert out.stdout.strip().startswith("reached: ") and out.stdout.strip().endswith(f"-> {target}")
            assert json.loads((cwd / target / "result.json").read_text())["status"] == "reached"
            if "--plots" in args:
                assert list((cwd / target).glob("*.png")), words
        elif args[0] == "play":
            assert (cwd / args[args.index("--dry-run") + 1]).stat().st_size > 0
        elif args[0] == "compare":
            rows = read_runs_csv(cwd / "runs" / "compare" / "solvers" / "runs.csv")
            assert rows and all(r["status"] == "reached" for r in rows)
            assert (cwd / "runs" / "compare" / "solvers" / "summary.md").is_file()
