"""Every committed run config and comparison spec states the keys whose defaults may change.

Issue 11: ``controller.gain`` and ``fps.when_slow`` are pinned in every file under
``experiments/``, so that a change of their defaults does not move a committed result.
A spec pins a key in every cell: in its ``set``, or in the value of an axis that cell takes.
"""

from __future__ import annotations

import itertools
from pathlib import Path

import pytest

from fps_qp.config import load_config, yaml_load
from fps_qp.harness.spec import load_spec
from fps_qp.rig.config import load_rig_config

EXPERIMENTS = Path(__file__).resolve().parents[2] / "experiments"
PINNED = ("controller.gain", "fps.when_slow")
RIG_CONFIGS = {"rig.yaml"}
FILES = sorted(p for p in EXPERIMENTS.glob("*.yaml") if p.name not in RIG_CONFIGS)


def _unpinned(path: Path) -> list[str]:
    """What ``path`` leaves to a default: ``"key"`` (run config) or ``"cell: key"`` (spec)."""
    data = yaml_load(path.read_text())
    if "axes" not in data:
        load_config(path)   # a run config indeed
        return [k for k in PINNED
                if not (isinstance(data.get(k.split(".")[0]), dict) and k.split(".")[1] in data[k.split(".")[0]])]
    spec = load_spec(path)
    missing = []
    for combo in itertools.product(*(axis.values for axis in spec.axes)):
        labels = {axis.name: value.label for axis, value in zip(spec.axes, combo)}
        if any(all(labels[a] in allowed for a, allowed in rule.items()) for rule in spec.exclude):
            continue
        stated = set(spec.overrides).union(*(value.overrides for value in combo))
        missing += [f"{labels}: {k}" for k in PINNED if k not in stated]
    return missing


def test_the_experiments_are_all_checked():
    names = {p.name for p in FILES}
    assert {"case_study_1.yaml", "case_study_2.yaml", "panda_spheres.yaml", "ur5_shelf.yaml",
            "case_studies.yaml", "paper_tables.yaml", "fps_variants.yaml", "solvers.yaml",
            "panda.yaml"} <= names
    for name in RIG_CONFIGS:
        load_rig_config(EXPERIMENTS / name)   # a rig config, not a run config left out


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.name)
def test_every_committed_file_pins_the_changing_defaults(path: Path):
    assert _unpinned(path) == []


def test_a_file_that_leaves_a_key_to_its_default_is_caught(tmp_path: Path):
    base = (EXPERIMENTS / "case_study_2.yaml").read_text().replace("../urdf/", f"{EXPERIMENTS.parent}/urdf/")
    (tmp_path / "base.yaml").write_text(base.replace("  gain: 10.0", "  # gain left out"))
    assert _unpinned(tmp_path / "base.yaml") == ["controller.gain"]
    (tmp_path / "spec.yaml").write_text(
        "base: base.yaml\nset: {fps.when_slow: decrease}\n"
        "axes:\n  profile:\n    fast: {controller.gain: 10.0}\n    default: {}\n")
    assert _unpinned(tmp_path / "spec.yaml") == ["{'profile': 'default'}: controller.gain"]
