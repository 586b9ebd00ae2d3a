"""Properties and fuzzing over random scenes and random inputs.

- Random arms (2-30 links), obstacle sets, weights, methods and FPS parameters: every run
  reaches its goal or fails with a listed reason, within its budget, and the figures of its
  ``result.json`` equal a recomputation from ``trajectory.csv`` and the robot model.
- Random mutations of a valid YAML config fed to the CLI in-process: exit 0, 1 or 2, never a
  traceback; exit 2 prints one line and writes nothing, exit 0/1 writes ``result.json``.
- Random bytes into the rig's status-packet parser: already fuzzed by
  ``tests/rig/test_rig_protocol.py`` (``test_stream_parser_never_raises``,
  ``test_parse_status_only_raises_comm_errors``); not duplicated here.
"""

from __future__ import annotations

import copy
import math
import tempfile
from pathlib import Path

import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fps_qp.config import config_from_dict
from fps_qp.results import REASON_CODES
from fps_qp.runner import run

from .helpers import check_result_files, cli, small_config

MAX_ITERATIONS = 250


@st.composite
def scenarios(draw):
    n = draw(st.integers(2, 30))
    reach = draw(st.floats(0.2, 0.4))
    angle = draw(st.floats(-math.pi, math.pi))
    goal = [f * reach for f in (math.cos(angle), math.sin(angle))]
    goal = [g * draw(st.floats(0.15, 0.98)) for g in goal]
    # Obstacles off the stretched start (at >= 0.5 rad and >= 8 cm from the base: >= 3.8 cm
    # from the +x axis); starts in collision are tested in test_scene_checks.
    obstacles = [{"center": [r * math.cos(a), r * math.sin(a)], "radius": radius}
                 for a, r, radius in draw(st.lists(st.tuples(st.floats(0.5, 2 * math.pi - 0.5),
                                                             st.floats(0.08, reach), st.floats(0.004, 0.03)),
                                                   max_size=5))]
    method = draw(st.sampled_from(["fps", "wln", "ggpm", "clik"]))
    qp = method in ("fps", "wln") and draw(st.booleans())
    function = draw(st.sampled_from(["linear", "geometric", "quadratic"]))
    max_count = draw(st.integers(1, 100))
    controller = {"method": method, "solver": "daqp" if qp else "closed-form",
                  "hard_joint_limits": qp and draw(st.booleans()),
                  "max_iterations": MAX_ITERATIONS, "stall_iterations": draw(st.sampled_from([0, 60])),
                  "max_wall_time_s": 5.0, "tolerance": draw(st.floats(0.002, 0.02))}
    if qp and obstacles and draw(st.booleans()):
        controller.update(obstacle_dampers=True, safety_distance=0.002, damper_influence=0.03)
    return {
        "robot": {"planar_chain": {"links": n, "link_length": reach / n,
                                   "joint_limit_deg": draw(st.floats(30.0, 180.0))}},
        "scene": {"goal": goal, "obstacles": obstacles, "obstacle_influence": draw(st.floats(0.0, 0.05))},
        "planner": {"resolution": 0.008, "algorithm": draw(st.sampled_from(["astar", "descent"]))},
        "controller": controller,
        "weights": {"primary": draw(st.floats(1e2, 1e8)), "obstacle": draw(st.one_of(st.just(0.0), st.floats(1e3, 1e8))),
                    "joint_limit": draw(st.floats(0.0, 100.0)), "damping": draw(st.floats(1e-2, 1e3))},
        "fps": {"max_count": max_count, "min_count": draw(st.integers(0, max_count - 1)), "function": function,
                "step": draw(st.floats(1.01, 3.0) if function == "geometric" else st.floats(0.01, 2.0)),
                "scale_min": draw(st.floats(0.01, 1.0)), "scale_max": draw(st.floats(1.0, 50.0)),
                "tasks": draw(st.lists(st.sampled_from(["primary", "obstacle", "joint_limit", "damping"]),
                                       min_size=1, max_size=4, unique=True)),
                "when_slow": draw(st.sampled_from(["decrease", "increase"]))},
    }


@settings(max_examples=50, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scenarios())
def test_random_runs_reach_or_fail_with_a_reason_and_report_true_figures(data) -> None:
    config = config_from_dict(data)
    with tempfile.TemporaryDirectory() as tmp:
        result = run(config, out_dir=tmp)
        assert result.status in ("reached", "failed")
        assert (result.reason_code is None) == (result.status == "reached")
        assert result.reason_code is None or (result.reason_code in REASON_CODES and result.reason)
        assert result.iterations <= MAX_ITERATIONS
        assert result.wall_time_s <= 5.0 + 1.0
        if result.reached:
            assert result.final_error_m <= config.controller.tolerance + 1e-12
        doc = check_result_files(Path(tmp), config=config)
        assert doc["waypoints_reached"] <= doc["waypoints"]


# -- mutations of a valid YAML config, through the CLI --------------------------------------

BASE = small_config(controller={"max_iterations": 200, "stall_iterations": 50, "max_wall_time_s": 2.0},
                    planner={"resolution": 0.008})

JUNK = st.one_of(st.none(), st.booleans(), st.integers(-10**20, 10**20), st.floats(allow_nan=True),
                 st.text(max_size=8), st.lists(st.integers(-3, 3), max_size=3),
                 st.dictionaries(st.text(max_size=4), st.integers(), max_size=2))


def _paths(node, prefix=()):
    """Every path into the nested dicts/lists of a config."""
    out = [prefix] if prefix else []
    if isinstance(node, dict):
        for key, value in node.items():
            out += _paths(value, prefix + (key,))
    elif isinstance(node, list):
        for i, value in enumerate(node):
            out += _paths(value, prefix + (i,))
    return out


def _parent(root, path):
    node = root
    for part in path[:-1]:
        node = node[part]
    return node


def _mutate(data, draw) -> dict:
    doc = copy.deepcopy(BASE)
    for _ in range(draw(st.integers(1, 3))):
        paths = _paths(doc)
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        parent = _parent(doc, path)
        op = draw(st.sampled_from(["drop", "retype", "junk_key", "perturb"]))
        if op == "drop":
            del parent[path[-1]]
        elif op == "retype":
            parent[path[-1]] = draw(JUNK)
        elif op == "junk_key":
            target = parent[path[-1]] if isinstance(parent[path[-1]], dict) else parent
            if isinstance(target, dict):
                target[draw(st.text(min_size=1, max_size=10))] = draw(JUNK)
        else:
            value = parent[path[-1]]
            if isinstance(value, (int, float)) and not isinstance(value, bool):
                factor = draw(st.sampled_from([-1.0, 0.0, 0.5, 2.0, 1e-3, 1e3, math.nan, math.inf]))
                new = value * factor
                parent[path[-1]] = int(new) if isinstance(value, int) and math.isfinite(new) else new
    return doc


def _check_cli(text: str) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        config = Path(tmp) / "mutated.yaml"
        config.write_text(text)
        out = Path(tmp) / "out"
        code, stdout, stderr = cli(["run", str(config), "--out", str(out), "--quiet",
                                    "--set", "controller.max_wall_time_s=0.5"])
        assert "Traceback" not in stderr and "Traceback" not in stdout
        assert code in (0, 1, 2), (code, stderr)
        if code == 2:
            lines = stderr.strip().splitlines()
            assert len(lines) == 1 and lines[0].startswith("fps-qp: error: "), stderr
            assert not out.exists()
        else:
            assert (out / "result.json").is_file() and stderr == ""


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.data())
def test_mutated_configs_exit_0_1_or_2_never_a_traceback(data) -> None:
    doc = _mutate(None, data.draw)
    _check_cli(yaml.safe_dump(doc, sort_keys=False, allow_unicode=True))


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.data())
def test_text_level_corruption_of_a_config_exits_0_1_or_2(data) -> None:
    text = yaml.safe_dump(BASE, sort_keys=False)
    for _ in range(data.draw(st.integers(1, 4))):
        at = data.draw(st.integers(0, len(text)))
        kind = data.draw(st.sampled_from(["insert", "delete", "replace"]))
        junk = data.draw(st.text(alphabet=st.sampled_from(list(":-[]{}#&*!|>'\"%@`,?\t\n ") + list("a1.")), max_size=4))
        if kind == "insert":
            text = text[:at] + junk + text[at:]
        elif kind == "delete":
            text = text[:at] + text[at + len(junk) + 1:]
        else:
            text = text[:at] + junk + text[at + len(junk):]
    _check_cli(text)
