"""Checks of the single values of a comparison spec: types, ranges, known keys, config keys.

Each raises a :class:`~fps_qp.errors.ConfigError` that names the key in the spec file.
"""

from __future__ import annotations

import difflib
import json
import math
from pathlib import Path
from typing import Any, Mapping

from ..config import describe_keys, resolve_paths, short_repr
from ..errors import ConfigError

__all__ = ["check_known", "check_override_key", "overrides_of", "resolve_path", "label_of",
           "as_string", "as_list", "as_bool", "as_int", "as_number", "as_choice"]


def label_of(value: Any) -> str:
    """The label of an axis value: ``on``/``off``, ``%g``, compact JSON, else ``str``."""
    if isinstance(value, bool):
        return "on" if value else "off"
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, (list, dict)):
        return json.dumps(value, separators=(",", ":"))
    return str(value)


def overrides_of(data: Any, where: str, path: Path) -> dict[str, Any]:
    """A mapping of dotted config keys (each checked) to values, paths resolved against ``path``."""
    if not isinstance(data, Mapping):
        raise ConfigError(where, f"must be a mapping of dotted config keys to values, got {short_repr(data)}", path)
    out = {}
    for key, value in data.items():
        key = key if isinstance(key, str) else short_repr(key)
        check_override_key(key, f"{where}.{key}", path)
        out[key] = resolve_path(key, value, f"{where}.{key}", path)
    return out


def resolve_path(key: str, value: Any, where: str, path: Path) -> Any:
    """A relative ``robot.urdf`` in a spec is relative to the spec (a bare name found nowhere
    else: a bundled URDF); a missing file is an error naming ``where`` in the spec
    (:func:`fps_qp.config.resolve_urdf`)."""
    try:
        return resolve_paths(key, value, path.parent, path)
    except ConfigError as err:
        raise ConfigError(where, err.why, path) from err


_KEYS: list[str] | None = None


def check_override_key(key: str, where: str, file: str | Path | None) -> None:
    """Raise a :class:`ConfigError` (with a suggestion) unless ``key`` names a config key or section."""
    global _KEYS
    if _KEYS is None:
        _KEYS = [row[0] for row in describe_keys()]
    if any(k == key or k.startswith(key + ".") for k in _KEYS):
        return
    hint = difflib.get_close_matches(key[:100], _KEYS, n=1)
    raise ConfigError(where, f"{short_repr(key)} is not a config key" + (f"; did you mean {hint[0]!r}?" if hint
                      else " (fps-qp config-keys lists them)"), file)


def check_known(data: Mapping, allowed: tuple[str, ...], prefix: str, path: Path) -> None:
    """Every key of ``data`` is one of ``allowed``; an unknown one is named with a suggestion."""
    for key in data:
        if key not in allowed:
            text = key[:60] if isinstance(key, str) else short_repr(key, 60)
            hint = difflib.get_close_matches(text, allowed, n=1)
            dotted = f"{prefix}.{text}" if prefix else text
            raise ConfigError(dotted, "unknown key" + (f"; did you mean {hint[0]!r}?" if hint
                              else f"; valid keys: {', '.join(allowed)}"), path)


def as_string(value: Any, key: str, path: Path) -> str:
    if not isinstance(value, str):
        raise ConfigError(key, f"must be a string, got {short_repr(value)}", path)
    return value


def as_list(value: Any, key: str, path: Path, most: int | None = None) -> list:
    """A list (of at most ``most`` items)."""
    if not isinstance(value, list):
        raise ConfigError(key, f"must be a list, got {type(value).__name__} {short_repr(value)}", path)
    if most is not None and len(value) > most:
        raise ConfigError(key, f"takes at most {most:,} items, got {len(value):,}", path)
    return value


def as_bool(value: Any, key: str, path: Path) -> bool:
    if not isinstance(value, bool):
        raise ConfigError(key, f"must be true or false, got {short_repr(value)}", path)
    return value


def as_int(value: Any, key: str, path: Path, lo: int, hi: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ConfigError(key, f"must be an integer, got {short_repr(value)}", path)
    if value < lo:
        raise ConfigError(key, f"must be >= {lo}, got {short_repr(value)}", path)
    if hi is not None and value > hi:
        raise ConfigError(key, f"must be <= {hi:,}, got {short_repr(value)}", path)
    return value


def as_number(value: Any, key: str, path: Path, positive: bool = False) -> float:
    finite = isinstance(value, float) and math.isfinite(value) or isinstance(value, int) and value.bit_length() <= 1000
    if isinstance(value, bool) or not finite:
        raise ConfigError(key, f"must be a finite number, got {short_repr(value)}", path)
    if value < 0 or (positive and value == 0):
        raise ConfigError(key, f"must be {'>' if positive else '>='} 0, got {float(value):g}", path)
    return float(value)


def as_choice(value: Any, key: str, choices: tuple[str, ...], path: Path) -> str:
    if value not in choices:
        raise ConfigError(key, f"must be one of {', '.join(choices)}, got {short_repr(value)}", path)
    return value
