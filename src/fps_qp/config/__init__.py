"""Experiment configs: YAML -> frozen dataclasses, every value checked before anything runs.

The keys, their units and defaults are documented in ``experiments/README.md`` (generated
from the field metadata here by ``fps-qp config-keys``). SI units throughout: metres,
radians, seconds; degrees only where a key ends in ``_deg``.

Weights that multiply a squared length (``weights.primary``, ``weights.obstacle``) are in
1/m^2: the paper's 0.1 and 20 "per mm^2" become 1e5 and 2e7.

One module per concern: :mod:`.schema` (the sections as dataclasses, each key's unit,
range and documentation), :mod:`.validation` (plain data -> :class:`Config`),
:mod:`.loading` (config files and ``--set`` overrides), :mod:`.reading` (the one YAML loader
of configs, specs and rig.yaml, with its caps), :mod:`.keys` (the key table).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ..lazy import lazy_names

#: The submodule of each public name, imported on first use (PEP 562): the schema pulls in
#: the task, limit and method modules for its choices, which ``import fps_qp`` must not.
_LAZY = {
    **dict.fromkeys(("describe_keys",), "keys"),
    **dict.fromkeys(("apply_overrides", "load_config", "parse_overrides"), "loading"),
    **dict.fromkeys(("parse_yaml", "read_yaml_file", "short_repr", "yaml_load"), "reading"),
    **dict.fromkeys(("COLLISION_MODELS", "COMMAND_LINE", "FPS_TASKS", "MAX_ITEMS", "MAX_LENGTH_M", "MAX_LINKS",
                     "ROBOT_SOURCES", "TASK_CHOICES", "Config", "ControllerConfig", "GradientConfig",
                     "ObstacleConfig", "PlanarChainConfig", "RobotConfig", "SceneConfig", "WeightsConfig",
                     "config_to_dict"), "schema"),
    **dict.fromkeys(("config_from_dict", "resolve_paths", "resolve_urdf"), "validation"),
}

if TYPE_CHECKING:  # pragma: no cover - for type checkers and IDEs only
    from .keys import describe_keys
    from .loading import apply_overrides, load_config, parse_overrides
    from .reading import parse_yaml, read_yaml_file, short_repr, yaml_load
    from .schema import (COLLISION_MODELS, COMMAND_LINE, FPS_TASKS, MAX_ITEMS, MAX_LENGTH_M, MAX_LINKS,
                         ROBOT_SOURCES, TASK_CHOICES, Config, ControllerConfig, GradientConfig,
                         ObstacleConfig, PlanarChainConfig, RobotConfig, SceneConfig, WeightsConfig,
                         config_to_dict)
    from .validation import config_from_dict, resolve_paths, resolve_urdf


__getattr__, __dir__ = lazy_names(__name__, _LAZY, globals())

__all__ = [
    "Config", "RobotConfig", "PlanarChainConfig", "SceneConfig", "ObstacleConfig",
    "ControllerConfig", "WeightsConfig", "GradientConfig",
    "MAX_LINKS", "FPS_TASKS", "MAX_LENGTH_M", "MAX_ITEMS", "ROBOT_SOURCES", "COLLISION_MODELS",
    "TASK_CHOICES", "COMMAND_LINE",
    "load_config", "config_from_dict", "config_to_dict", "parse_overrides", "apply_overrides",
    "yaml_load", "parse_yaml", "read_yaml_file", "short_repr", "resolve_urdf", "resolve_paths",
    "describe_keys",
]
