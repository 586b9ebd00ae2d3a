"""``fps_qp.config`` is a package of one module per concern; its public names stay where
callers import them from, and the schema's ``Config.replace`` reaches the loaders."""

from __future__ import annotations

import pytest

import fps_qp.config as config
from fps_qp.errors import ConfigError

NAMES = ("Config", "RobotConfig", "PlanarChainConfig", "SceneConfig", "ObstacleConfig", "ControllerConfig",
         "WeightsConfig", "GradientConfig", "MAX_LINKS", "FPS_TASKS", "MAX_LENGTH_M",
         "ROBOT_SOURCES", "COLLISION_MODELS", "TASK_CHOICES", "load_config", "config_from_dict",
         "config_to_dict", "parse_overrides", "yaml_load", "describe_keys")


@pytest.mark.parametrize("name", NAMES)
def test_public_names_stay_importable(name: str):
    assert getattr(config, name) is not None
    assert name in config.__all__


def test_replace_applies_overrides_and_validates_again():
    base = config.config_from_dict({"robot": {"planar_chain": {}}})
    changed = base.replace(["controller.gain=2.5", "fps.when_slow=increase"])
    assert (changed.controller.gain, changed.fps.when_slow) == (2.5, "increase")
    assert base.replace({"controller.gain": 2.5}) == changed.replace({"fps.when_slow": "decrease"})
    with pytest.raises(ConfigError) as info:
        base.replace({"controller.gain": 0})
    assert info.value.key == "controller.gain"


def test_yaml_syntax_errors_name_line_and_column(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("controller:\n  gain: [1, 2\n")
    with pytest.raises(ConfigError, match=r"YAML syntax error at line \d+, column \d+"):
        config.load_config(path)
