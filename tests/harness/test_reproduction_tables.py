"""REPRODUCTION.md's tables are the ones ``experiments/results/reproduction_tables.py``
prints from the committed ``runs.csv`` files (issue 14: every number traceable)."""

from __future__ import annotations

import contextlib
import importlib.util
import io
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
SCRIPT = REPO / "experiments" / "results" / "reproduction_tables.py"
REPRODUCTION = (REPO / "REPRODUCTION.md").read_text()


def _script():
    spec = importlib.util.spec_from_file_location("reproduction_tables", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _blocks(text: str) -> list[list[str]]:
    """The markdown tables of ``text``, each as its lines."""
    blocks, current = [], []
    for line in text.splitlines() + [""]:
        if line.startswith("|"):
            current.append(line)
        elif current:
            blocks.append(current)
            current = []
    return blocks


@pytest.fixture(scope="module")
def printed() -> dict[str, list[list[str]]]:
    module = _script()
    out = {}
    for name, make in module.TABLES.items():
        out[name] = _blocks(make())
    return out


# The printed tables REPRODUCTION.md shows verbatim: (table name, index of the table).
SHOWN = [("claim1", 0), ("tables_k1", 0), ("tables_k1", 1), ("tables_k1", 2), ("tables_k1", 3),
         ("tables_k10", 0), ("tables_k10", 1), ("tables_default", 0), ("tables_default", 1), ("claim3", 0), ("claim2", 0), ("claim2", 2),
         ("variants", 0), ("variants", 1), ("variants", 2)]


@pytest.mark.parametrize("name, index", SHOWN)
def test_a_table_of_reproduction_md_is_printed_from_the_data(printed, name, index):
    table = "\n".join(printed[name][index])
    assert table in REPRODUCTION, f"REPRODUCTION.md does not show `{name}` table {index} as printed:\n{table}"


def test_the_path_clearance_of_a_run_folder(tmp_path):
    (tmp_path / "result.json").write_text(
        '{"config": {"scene": {"obstacles": [{"center": [0.1, 0.0], "radius": 0.01}]}}}')
    (tmp_path / "path.csv").write_text("x,y\n0.0,0.0\n0.05,0.03\n")
    text = _script().path_clearance(str(tmp_path))
    assert text.endswith("obstacle 1 at (100, 0) mm: 48.3 mm")   # sqrt(0.05^2 + 0.03^2) - 0.01
