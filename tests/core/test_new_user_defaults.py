"""A new user's rough edges (issue 14): 3-D defaults that run, a well-formed key table, help
on every command-line option."""

from __future__ import annotations

import argparse
import dataclasses
import re

import numpy as np
import pytest

from fps_qp.build import build_controller, default_start
from fps_qp.cli import build_parser, main
from fps_qp.config import config_from_dict, describe_keys
from fps_qp.planning import grid_cell_count
from fps_qp.planning.settings import RESOLUTION_3D
from fps_qp.runner import MAX_GRID_CELLS, run

from ..conftest import REPO

PANDA_FROM_THE_DOCS = {"robot": {"example_robot_data": "panda"}, "scene": {"goal": [0.4, 0.2, 0.4]}}


@pytest.mark.parametrize("arm", ["panda", "ur5"])
def test_a_3d_config_without_start_pose_or_resolution_reaches(arm: str) -> None:
    config = config_from_dict({**PANDA_FROM_THE_DOCS, "robot": {"example_robot_data": arm}})
    assert config.planner.resolution == RESOLUTION_3D
    result = run(config)
    assert result.reached, result.reason
    assert result.final_error_m <= config.controller.tolerance


def test_the_3d_default_start_is_the_limits_midpoint_when_that_is_less_singular() -> None:
    controller = build_controller(config_from_dict(PANDA_FROM_THE_DOCS))
    robot = controller.robot
    middle = 0.5 * (robot.lower + robot.upper)
    np.testing.assert_array_equal(controller.q0, middle)
    assert controller.fault_at(controller.q0) is None
    smallest = np.linalg.svd(robot.state(middle).tip_jacobian, compute_uv=False)[-1]
    zero = np.clip(np.zeros(robot.n), robot.lower, robot.upper)
    assert smallest > np.linalg.svd(robot.state(zero).tip_jacobian, compute_uv=False)[-1] > 0


def test_a_3d_arm_whose_default_starts_are_singular_is_refused_in_one_line(tmp_path, capsys) -> None:
    path = tmp_path / "pendulum.yaml"
    path.write_text("robot: {example_robot_data: double_pendulum_continuous}\nscene: {goal: [0.1, 0.0, 0.1]}\n")
    assert main(["run", str(path), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "robot.initial_q_deg" in err and "give a start pose" in err
    assert not (tmp_path / "out" / "result.json").exists()


def test_planar_defaults_do_not_move() -> None:
    chain = config_from_dict({"robot": {"planar_chain": {}}})
    urdf = config_from_dict({"robot": {"urdf": "planar_5link.urdf"}})
    for config in (chain, urdf):
        assert config.planner.resolution == 0.002
        controller = build_controller(config)
        np.testing.assert_array_equal(controller.q0, np.zeros(controller.robot.n))
    assert default_start(chain, build_controller(chain).robot).tolist() == [0.0] * 5


def test_a_given_resolution_or_start_pose_is_kept_in_3d() -> None:
    config = config_from_dict({**PANDA_FROM_THE_DOCS, "planner": {"resolution": 0.02},
                               "robot": {"example_robot_data": "panda", "initial_q_deg": [0, -45, 0, -135, 0, 90, 45]}})
    assert config.planner.resolution == 0.02
    np.testing.assert_allclose(build_controller(config).q0, np.radians([0, -45, 0, -135, 0, 90, 45]))
    forced = config_from_dict({"robot": {"planar_chain": {}}, "controller": {"task": "position"},
                               "scene": {"goal": [0.1, 0.1, 0.0]}})
    assert forced.planner.resolution == RESOLUTION_3D


UNIT = re.compile(r"^[a-zA-Z0-9/^*.() -]*$")


def test_every_unit_in_the_key_table_is_a_unit_expression() -> None:
    rows = describe_keys()
    assert rows
    for key, _, unit, _ in rows:
        assert UNIT.match(unit), f"{key}: unit {unit!r}"
    units = {key: unit for key, _, unit, _ in rows}
    assert units["planner.attractive_gain"] == "1/m" and units["planner.potential_weight"] == ""
    assert units["planner.repulsive_gain"] == "m^2"


@pytest.mark.parametrize("key, choices", [
    ("controller.method", ("fps", "wln", "ggpm", "clik")),
    ("controller.task", ("auto", "planar", "position", "pose")),
    ("planner.algorithm", ("astar", "descent", "none")),
    ("fps.function", ("linear", "geometric")),
    ("controller.damper_form", ("step", "neo")),
    ("fps.when_slow", ("decrease", "increase")),
    ("robot.collision", ("capsules", "urdf")),
])
def test_keys_with_choices_list_them(key: str, choices: tuple[str, ...]) -> None:
    doc = {row[0]: row[3] for row in describe_keys()}[key]
    listed = re.search(r"One of: (.*)\.$", doc)
    assert listed, doc
    for choice in choices:
        assert f"`{choice}`" in listed.group(1)


def test_the_key_table_documents_the_obstacle_entry_format() -> None:
    doc = {row[0]: row[3] for row in describe_keys()}["scene.obstacles"]
    assert "{center: [x, y], radius: r}" in doc and "shape: sphere" in doc
    defaults = {row[0]: row[1] for row in describe_keys()}
    assert defaults["planner.resolution"] == "0.002 (planar), 0.01 (3-D)"


def test_experiments_readme_holds_the_current_key_table(capsys) -> None:
    assert main(["config-keys"]) == 0
    table = capsys.readouterr().out
    assert table in (REPO / "experiments" / "README.md").read_text(), \
        "regenerate the key table of experiments/README.md with fps-qp config-keys"


def _undocumented(parser: argparse.ArgumentParser, path: str) -> list[str]:
    missing = []
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            helps = {choice.dest: choice.help for choice in action._choices_actions}
            for name, sub in action.choices.items():
                if not helps.get(name):
                    missing.append(f"{path} {name}")
                missing += _undocumented(sub, f"{path} {name}")
        elif not isinstance(action, (argparse._HelpAction, argparse._VersionAction)) and not action.help:
            missing.append(f"{path} {'/'.join(action.option_strings) or action.dest}")
    return missing


def test_every_subcommand_and_option_has_a_help_string() -> None:
    assert _undocumented(build_parser(), "fps-qp") == []


def test_the_3d_resolution_fits_the_grid_cap() -> None:
    config = config_from_dict(PANDA_FROM_THE_DOCS)
    controller = build_controller(config)
    start = controller.space.measure(controller.evaluate(controller.q0).state)
    base = controller.evaluate(controller.q0).state.joint_points[0]
    planner = dataclasses.replace(config.planner, max_reach=controller.robot.reach)
    assert grid_cell_count(planner, start, controller.scene.goal, base) < MAX_GRID_CELLS
    assert grid_cell_count(dataclasses.replace(planner, resolution=0.002), start, controller.scene.goal, base) \
        > MAX_GRID_CELLS
