"""Config files: YAML text -> plain data -> :class:`~fps_qp.config.schema.Config`, with ``--set`` overrides."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping

import yaml

from ..errors import ConfigError
from .reading import describe_yaml_error, parse_yaml, read_yaml_file, short_repr, yaml_load
from .schema import COMMAND_LINE, ROBOT_SOURCES, Config
from .validation import config_from_dict, resolve_paths

__all__ = ["yaml_load", "parse_yaml", "load_config", "parse_overrides", "apply_overrides"]


def load_config(path: str | Path, overrides: Mapping[str, Any] | list[str] | None = None, *,
                command_line: tuple[str, ...] | list[str] = ()) -> Config:
    """Read, override and validate a YAML config.

    Args:
        path: The YAML file (read by :func:`~fps_qp.config.reading.read_yaml_file`: size,
            nesting and aliases capped, duplicate keys refused).
        overrides: ``["controller.solver=osqp", ...]``: the command line's ``--set`` items
            (values parsed as YAML, a relative ``robot.urdf`` taken from the working
            directory, errors naming the command line); or a dict of dotted keys, taken as
            if written in the file.
        command_line: Keys of a dict ``overrides`` that came from the command line (a
            harness merging a spec's overrides with ``--set``): errors about them name it.

    Raises:
        ConfigError: The file is missing or malformed, or a value is invalid; the message
            names the key and the file (or the command line, for a ``--set`` value).
    """
    path = Path(path)
    data = read_yaml_file(path, "config file")
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError("", f"the top level must be a mapping of sections, got {type(data).__name__}", path)
    from_list = apply_overrides(data, overrides, path) if overrides else []
    return config_from_dict(data, path, command_line=(*command_line, *from_list))


def parse_overrides(items: list[str], base: str | Path | None = None) -> dict[str, Any]:
    """``["a.b=1", "c=[1, 2]"]`` -> ``{"a.b": 1, "c": [1, 2]}``: the command line's ``--set``.

    Values are parsed as YAML (with the loader's caps); a ``robot.urdf`` path is resolved
    against ``base`` (default: the working directory), as a path typed on a command line is.

    Raises:
        ConfigError: An item is not ``dotted.key=value``, a value is not YAML, or a URDF
            path names no file; the message names the command line.
    """
    base = Path.cwd() if base is None else Path(base)
    out: dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ConfigError("", f"--set needs dotted.key=value, got {short_repr(item)}", COMMAND_LINE)
        if any(not part.strip() for part in key.split(".")):
            raise ConfigError(key, f"--set needs a dotted key without empty parts, got {short_repr(key)}", COMMAND_LINE)
        try:
            parsed = yaml_load(value)
        except yaml.YAMLError as err:
            raise ConfigError(key, f"value {short_repr(value)}: {describe_yaml_error(err)}", COMMAND_LINE) from err
        out[key] = resolve_paths(key, parsed, base, COMMAND_LINE)
    return out


def apply_overrides(data: dict, overrides: Mapping[str, Any] | list[str] | None,
                    file: str | Path | None) -> list[str]:
    """Set dotted keys in plain config data, in place.

    Args:
        data: The config as read from YAML; missing sections are created.
        overrides: ``["a.b=1", ...]`` (the command line's, see :func:`parse_overrides`) or
            ``{"a.b": 1, ...}`` (as if written in ``file``).
        file: Named in errors about a dict's keys.

    Returns:
        The keys set from the command line (the list form's), for
        :attr:`Config.command_line <fps_qp.config.schema.Config.command_line>`.

    Raises:
        ConfigError: A value does not parse, or a key goes inside a value that is not a section.
    """
    from_command_line = isinstance(overrides, list)
    overrides = parse_overrides(overrides) if from_command_line else dict(overrides or {})
    where = COMMAND_LINE if from_command_line else file
    for dotted, value in overrides.items():
        parts = dotted.split(".")
        node = data
        for depth, part in enumerate(parts[:-1]):
            child = node.get(part)
            if child is None:
                child = node[part] = {}
            if not isinstance(child, dict):
                raise ConfigError(".".join(parts[:depth + 1]), "is not a section; cannot set a key inside it", where)
            node = child
        node[parts[-1]] = value
        # Naming one robot source replaces the other, so `--set robot.urdf=...` just works.
        if parts[:1] == ["robot"] and len(parts) >= 2 and parts[1] in ROBOT_SOURCES:
            for other in ROBOT_SOURCES:
                if other != parts[1]:
                    data["robot"].pop(other, None)
    return list(overrides) if from_command_line else []
