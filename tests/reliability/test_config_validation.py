"""Config validation: every key is checked for type, range, shape and spelling; every bad
input is a ConfigError naming the key and the file, and the CLI exits 2 with one line."""

from __future__ import annotations

import dataclasses
import math
import re
import types
import typing

import pytest

from fps_qp.config import MAX_LINKS, config_from_dict, load_config
from fps_qp.config.schema import FOREIGN_META, SECTIONS
from fps_qp.errors import ConfigError
from fps_qp.methods.solvers import available_solvers
from fps_qp.runner import MAX_GRID_CELLS, run

from .helpers import CS2, assert_one_line_error, cli, small_config, write_config


def _leaf_keys():
    """``(dotted key, type hint, metadata)`` of every scalar/list key of the schema."""
    rows = []

    def walk(cls, prefix):
        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            hint = hints[f.name]
            key = f"{prefix}.{f.name}"
            inner = [a for a in typing.get_args(hint) if a is not type(None)] \
                if typing.get_origin(hint) in (typing.Union, types.UnionType) else [hint]
            if len(inner) == 1 and dataclasses.is_dataclass(inner[0]):
                walk(inner[0], key)
                continue
            rows.append((key, inner[0], f.metadata or FOREIGN_META.get(cls, {}).get(f.name, {})))

    for name, cls in SECTIONS.items():
        walk(cls, name)
    return rows


LEAVES = _leaf_keys()


def _error_of(overrides: dict) -> ConfigError:
    with pytest.raises(ConfigError) as info:
        load_config(CS2, overrides)
    return info.value


def _wrong_type_value(hint, meta):
    if hint is bool:
        return "maybe"
    if hint in (int, float):
        return "abc"
    if hint is str:
        return 3
    # tuples: a scalar where a list is wanted (a word where one value for all is allowed)
    return "abc" if meta.get("scalar") else 3


@pytest.mark.parametrize("key, hint, meta", LEAVES, ids=[k for k, _, _ in LEAVES])
def test_every_key_rejects_a_wrong_type_naming_the_key_and_file(key, hint, meta) -> None:
    err = _error_of({key: _wrong_type_value(hint, meta)})
    assert err.key == key or (key.startswith("robot.") and err.key.startswith("robot")), str(err)
    assert err.file == str(CS2)
    assert str(err).startswith(f"{CS2}: ")


RANGED = [(k, m) for k, h, m in LEAVES if h in (int, float) and (m.get("lo") is not None or m.get("hi") is not None)]


@pytest.mark.parametrize("key, meta", RANGED, ids=[k for k, _ in RANGED])
def test_every_ranged_key_rejects_a_value_out_of_range(key, meta) -> None:
    bad = []
    if meta.get("lo") is not None:
        bad.append(meta["lo"] if meta.get("lo_open") else meta["lo"] - 1)
    if meta.get("hi") is not None:
        bad.append(meta["hi"] + 1)
    for value in bad:
        err = _error_of({key: value})
        assert err.key == key, str(err)
        assert "must be" in err.why


FLOATS = [k for k, h, _ in LEAVES if h is float]


@pytest.mark.parametrize("key", FLOATS)
@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_every_number_rejects_nan_and_inf(key, value) -> None:
    err = _error_of({key: value})
    assert err.key == key and "finite" in err.why, str(err)


def test_nan_and_inf_in_yaml_lists_are_rejected(tmp_path) -> None:
    for text, key in [("scene:\n  goal: [.nan, 0.1]\n", "scene.goal[0]"),
                      ("scene:\n  goal: [0.1, .inf]\n", "scene.goal[1]"),
                      ("scene:\n  obstacles:\n    - {center: [0.1, -.inf], radius: 0.01}\n", "scene.obstacles[0].center[1]"),
                      ("robot:\n  planar_chain: {}\n  initial_q_deg: [0, 0, .NaN, 0, 0]\n", "robot.initial_q_deg[2]"),
                      ("planner:\n  workspace: [-1, 1, -1, .inf]\n", "planner.workspace[3]")]:
        body = text if text.startswith("robot") else "robot:\n  planar_chain: {}\n" + text
        path = write_config(tmp_path, body)
        code, out, err = cli(["run", str(path), "--out", str(tmp_path / "never"), "--quiet"])
        assert_one_line_error(code, err, f"{key}: must be finite", str(path))
        assert not (tmp_path / "never").exists()


@pytest.mark.parametrize("overrides, key, fragment", [
    # shapes
    ({"scene.goal": [0.1]}, "scene.goal", "must have 2 values"),
    ({"scene.obstacles": [{"center": [0.1], "radius": 0.01}]}, "scene.obstacles[0].center", "must have 2 values"),
    ({"scene.obstacles": [{"center": [0.1, 0.1], "radius": 0}]}, "scene.obstacles[0].radius", "must be > 0"),
    ({"scene.obstacles": [{"center": [0.1, 0.1], "radius": -0.01}]}, "scene.obstacles[0].radius", "must be > 0"),
    ({"scene.obstacles": [3]}, "scene.obstacles[0]", "must be a mapping"),
    ({"scene.obstacles": {"center": [0, 0]}}, "scene.obstacles", "must be a list"),
    ({"scene.obstacle_influence": -0.001}, "scene.obstacle_influence", "must be >= 0"),
    ({"weights.primary": -1}, "weights.primary", "must be >= 0"),
    ({"planner.workspace": [0, 1]}, "planner.workspace", "must have 4 values"),
    # spelling, everywhere
    ({"controler.method": "wln"}, "controler", "did you mean 'controller'"),
    ({"controller.tolerence": 0.01}, "controller.tolerence", "did you mean 'tolerance'"),
    ({"scene.obstacles": [{"centre": [0.1, 0.1], "radius": 0.01}]}, "scene.obstacles[0].centre", "did you mean 'center'"),
    ({"planner.resolutoin": 0.01}, "planner.resolutoin", "did you mean 'resolution'"),
    ({"fps.max_cont": 30}, "fps.max_cont", "did you mean 'max_count'"),
    ({"robot.planar_chain": {"link": 3}}, "robot.planar_chain.link", "did you mean 'links'"),
    ({"weights.zzz": 1}, "weights.zzz", "valid keys: primary"),
    # choices
    ({"controller.method": "newton"}, "controller.method", "must be one of clik, fps, ggpm, wln"),
    ({"planner.algorithm": "dijkstra"}, "planner.algorithm", "must be one of astar, descent"),
    ({"fps.function": "cubic"}, "fps.function", "must be one of linear, geometric, quadratic"),
    ({"fps.when_slow": "up"}, "fps.when_slow", "must be one of decrease, increase"),
    ({"fps.tasks": ["primery"]}, "fps.tasks[0]", "did you mean 'primary'"),
    # relations between keys, named on the key to change
    ({"fps.max_count": 5, "fps.min_count": 5}, "fps.max_count", "must be > fps.min_count (5)"),
    ({"fps.step": 0.9}, "fps.step", "must be > 1 for the geometric function"),
    ({"fps.scale_min": 1.5}, "fps.scale_min", "must be <= 1"),
    ({"fps.scale_max": 0.5}, "fps.scale_max", "must be >= 1"),
    ({"planner.resolution": 0}, "planner.resolution", "must be > 0"),
    ({"planner.max_reach": 0.1, "planner.min_reach": 0.2}, "planner.max_reach", "must be > planner.min_reach"),
    ({"planner.workspace": [0, 0.001, 0, 1]}, "planner.workspace", "span at least one cell"),
    ({"controller.obstacle_dampers": True, "controller.safety_distance": 0.05}, "controller.damper_influence",
     "must be > controller.safety_distance"),
    ({"controller.hard_joint_limits": True, "controller.solver": "closed-form"}, "controller.hard_joint_limits",
     "hard constraints need the QP form"),
    ({"robot.planar_chain.links": MAX_LINKS + 1}, "robot.planar_chain.links", f"must be <= {MAX_LINKS}"),
    ({"robot.planar_chain.links": 2.5}, "robot.planar_chain.links", "must be an integer"),
    ({"controller.max_iterations": True}, "controller.max_iterations", "must be an integer"),
    ({"controller.hard_joint_limits": 1}, "controller.hard_joint_limits", "must be true or false"),
])
def test_bad_values_name_their_full_dotted_key(overrides, key, fragment) -> None:
    err = _error_of(overrides)
    assert err.key == key, str(err)
    assert fragment in str(err)
    assert err.file == str(CS2)


def test_unknown_solver_lists_the_installed_ones() -> None:
    err = _error_of({"controller.solver": "gurobi"})
    assert err.key == "controller.solver"
    for name in ["closed-form", *available_solvers()]:
        assert name in err.why


def test_initial_angle_outside_its_limit_exits_2(tmp_path) -> None:
    code, out, err = cli(["run", str(CS2), "--out", str(tmp_path / "o"), "--quiet",
                          "--set", "robot.initial_q_deg=[0, 0, 0, -100.5, 0]"])
    assert_one_line_error(code, err, "robot.initial_q_deg", "joint4 = -100.5 deg is outside its limits")
    assert not (tmp_path / "o").exists()


def test_initial_configuration_needs_one_value_per_joint() -> None:
    config = config_from_dict(small_config(robot={"initial_q_deg": [0, 0, 0]}))
    with pytest.raises(ConfigError, match=r"robot.initial_q_deg: needs one value per joint \(4\), got 3"):
        run(config)


# -- the file itself -----------------------------------------------------------------------

def _write_bytes(path, data: bytes):
    path.write_bytes(data)
    return path


@pytest.mark.parametrize("setup, fragment", [
    (lambda d: d / "missing.yaml", "config file not found"),
    (lambda d: (d / "adir").mkdir() or d / "adir", "is a directory, not a config file"),
    (lambda d: write_config(d, ""), "give exactly one of robot.planar_chain, robot.urdf and robot.example_robot_data"),
    (lambda d: write_config(d, "# only a comment\n"), "give exactly one of robot.planar_chain, robot.urdf and robot.example_robot_data"),
    (lambda d: write_config(d, "- robot\n- scene\n"), "the top level must be a mapping of sections, got list"),
    (lambda d: write_config(d, "just a string\n"), "the top level must be a mapping of sections, got str"),
    (lambda d: write_config(d, "robot:\n  planar_chain: {links: 3\nscene:\n  goal: [1, 2]\n"),
     "YAML syntax error at line 3"),
    (lambda d: write_config(d, "robot:\n\tplanar_chain: {}\n"), "YAML syntax error at line 2"),
    (lambda d: _write_bytes(d / "latin1.yaml", "robot:\n  end_effector: t\xeate\n".encode("latin-1")),
     "is not UTF-8 text (byte 0xEA"),
    (lambda d: _write_bytes(d / "bytes.yaml", bytes(range(256))), "is not UTF-8 text"),
    (lambda d: write_config(d, "robot: 3\n"), "robot: must be a mapping, got int 3"),
    (lambda d: write_config(d, "robot:\n  planar_chain: {}\nscene:\n  obstacles:\n    - {center:[0,0],radius:0.1}\n"),
     "YAML needs a space after the colon"),
])
def test_bad_files_exit_2_with_one_line_naming_the_file(tmp_path, setup, fragment) -> None:
    path = setup(tmp_path)
    out = tmp_path / "never"
    code, stdout, err = cli(["run", str(path), "--out", str(out), "--quiet"])
    assert_one_line_error(code, err, fragment, str(path))
    assert not out.exists() and stdout == ""


@pytest.mark.parametrize("sets, fragment", [
    (["controller=3"], "controller: must be a mapping, got int 3"),
    (["controller.tolerance.value=1"], "controller.tolerance: is not a section"),
    (["controller.foo.bar=1"], "controller.foo: unknown key"),
    (["nosuch=1"], "nosuch: unknown key"),
    (["=1"], "--set needs dotted.key=value"),
    (["controller.tolerance"], "--set needs dotted.key=value"),
    (["controller..tolerance=1"], "without empty parts"),
    (["controller.tolerance=[1"], "value '[1': YAML syntax error at line 1"),
    (["controller.tolerance="], "controller.tolerance: must be a number, got None"),
    (["scene.goal.x=1"], "scene.goal: is not a section"),
])
def test_bad_overrides_exit_2_with_one_line(tmp_path, sets, fragment) -> None:
    argv = ["run", str(CS2), "--out", str(tmp_path / "never"), "--quiet"]
    for item in sets:
        argv += ["--set", item]
    code, out, err = cli(argv)
    assert_one_line_error(code, err, fragment)
    assert not (tmp_path / "never").exists()


# -- URDF ----------------------------------------------------------------------------------

URDF_5 = (CS2.parent.parent / "urdf" / "planar_5link.urdf")


@pytest.mark.parametrize("content, key, fragment", [
    (b"", "robot.urdf", "does not load as URDF"),
    (b"not xml at all", "robot.urdf", "not well-formed XML"),
    (b"\xff\xfe<robot", "robot.urdf", "not well-formed XML"),
    (b"<html><body/></html>", "robot.urdf", "the root element is <html>"),
    (b'<robot name="r"><link name="base_link"/></robot>', "robot.end_effector", "no frame named 'tip'"),
    (None, "robot.urdf", "URDF file not found"),
])
def test_a_urdf_that_does_not_load_exits_2_naming_the_key(tmp_path, content, key, fragment) -> None:
    urdf = tmp_path / "arm.urdf"
    if content is not None:
        urdf.write_bytes(content)
    config = write_config(tmp_path, {"robot": {"urdf": "arm.urdf"}})
    code, out, err = cli(["run", str(config), "--out", str(tmp_path / "never"), "--quiet"])
    assert_one_line_error(code, err, f"{key}: ", fragment, str(config))
    assert not (tmp_path / "never").exists()


def test_a_missing_end_effector_frame_names_robot_end_effector(tmp_path) -> None:
    code, out, err = cli(["run", str(CS2), "--out", str(tmp_path / "never"), "--quiet",
                          "--set", "robot.end_effector=gripper"])
    assert_one_line_error(code, err, "robot.end_effector: ", "no frame named 'gripper'", "tip")


def test_a_urdf_with_too_many_joints_is_refused_before_it_is_built(tmp_path) -> None:
    from fps_qp.urdf import planar_chain_urdf
    (tmp_path / "big.urdf").write_text(planar_chain_urdf(MAX_LINKS + 1, 0.001, 100.0))
    config = write_config(tmp_path, {"robot": {"urdf": "big.urdf"}})
    code, out, err = cli(["run", str(config), "--out", str(tmp_path / "never"), "--quiet"])
    assert_one_line_error(code, err, "robot.urdf: ", f"{MAX_LINKS + 1} movable joints")


def test_a_planner_grid_too_large_to_build_exits_2(tmp_path) -> None:
    for item, key in [("planner.resolution=1e-5", "planner.resolution"),
                      ("planner.workspace=[-100, 100, -100, 100]", "planner.workspace")]:
        code, out, err = cli(["run", str(CS2), "--out", str(tmp_path / "never"), "--quiet", "--set", item])
        assert_one_line_error(code, err, f"{key}: the planner grid would have", f"{MAX_GRID_CELLS:,}")
        assert not (tmp_path / "never").exists()
        # the resolution the message suggests does fit
        fits = re.search(r"coarsen planner.resolution \(to ([0-9.e-]+) m or more here\)", err).group(1)
        code, out, err = cli(["run", str(CS2), "--out", str(tmp_path / "fits"), "--quiet", "--set", item,
                              "--set", f"planner.resolution={fits}", "--set", "controller.max_iterations=1"])
        assert "the planner grid would have" not in err, err


def test_config_replace_validates_again() -> None:
    config = load_config(CS2)
    with pytest.raises(ConfigError, match="fps.max_count: must be > fps.min_count"):
        config.replace({"fps.max_count": 1})
    with pytest.raises(ConfigError, match="controller.tolerance: must be > 0"):
        config.replace(["controller.tolerance=0"])


@pytest.mark.parametrize("overrides, key", [
    ({"robot.planar_chain.link_length": 1e154}, "robot.planar_chain.link_length"),
    ({"scene.goal": [1e200, 0.0]}, "scene.goal[0]"),
    ({"scene.obstacles": [{"center": [0.1, -1e5], "radius": 0.01}]}, "scene.obstacles[0].center[1]"),
    ({"scene.obstacles": [{"center": [0.1, 0.1], "radius": 1e9}]}, "scene.obstacles[0].radius"),
    ({"planner.resolution": 1e154}, "planner.resolution"),
    ({"planner.workspace": [-1e300, 1, -1, 1]}, "planner.workspace[0]"),
    ({"controller.tolerance": 1e4}, "controller.tolerance"),
])
def test_absurd_lengths_are_refused_before_they_overflow(overrides, key) -> None:
    err = _error_of(overrides)
    assert err.key == key and "must be a length within" in err.why, str(err)


def test_a_key_with_control_characters_still_gives_one_line(tmp_path) -> None:
    path = write_config(tmp_path, 'robot:\n  planar_chain: {}\n  "bad\\nkey\\x1e": 1\n')
    code, out, err = cli(["run", str(path), "--out", str(tmp_path / "never"), "--quiet"])
    assert_one_line_error(code, err, "robot.bad\\nkey\\x1e: unknown key")
