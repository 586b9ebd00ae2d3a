"""Issue 13, class 6: ``--set`` never silently changes what a run means.

A missing URDF is an error, never the bundled one in its place (a bare name found nowhere
else is the bundled one); a path given with ``--set`` resolves against the working
directory, one in a config or a spec against that file; an error about a ``--set`` value
names the command line; ``robot.link_radii`` takes one value for all links.
"""

from __future__ import annotations

import json
import shutil

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fps_qp.build import build_robot
from fps_qp.config import COMMAND_LINE, load_config
from fps_qp.errors import ConfigError
from fps_qp.harness.spec import load_spec
from fps_qp.robot import bundled_urdf
from fps_qp.urdf import planar_chain_urdf

from .helpers import CS2, assert_one_line_error, cli, write_config
from .test_config_validation import LEAVES

URDF_5 = bundled_urdf("planar_5link.urdf")


def _quick(argv: list[str]) -> list[str]:
    return [*argv, "--quiet", "--set", "controller.method=wln"]


@pytest.mark.parametrize("value", ["foo/planar_5link.urdf", "./foo/planar_5link.urdf", "../nowhere/planar_5link.urdf",
                                   "/no/such/dir/planar_5link.urdf", "foo/", "missing.urdf"])
def test_a_missing_urdf_is_an_error_never_the_bundled_one(tmp_path, monkeypatch, value) -> None:
    monkeypatch.chdir(tmp_path)
    (tmp_path / "foo").mkdir()
    code, out, err = cli(_quick(["run", str(CS2), "--out", "o", "--set", f"robot.urdf={value}"]))
    assert_one_line_error(code, err, f"{COMMAND_LINE}: robot.urdf: ")
    assert "not found" in err or "is a directory" in err
    assert not (tmp_path / "o").exists()


def test_a_bare_bundled_name_found_nowhere_else_is_the_bundled_urdf(tmp_path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    code, out, err = cli(_quick(["run", str(CS2), "--out", "o", "--set", "robot.urdf=planar_5link.urdf"]))
    assert code == 0, err
    assert json.loads((tmp_path / "o" / "result.json").read_text())["config"]["robot"]["urdf"] == str(URDF_5)


@pytest.mark.parametrize("spelling", ["arm.urdf", "./arm.urdf", "sub/../arm.urdf"])
def test_a_set_path_resolves_against_the_working_directory(tmp_path, monkeypatch, spelling) -> None:
    """The working directory and the config's folder both hold an ``arm.urdf``: --set
    takes the working directory's (and records it), the config file its own."""
    work, configs = tmp_path / "work", tmp_path / "configs"
    (work / "sub").mkdir(parents=True)
    configs.mkdir()
    (work / "arm.urdf").write_text(planar_chain_urdf(4, 0.08))
    (configs / "arm.urdf").write_text(planar_chain_urdf(6, 0.05))
    config = write_config(configs, {"robot": {"urdf": "arm.urdf"}, "scene": {"goal": [0.1, 0.15]},
                                    "controller": {"method": "wln"}})
    monkeypatch.chdir(work)
    assert load_config(config).robot.urdf == str(configs / "arm.urdf")
    assert build_robot(load_config(config)).n == 6
    set_config = load_config(config, [f"robot.urdf={spelling}"])
    assert set_config.robot.urdf == str(work / spelling) and build_robot(set_config).n == 4
    code, out, err = cli(["run", str(config), "--out", "o", "--quiet", "--set", f"robot.urdf={spelling}"])
    assert code in (0, 1), err
    doc = json.loads((work / "o" / "result.json").read_text())
    assert doc["config"]["robot"]["urdf"] == str(work / spelling) and len(doc["joint_names"]) == 4


def test_a_spec_path_resolves_against_the_spec_and_a_missing_one_names_the_spec_key(tmp_path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    (tmp_path / "specs").mkdir()
    shutil.copy(URDF_5, tmp_path / "specs" / "arm.urdf")
    spec = tmp_path / "specs" / "spec.yaml"
    spec.write_text(f"base: {CS2}\naxes:\n  arm:\n    five: {{robot.urdf: arm.urdf}}\n")
    assert load_spec(spec).axes[0].values[0].overrides["robot.urdf"] == str(tmp_path / "specs" / "arm.urdf")
    spec.write_text(f"base: {CS2}\naxes:\n  arm:\n    five: {{robot.urdf: foo/planar_5link.urdf}}\n")
    code, out, err = cli(["compare", str(spec), "--out", "o", "--quiet"])
    assert_one_line_error(code, err, f"{spec}: axes.arm.five.robot.urdf: URDF file not found")
    spec.write_text(f"base: {CS2}\naxes:\n  robot.urdf: [arm.urdf, nowhere/arm.urdf]\n")
    code, out, err = cli(["compare", str(spec), "--out", "o", "--quiet"])
    assert_one_line_error(code, err, f"{spec}: axes.robot.urdf.values[1]: URDF file not found")
    assert not (tmp_path / "o").exists()


def test_compare_set_resolves_against_the_working_directory_too(tmp_path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    code, out, err = cli(["compare", str(CS2.parent / "case_studies.yaml"), "--out", "o", "--quiet",
                          "--set", "robot.urdf=foo/planar_5link.urdf"])
    assert_one_line_error(code, err, f"{COMMAND_LINE}: robot.urdf: URDF file not found", str(tmp_path / "foo"))
    assert not (tmp_path / "o").exists()


def _bad_value(hint, meta):
    if hint is bool:
        return "maybe"
    if hint in (int, float):
        return "abc"
    if hint is str:
        return "[1, 2]"
    return "abc" if meta.get("scalar") else "3"


@pytest.mark.parametrize("key, hint, meta", LEAVES, ids=[k for k, _, _ in LEAVES])
def test_an_error_about_a_set_value_names_the_command_line(tmp_path, key, hint, meta) -> None:
    code, out, err = cli(["run", str(CS2), "--out", str(tmp_path / "o"), "--quiet", "--set",
                          f"{key}={_bad_value(hint, meta)}"])
    assert_one_line_error(code, err, f"fps-qp: error: {COMMAND_LINE}: {key}")
    assert str(CS2) not in err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("item, key, fragment", [
    ("robot.initial_q_deg=[0, 0]", "robot.initial_q_deg", "needs one value per joint (5)"),
    ("robot.initial_q_deg=[0, 0, 0, 0, 170]", "robot.initial_q_deg", "outside its limits"),
    ("robot.end_effector=gripper", "robot.end_effector", "no frame named 'gripper'"),
    ("robot.link_radii=[0.01, 0.02]", "robot.link_radii", "needs one value per link (5)"),
    ("weights.task_axes=[1, 1, 1]", "weights.task_axes", "the planar task has 2 rows"),
    ("scene.goal=[0.1, 0.1, 0.1]", "scene.goal", "the planar task needs 2 values"),
    ("controller.gain=-1", "controller.gain", "must be > 0"),
    ("controller.tolerance.x=1", "controller.tolerance", "is not a section"),
])
def test_errors_found_while_building_name_the_command_line_too(tmp_path, item, key, fragment) -> None:
    code, out, err = cli(["run", str(CS2), "--out", str(tmp_path / "o"), "--quiet", "--set", item])
    assert_one_line_error(code, err, f"{COMMAND_LINE}: {key}: ", fragment)


def test_an_error_about_the_files_own_value_still_names_the_file(tmp_path) -> None:
    config = write_config(tmp_path, {"robot": {"planar_chain": {}, "initial_q_deg": [0, 0]}})
    code, out, err = cli(["run", str(config), "--out", str(tmp_path / "o"), "--quiet", "--set", "controller.gain=2"])
    assert_one_line_error(code, err, f"{config}: robot.initial_q_deg: needs one value per joint")
    with pytest.raises(ConfigError) as info:
        load_config(CS2, {"controller.gain": -1})      # a dict is read as if written in the file
    assert info.value.file == str(CS2)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(radius=st.floats(0.0, 0.01), links=st.integers(1, 8), form=st.sampled_from(["file", "set", "list"]))
def test_one_link_radius_for_all_links_is_accepted(tmp_path_factory, radius, links, form) -> None:
    base = {"robot": {"planar_chain": {"links": links}}}
    if form == "file":
        base["robot"]["link_radii"] = radius
    config = write_config(tmp_path_factory.mktemp("r"), base)
    overrides = [f"robot.link_radii={radius!r}"] if form == "set" else (
        [f"robot.link_radii=[{radius!r}]"] if form == "list" else [])
    robot = build_robot(load_config(config, overrides))
    assert list(robot.link_radii) == [radius] * links


@pytest.mark.parametrize("value", [-0.01, "-1e-9", float("nan")])
def test_a_negative_link_radius_is_refused_as_one_value_or_in_a_list(value) -> None:
    for given_value in (value, [0.01, value]):
        with pytest.raises(ConfigError, match=r"robot.link_radii(\[\d\])?: must be"):
            load_config(CS2, {"robot.link_radii": given_value if not isinstance(value, str) else float(value)})


def test_a_harness_can_say_which_of_its_merged_keys_came_from_the_command_line() -> None:
    merged = {"controller.gain": -1.0, "controller.tolerance": 0.01}     # a spec's and --set's
    with pytest.raises(ConfigError) as info:
        load_config(CS2, merged, command_line=["controller.gain"])
    assert info.value.file == COMMAND_LINE
    config = load_config(CS2, {"robot.initial_q_deg": [0, 0]}, command_line=["robot.initial_q_deg"])
    assert config.origin("robot.initial_q_deg") == COMMAND_LINE and config.origin("scene.goal") == str(CS2)
    assert config.replace({"controller.gain": 2.0}).origin("robot.initial_q_deg") == COMMAND_LINE
