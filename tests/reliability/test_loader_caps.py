"""Issue 13, class 1: inputs that would exhaust the machine are rejected, exit 2 and one line.

One loader reads configs, ``--set`` values, compare specs and rig.yaml
(:mod:`fps_qp.config.reading`); it caps file size, nesting depth, alias expansion, scalar
and integer length, and refuses a key given twice. Error messages quote values through a
bounded ``repr``. The cases that would take the machine's memory if a cap regressed run in
a subprocess under ``RLIMIT_AS`` (:func:`.hostile_inputs.run_limited`); the others run the
CLI in-process. Each class is tried with the issue's case and generated variants.
"""

from __future__ import annotations

import random
import time

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fps_qp.config import load_config, short_repr, yaml_load
from fps_qp.config.reading import MAX_DEPTH, MAX_FILE_BYTES, MAX_INT_CHARS, MAX_NODES
from fps_qp.errors import ConfigError

from .helpers import CS2, assert_one_line_error, cli, write_config
from .hostile_inputs import alias_bomb, alias_bomb_block, deep_block, deep_flow, long_integers, run_limited
from .test_config_validation import LEAVES

CHAIN = "robot:\n  planar_chain: {}\n"
RUN = ["run", "config.yaml", "--out", "out", "--quiet"]
SPEC_HEAD = f"base: {CS2}\naxes:\n  controller.method: [wln]\n"


def _bomb_cases() -> dict[str, dict]:
    """The issue's alias bomb in a config, through --set, in a spec and in rig.yaml, and
    generated bombs (depth, width, lists or mappings) in many places."""
    laughs = alias_bomb(9, 10)
    cases = {
        "issue: config": {"kind": "cli", "argv": RUN, "files": {"config.yaml": CHAIN + alias_bomb_block(9, 10)}},
        "issue: --set": {"kind": "cli", "argv": ["run", str(CS2), "--out", "out", "--quiet", "--set",
                                                 f"scene.goal={laughs}"]},
        "issue: rig.yaml": {"kind": "cli", "argv": ["play", "no-run", "--rig", "rig.yaml", "--dry-run", "x.hex"],
                            "files": {"rig.yaml": alias_bomb_block(9, 10)}},
        "issue: spec": {"kind": "cli", "argv": ["compare", "spec.yaml", "--out", "out", "--quiet"],
                        "files": {"spec.yaml": SPEC_HEAD + f"set: {{controller.gain: {laughs}}}\n"}},
    }
    rng = random.Random(13)
    config_places = ["scene:\n  goal: {}\n", "nosuch: {}\n", "robot:\n  planar_chain: {{}}\n  initial_q_deg: {}\n",
                     "scene:\n  obstacles: {}\n", "controller:\n  gain: {}\n", "controller: {}\n"]
    set_keys = ["scene.goal", "controller.gain", "nosuch.key", "robot.link_radii", "robot.locked_joints"]
    spec_places = ["set: {{controller.gain: {}}}\n", "name: {}\n", "tables: {}\n", "repeats: {}\n"]
    rig_places = ["ids: {}\n", "port: {}\n", "joint_limits_deg: {}\n", "nosuch: {}\n"]
    for i in range(24):
        levels, width, mapping = rng.randint(5, 9), rng.randint(7, 16), rng.random() < 0.3
        if width ** levels <= MAX_NODES:
            levels += 2
        bomb = alias_bomb(levels, width, mapping)
        where = i % 4
        name = f"generated {i}: {levels} levels x {width}{' mappings' if mapping else ''}"
        if where == 0:
            text = rng.choice(config_places).format(bomb)
            body = text if text.startswith("robot") else CHAIN + text
            cases[name] = {"kind": "cli", "argv": RUN, "files": {"config.yaml": body}}
        elif where == 1:
            argv = ["run", str(CS2), "--out", "out", "--quiet", "--set", f"{rng.choice(set_keys)}={bomb}"]
            cases[name] = {"kind": "cli", "argv": argv}
        elif where == 2:
            cases[name] = {"kind": "cli", "argv": ["compare", "spec.yaml", "--out", "out", "--quiet"],
                           "files": {"spec.yaml": SPEC_HEAD + rng.choice(spec_places).format(bomb)}}
        else:
            cases[name] = {"kind": "rig", "text": rng.choice(rig_places).format(bomb)}
    return cases


def _value_cases() -> dict[str, dict]:
    """A value whose repr is unbounded (2^40 leaves) given from Python to every config key,
    to the rig's keys and to a spec's: the message quotes it bounded."""
    cases = {f"config {key}": {"kind": "value", "target": "config", "key": key, "depth": 40}
             for key, _, _ in LEAVES}
    cases.update({f"rig {key}": {"kind": "value", "target": "rig", "key": key, "depth": 40}
                  for key in ("port", "ids", "signs", "offsets_deg", "joint_limits_deg", "speed_limit_rad_s",
                              "on_stop", "nosuch")})
    cases.update({f"spec {key}": {"kind": "value", "target": "spec", "key": key, "depth": 40}
                  for key in ("name", "set", "repeats", "exclude", "tables", "reference", "spread", "budget_s")})
    return cases


BOMBS = _bomb_cases()
VALUES = _value_cases()


@pytest.fixture(scope="module")
def limited(tmp_path_factory) -> dict[str, dict]:
    """Every memory-hungry case, run once under the memory limit."""
    cases = {**BOMBS, **VALUES}
    answers = run_limited(list(cases.values()), tmp_path_factory.mktemp("limited"))
    return dict(zip(cases, answers))


@pytest.mark.parametrize("name", list(BOMBS))
def test_an_alias_bomb_is_refused_under_a_memory_limit(limited, name) -> None:
    answer = limited[name]
    assert answer["crash"] is None, answer["crash"]
    assert answer["seconds"] < 10
    if BOMBS[name]["kind"] == "rig":
        assert "YAML refused" in answer["error"] and "expands to more than" in answer["error"]
        return
    assert_one_line_error(answer["code"], answer["stderr"], "YAML refused", "expands to more than")
    assert len(answer["stderr"]) < 1000


@pytest.mark.parametrize("name", list(VALUES))
def test_a_value_with_an_unbounded_repr_gives_a_bounded_message(limited, name) -> None:
    answer = limited[name]
    assert answer["crash"] is None, answer["crash"]
    assert answer["error"] is not None and len(answer["error"]) < 600, answer["error"]
    assert answer["seconds"] < 5


# -- nesting, numbers, size, duplicates: in-process ------------------------------------------

@pytest.mark.parametrize("depth", [MAX_DEPTH + 1, 100, 5000, 100_000])
@pytest.mark.parametrize("form", ["list", "mapping", "block"])
def test_nesting_deeper_than_the_cap_is_refused(tmp_path, depth, form) -> None:
    if form == "block":
        text = CHAIN + "controller:\n" + "".join("  " + line + "\n" for line in deep_block(min(depth, 600)).splitlines())
    else:
        text = CHAIN + "controller:\n  gain: " + deep_flow(depth, form == "mapping") + "\n"
    path = write_config(tmp_path, text)
    code, out, err = cli(["run", str(path), "--out", str(tmp_path / "out"), "--quiet"])
    assert_one_line_error(code, err, str(path), f"nested deeper than {MAX_DEPTH} levels")
    assert not (tmp_path / "out").exists()


def test_nesting_within_the_cap_still_parses() -> None:
    assert yaml_load(deep_flow(MAX_DEPTH - 1)) is not None


@pytest.mark.parametrize("literal", long_integers(random.Random(400), 12))
def test_an_integer_too_long_to_be_a_number_is_refused(tmp_path, literal) -> None:
    for argv, where in [
        (["run", str(write_config(tmp_path, CHAIN + f"controller:\n  max_iterations: {literal}\n")),
          "--out", str(tmp_path / "out"), "--quiet"], "config"),
        (["run", str(CS2), "--out", str(tmp_path / "out"), "--quiet", "--set", f"controller.gain={literal}"], "--set"),
    ]:
        code, out, err = cli(argv)
        assert_one_line_error(code, err, "YAML refused", f"at most {MAX_INT_CHARS} are accepted")
        assert not (tmp_path / "out").exists()
        assert len(err) < 500, where


def test_an_integer_of_twenty_characters_is_still_a_number_and_checked() -> None:
    with pytest.raises(ConfigError, match="controller.max_iterations: must be an integer within"):
        load_config(CS2, ["controller.max_iterations=10000000000000000000"])
    with pytest.raises(ConfigError, match="controller.gain: must be finite"):
        load_config(CS2, {"controller.gain": 10 ** 400})                      # from Python: no OverflowError
    assert load_config(CS2, ["controller.gain=12"]).controller.gain == 12.0


@pytest.mark.parametrize("padding", [MAX_FILE_BYTES + 1, 3 * MAX_FILE_BYTES])
def test_a_file_larger_than_the_cap_is_refused_unread(tmp_path, padding) -> None:
    path = write_config(tmp_path, CHAIN + "#" * padding + "\n")
    code, out, err = cli(["run", str(path), "--out", str(tmp_path / "out"), "--quiet"])
    assert_one_line_error(code, err, str(path), f"is larger than {MAX_FILE_BYTES:,} bytes")


@settings(max_examples=40, deadline=None)
@given(st.lists(st.sampled_from(["robot", "scene", "controller", "goal", "gain", "x", "1", "0x1", "true"]),
                min_size=2, max_size=6),
       st.data())
def test_a_key_given_twice_is_refused_wherever_it_is(keys, data) -> None:
    """Any mapping of the document, at any depth, with a repeated key (as text or as the
    same value: ``1`` and ``0x1``)."""
    repeat = data.draw(st.sampled_from(keys))
    depth = data.draw(st.integers(0, 3))
    body = "".join(f"{k}_{i}: {i}\n" for i, k in enumerate(keys)) + f"{repeat}: 1\n{repeat}: 2\n"
    text = "".join(f"{'  ' * d}level{d}:\n" for d in range(depth)) + "".join(
        "  " * depth + line + "\n" for line in body.splitlines())
    with pytest.raises(Exception) as info:
        yaml_load(text)
    assert "duplicate key" in str(info.value) and f"line {depth + len(keys) + 1}" in str(info.value)


@pytest.mark.parametrize("where, text", [
    ("config", CHAIN + "controller:\n  gain: 1\n  gain: 2\n"),
    ("config", "robot:\n  planar_chain: {}\nrobot:\n  urdf: x.urdf\n"),
    ("config", CHAIN + "scene:\n  obstacles:\n    - {center: [0.1, 0.1], radius: 0.01, radius: 0.02}\n"),
    ("spec", SPEC_HEAD + "repeats: 2\nrepeats: 3\n"),
    ("rig", "ids: [1, 2]\nids: [3, 4]\n"),
])
def test_duplicate_keys_are_an_error_in_configs_specs_and_rig_yaml(tmp_path, where, text) -> None:
    path = write_config(tmp_path, text, name="input.yaml")
    argv = {"config": ["run", str(path)], "spec": ["compare", str(path)],
            "rig": ["play", str(tmp_path / "no-run"), "--rig", str(path), "--dry-run", str(tmp_path / "x.hex")]}[where]
    code, out, err = cli([*argv, "--out", str(tmp_path / "out"), "--quiet"] if where != "rig" else argv)
    assert_one_line_error(code, err, str(path), "duplicate key")
    assert not (tmp_path / "out").exists() and not (tmp_path / "x.hex").exists()


def test_merge_keys_may_still_be_overridden() -> None:
    assert yaml_load("base: &b {gain: 1, tolerance: 0.01}\ncontroller:\n  <<: *b\n  gain: 2\n")["controller"] == \
        {"gain": 2, "tolerance": 0.01}


def test_an_alias_inside_its_own_anchor_is_refused() -> None:
    with pytest.raises(Exception, match="an alias inside the anchor it names"):
        yaml_load("a: &a [1, *a]\n")


# -- messages never quote an unbounded value ---------------------------------------------------

@settings(max_examples=60, deadline=None)
@given(st.recursive(st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=2000),
                    lambda inner: st.lists(inner, max_size=50) | st.dictionaries(st.text(max_size=50), inner,
                                                                                 max_size=20),
                    max_leaves=500))
def test_short_repr_is_bounded(value) -> None:
    assert len(short_repr(value)) <= 120


def test_short_repr_does_not_walk_what_it_leaves_out() -> None:
    from .hostile_inputs import self_nested

    start = time.perf_counter()
    text = short_repr(self_nested(60))      # 2^60 leaves
    assert time.perf_counter() - start < 0.1 and len(text) <= 120
    assert "bits" in short_repr(10 ** 5000)  # no ValueError for an integer too long to print


@pytest.mark.parametrize("key, hint", [(k, h) for k, h, _ in LEAVES if h is not str], ids=[k for k, h, _ in LEAVES if h is not str])
def test_every_key_quotes_a_huge_wrong_value_bounded_through_set(tmp_path, key, hint) -> None:
    huge = "x" * 9000          # under the scalar cap: the message must cut it
    code, out, err = cli(["run", str(CS2), "--out", str(tmp_path / "out"), "--quiet", "--set", f"{key}={huge}"])
    assert_one_line_error(code, err, key)
    assert len(err) < 500


# -- absurd sizes ----------------------------------------------------------------------------

@pytest.mark.parametrize("count", [1001, 5000, 100_000])
def test_absurd_obstacle_counts_are_refused_with_a_clear_message(tmp_path, count) -> None:
    obstacles = [{"center": [0.3 + i * 1e-6, 0.3], "radius": 0.001} for i in range(count)]
    with pytest.raises(ConfigError, match=f"scene.obstacles: takes at most 1,000 obstacles, got {count:,}"):
        load_config(CS2, {"scene.obstacles": obstacles})
    if count == 100_000:   # the case as a file: refused before it is parsed for 96 s
        path = write_config(tmp_path, CHAIN + "scene:\n  obstacles:\n" + "".join(
            f"    - {{center: [{0.3 + i * 1e-6}, 0.3], radius: 0.001}}\n" for i in range(count)))
        start = time.perf_counter()
        code, out, err = cli(["run", str(path), "--out", str(tmp_path / "out"), "--quiet"])
        assert_one_line_error(code, err, str(path))
        assert time.perf_counter() - start < 5


@pytest.mark.parametrize("key, value", [("robot.initial_q_deg", [0.0] * 1001), ("weights.task_axes", [1.0] * 5000),
                                        ("robot.locked_joints", {f"j{i}": 0.0 for i in range(1001)}),
                                        ("fps.tasks", ["primary"] * 2000)])
def test_every_list_key_has_the_same_cap(key, value) -> None:
    with pytest.raises(ConfigError, match=f"{key}: takes at most 1,000 values"):
        load_config(CS2, {key: value})


@pytest.mark.parametrize("text, fragment", [
    ("repeats: 100000\n", "repeats: must be <= 1,000"),
    ("jobs: 100000\n", "jobs: must be <= 1,024"),
    ("axes:\n  controller.gain: [" + ", ".join(str(1 + i) for i in range(200)) + "]\n"
     "  controller.tolerance: [" + ", ".join(f"{0.001 + i * 1e-5:.5f}" for i in range(100)) + "]\n", "sweep 20,000 cells"),
])
def test_absurd_spec_sizes_are_refused(tmp_path, text, fragment) -> None:
    head = SPEC_HEAD if not text.startswith("axes") else f"base: {CS2}\n"
    path = write_config(tmp_path, head + text, name="spec.yaml")
    code, out, err = cli(["compare", str(path), "--out", str(tmp_path / "out"), "--quiet"])
    assert_one_line_error(code, err, fragment)
    assert not (tmp_path / "out").exists()
