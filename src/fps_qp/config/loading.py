"""Config files: YAML text -> plain data -> :class:`~fps_qp.config.schema.Config`, with ``--set`` overrides."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any, Mapping

import yaml

from ..errors import ConfigError
from .schema import ROBOT_SOURCES, Config
from .validation import config_from_dict

__all__ = ["yaml_load", "parse_yaml", "load_config", "parse_overrides", "apply_overrides"]


class _Loader(yaml.SafeLoader):
    """SafeLoader that reads ``1e5`` and ``1.0e5`` as floats, as YAML 1.2 does (1.1 wants ``1.0e+5``)."""


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
                   |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
                   |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
                   |[-+]?\.(?:inf|Inf|INF)
                   |\.(?:nan|NaN|NAN))$""", re.X),
    list("-+0123456789."))


def yaml_load(text: str):
    """Parse YAML text with fps-qp's loader."""
    return yaml.load(text, Loader=_Loader)


def parse_yaml(text: str, file: str | Path | None) -> Any:
    """:func:`yaml_load`, a syntax error raised as a :class:`ConfigError` with its line and column."""
    try:
        return yaml_load(text)
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark else ""
        problem = getattr(err, "problem", None) or str(err).splitlines()[0]
        raise ConfigError("", f"YAML syntax error at {where}{problem}", file) from err


def load_config(path: str | Path, overrides: Mapping[str, Any] | list[str] | None = None) -> Config:
    """Read, override and validate a YAML config.

    Args:
        path: The YAML file.
        overrides: ``["controller.solver=osqp", ...]`` (values parsed as YAML) or a dict
            of dotted keys.

    Raises:
        ConfigError: The file is missing or malformed, or a value is invalid; the message
            names the key and the file.
    """
    path = Path(path)
    if path.is_dir():
        raise ConfigError("", "is a directory, not a config file", path)
    if not path.is_file():
        raise ConfigError("", "config file not found", path)
    try:
        text = path.read_bytes().decode("utf-8")
    except UnicodeDecodeError as err:
        raise ConfigError("", f"is not UTF-8 text (byte 0x{err.object[err.start]:02X} at offset {err.start})",
                          path) from err
    except OSError as err:
        raise ConfigError("", f"cannot be read ({err.strerror or err})", path) from err
    data = parse_yaml(text, path)
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError("", f"the top level must be a mapping of sections, got {type(data).__name__}", path)
    if overrides:
        apply_overrides(data, overrides, path)
    return config_from_dict(data, path)


def parse_overrides(items: list[str]) -> dict[str, Any]:
    """``["a.b=1", "c=[1, 2]"]`` -> ``{"a.b": 1, "c": [1, 2]}``, values parsed as YAML."""
    out: dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ConfigError(key or item, f"--set needs dotted.key=value, got {item!r}")
        if any(not part.strip() for part in key.split(".")):
            raise ConfigError(key, f"--set needs a dotted key without empty parts, got {key!r}")
        try:
            out[key] = yaml_load(value)
        except yaml.YAMLError as err:
            raise ConfigError(key, f"value {value!r} is not valid YAML") from err
    return out


def apply_overrides(data: dict, overrides: Mapping[str, Any] | list[str], file: str | Path | None) -> None:
    """Set dotted keys in plain config data, in place.

    Args:
        data: The config as read from YAML; missing sections are created.
        overrides: ``["a.b=1", ...]`` (see :func:`parse_overrides`) or ``{"a.b": 1, ...}``.
        file: Named in errors.

    Raises:
        ConfigError: A value does not parse, or a key goes inside a value that is not a section.
    """
    overrides = parse_overrides(overrides) if isinstance(overrides, list) else dict(overrides)
    for dotted, value in overrides.items():
        parts = dotted.split(".")
        node = data
        for depth, part in enumerate(parts[:-1]):
            child = node.get(part)
            if child is None:
                child = node[part] = {}
            if not isinstance(child, dict):
                raise ConfigError(".".join(parts[:depth + 1]), "is not a section; cannot set a key inside it", file)
            node = child
        node[parts[-1]] = value
        # Naming one robot source replaces the other, so `--set robot.urdf=...` just works.
        if parts[:1] == ["robot"] and len(parts) >= 2 and parts[1] in ROBOT_SOURCES:
            for other in ROBOT_SOURCES:
                if other != parts[1]:
                    data["robot"].pop(other, None)
