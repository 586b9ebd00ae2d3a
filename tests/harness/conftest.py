"""Fixtures of the harness tests: a small, fast scene and specs built on it.

The scene is a 5-link arm that starts bent (not stretched, so no singular start), a goal
10 cm away and one obstacle; a run takes about 100 iterations.
"""

from __future__ import annotations

import textwrap
from pathlib import Path

import pytest

BASE = """\
robot:
  planar_chain: {links: 5, link_length: 0.067, joint_limit_deg: 100}
  initial_q_deg: [30, 20, 20, 20, 10]
scene:
  goal: [0.05, 0.22]
  obstacles:
    - {center: [0.2, 0.2], radius: 0.012}
  obstacle_influence: 0.02
controller:
  method: fps
  gain: 10
planner:
  resolution: 0.004
"""

SMOKE = """\
base: base.yaml
repeats: 2
jobs: 2
budget_s: 20
axes:
  controller.method: [fps, wln]
  arm:
    5 links: {robot.planar_chain.links: 5}
  d0:
    key: scene.obstacle_influence
    values: [0.02]
    labels: [20 mm]
controls:
  - name: const
tables:
  - {title: "Smoke {d0}", rows: controller.method, columns: arm, baseline: wln}
"""


@pytest.fixture
def workdir(tmp_path: Path) -> Path:
    (tmp_path / "base.yaml").write_text(BASE)
    return tmp_path


def write_spec(workdir: Path, text: str, name: str = "spec.yaml") -> Path:
    path = workdir / name
    path.write_text(textwrap.dedent(text))
    return path


@pytest.fixture
def smoke_spec(workdir: Path) -> Path:
    return write_spec(workdir, SMOKE, "smoke.yaml")
