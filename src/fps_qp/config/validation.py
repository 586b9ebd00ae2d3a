"""Plain config data -> a :class:`~fps_qp.config.schema.Config`, every value checked.

Each key is checked against its field's type and metadata (range, choices, length; unit m
bounds a length), then the keys of one section against each other, then the sections
against each other; the first offending key is named in a :class:`ConfigError`.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import re
import types
import typing
from pathlib import Path
from typing import Any, Mapping

from ..errors import ConfigError
from ..methods.registry import get_method
from ..methods.solvers import CLOSED_FORM, available_solvers
from ..planning.settings import PlannerSettings
from ..scheduling.fps import FpsSettings
from .schema import (FOREIGN_META, FPS_TASKS, MAX_LENGTH_M, ROBOT_SOURCES, SECTIONS, Config,
                     ControllerConfig, PlanarChainConfig, RobotConfig, SceneConfig)

__all__ = ["config_from_dict"]


def config_from_dict(data: Mapping[str, Any], file: str | Path | None = None) -> Config:
    """Validate a plain mapping (as read from YAML) into a :class:`Config`.

    Raises:
        ConfigError: Naming the first offending key.
    """
    sections = _check_keys(data, SECTIONS, "", file)
    built = {name: _build(cls, sections.get(name), name, file) for name, cls in SECTIONS.items()}
    built["robot"] = _robot_source(built["robot"], sections.get("robot") or {}, file)
    _check_controller(built["controller"], file)
    _check_geometry(built["robot"], built["scene"], file)
    return Config(**built, source=str(file) if file else "")


def _robot_source(robot: RobotConfig, given_keys: Mapping[str, Any], file) -> RobotConfig:
    """Exactly one robot source; ``planar_chain: {}`` is the default chain; a URDF path
    relative to the config file made absolute (when the file is there)."""
    has_chain = robot.planar_chain is not None or "planar_chain" in given_keys
    given = [has_chain, robot.urdf is not None, robot.example_robot_data is not None]
    if sum(given) != 1:
        raise ConfigError("robot", "give exactly one of robot.planar_chain, robot.urdf and robot.example_robot_data"
                          + (f" (got {', '.join(n for n, g in zip(ROBOT_SOURCES, given) if g)})" if any(given) else ""),
                          file)
    if has_chain and robot.planar_chain is None:
        robot = dataclasses.replace(robot, planar_chain=PlanarChainConfig())
    if robot.urdf is not None and file is not None:
        base = Path(file).resolve().parent
        resolved = (base / robot.urdf)
        if resolved.is_file():
            robot = dataclasses.replace(robot, urdf=str(resolved))
    return robot


def _check_controller(controller: ControllerConfig, file) -> None:
    """The solver is installed; hard constraints only where a QP can enforce them."""
    if controller.solver != CLOSED_FORM and controller.solver not in available_solvers():
        raise ConfigError("controller.solver",
                          f"unknown or uninstalled QP solver {controller.solver!r}; use {CLOSED_FORM!r} or one of: "
                          + ", ".join(available_solvers()), file)
    hard = [k for k in ("hard_joint_limits", "obstacle_dampers") if getattr(controller, k)]
    if controller.max_joint_speed is not None:
        hard.append("max_joint_speed")
    if hard and (controller.solver == CLOSED_FORM or get_method(controller.method).closed_form_only):
        raise ConfigError("controller." + hard[0],
                          "hard constraints need the QP form: set controller.solver to a QP backend "
                          f"({', '.join(available_solvers())}) with method wln or fps; the closed form "
                          "cannot enforce inequalities", file)


def _check_geometry(robot: RobotConfig, scene: SceneConfig, file) -> None:
    """Shapes of the scene and of the links: obstacle centres and goal of 2 or 3 values,
    link radii >= 0, a unit goal quaternion."""
    for i, obstacle in enumerate(scene.obstacles):
        if not all(math.isfinite(v) for v in obstacle.center):
            raise ConfigError(f"scene.obstacles[{i}].center", "must be finite", file)
        want = 3 if obstacle.shape == "sphere" else 2
        if len(obstacle.center) != want:
            what = "a sphere needs (x, y, z)" if want == 3 else "a vertical cylinder needs (x, y) of its axis"
            raise ConfigError(f"scene.obstacles[{i}].center", f"must have {want} values ({what}), got "
                              f"{len(obstacle.center)}", file)
    if len(scene.goal) not in (2, 3):
        raise ConfigError("scene.goal", f"must have 2 values (x, y) or 3 (x, y, z), got {len(scene.goal)}", file)
    radii = robot.link_radii
    if radii is not None and any(not (r >= 0) for r in radii):
        raise ConfigError("robot.link_radii", f"must be >= 0, got {list(radii)}", file)
    quat = scene.goal_orientation
    norm = math.hypot(*quat) if quat is not None else 1.0
    if not math.isclose(norm, 1.0, abs_tol=1e-3):
        raise ConfigError("scene.goal_orientation", f"must be a unit quaternion (x, y, z, w), got norm {norm:.4g}", file)


def _check_keys(data: Any, allowed: Mapping[str, Any] | list[str], prefix: str, file) -> dict:
    """``data`` as a dict, every key one of ``allowed`` (an unknown one named with a suggestion)."""
    if data is None:
        return {}
    if not isinstance(data, Mapping):
        raise ConfigError(prefix or "", f"must be a mapping, got {type(data).__name__} {data!r}", file)
    names = list(allowed)
    for key in data:
        if key not in names:
            hint = difflib.get_close_matches(str(key), names, n=1)
            dotted = f"{prefix}.{key}" if prefix else str(key)
            why = "unknown key" + (f"; did you mean {hint[0]!r}?" if hint else f"; valid keys: {', '.join(names)}")
            if isinstance(key, str) and ":" in key:
                why += " (YAML needs a space after the colon of 'key: value')"
            raise ConfigError(dotted, why, file)
    return dict(data)


def _cross_checks(cls: type, obj: Any, prefix: str, file) -> None:
    """Constraints between keys of one section, reported on the key to change."""
    if cls is FpsSettings:
        if obj.max_count <= obj.min_count:
            raise ConfigError(f"{prefix}.max_count", f"must be > {prefix}.min_count ({obj.min_count}), "
                              f"got {obj.max_count}", file)
        if obj.function == "geometric" and not obj.step > 1:
            raise ConfigError(f"{prefix}.step", f"must be > 1 for the geometric function, got {obj.step:g}", file)
        for i, name in enumerate(obj.tasks):
            if name not in FPS_TASKS:
                hint = difflib.get_close_matches(str(name), FPS_TASKS, n=1)
                raise ConfigError(f"{prefix}.tasks[{i}]", f"must be one of {', '.join(FPS_TASKS)}, got {name!r}"
                                  + (f" (did you mean {hint[0]!r}?)" if hint else ""), file)
    elif cls is PlannerSettings:
        if obj.max_reach is not None and obj.max_reach <= obj.min_reach:
            raise ConfigError(f"{prefix}.max_reach", f"must be > {prefix}.min_reach ({obj.min_reach:g} m), "
                              f"got {obj.max_reach:g}", file)
        if obj.workspace is not None:
            if len(obj.workspace) not in (4, 6):
                raise ConfigError(f"{prefix}.workspace", "must have 4 values (xmin, xmax, ymin, ymax), or 6 in 3-D "
                                  f"(zmin, zmax after them), got {len(obj.workspace)}", file)
            spans = [obj.workspace[i + 1] - obj.workspace[i] for i in range(0, len(obj.workspace), 2)]
            if min(spans) < obj.resolution:
                raise ConfigError(f"{prefix}.workspace", f"(xmin, xmax, ymin, ymax[, zmin, zmax]) must span at least "
                                  f"one cell ({obj.resolution:g} m) along every axis, got {list(obj.workspace)}", file)
    elif cls is ControllerConfig:
        if obj.obstacle_dampers and obj.damper_influence <= obj.safety_distance:
            raise ConfigError(f"{prefix}.damper_influence",
                              f"must be > {prefix}.safety_distance ({obj.safety_distance:g} m), got "
                              f"{obj.damper_influence:g}: a pair must get its damper row before it "
                              "reaches the safety distance", file)


def _dotted_key_of(err: Exception, names: list[str], prefix: str) -> str:
    """The key a dataclass's ValueError is about: the first field named in its message."""
    message = str(err)
    found = [(m.start(), name) for name in names
             if (m := re.search(rf"(?<![\w.]){re.escape(name)}\b|\.{re.escape(name)}\b", message))]
    return f"{prefix}.{min(found)[1]}" if found else prefix


def _build(cls: type, data: Any, prefix: str, file) -> Any:
    if data is None:
        data = {}
    fields = {f.name: f for f in dataclasses.fields(cls)}
    data = _check_keys(data, list(fields), prefix, file)
    hints = typing.get_type_hints(cls)
    foreign = FOREIGN_META.get(cls, {})
    values = {}
    for name, value in data.items():
        f = fields[name]
        meta = f.metadata or foreign.get(name, {})
        values[name] = _coerce(value, hints[name], meta, f"{prefix}.{name}", file)
    merged = {f.name: f.default if f.default is not dataclasses.MISSING else f.default_factory()
              for f in fields.values() if f.default is not dataclasses.MISSING
              or f.default_factory is not dataclasses.MISSING}
    merged.update(values)
    _cross_checks(cls, types.SimpleNamespace(**merged), prefix, file)
    try:
        return cls(**values)
    except (ValueError, TypeError) as err:
        raise ConfigError(_dotted_key_of(err, list(fields), prefix), str(err), file) from err


def _coerce(value: Any, hint: Any, meta: Mapping, key: str, file) -> Any:
    origin = typing.get_origin(hint)
    args = typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        (inner,) = [a for a in args if a is not type(None)]
        return _coerce(value, inner, meta, key, file)
    if dataclasses.is_dataclass(hint):
        return _build(hint, value, key, file)
    if origin is dict:
        if not isinstance(value, Mapping):
            raise ConfigError(key, f"must be a mapping of name: value, got {type(value).__name__} {value!r}", file)
        out = {}
        for name, v in value.items():
            if not isinstance(name, str):
                raise ConfigError(key, f"keys must be joint names, got {name!r}", file)
            out[name] = _coerce(v, args[1], {}, f"{key}.{name}", file)
        return out
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise ConfigError(key, f"must be a list, got {type(value).__name__} {value!r}", file)
        inner = args[0]
        if len(args) > 1 and args[1] is not Ellipsis:
            if len(value) != len(args):
                raise ConfigError(key, f"must have {len(args)} values, got {len(value)}", file)
            return tuple(_coerce(v, a, {"unit": meta.get("unit")}, f"{key}[{i}]", file)
                         for i, (v, a) in enumerate(zip(value, args)))
        length = meta.get("length")
        if length is not None and len(value) != length:
            raise ConfigError(key, f"must have {length} values, got {len(value)}", file)
        return tuple(_coerce(v, inner, {"unit": meta.get("unit")}, f"{key}[{i}]", file) for i, v in enumerate(value))
    if hint is bool:
        if not isinstance(value, bool):
            raise ConfigError(key, f"must be true or false, got {value!r}", file)
        return value
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            if isinstance(value, float) and value.is_integer():
                value = int(value)
            else:
                raise ConfigError(key, f"must be an integer, got {value!r}", file)
        _check_range(value, meta, key, file)
        return value
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(key, f"must be a number, got {value!r}", file)
        value = float(value)
        if not math.isfinite(value):
            raise ConfigError(key, f"must be finite, got {value!r}", file)
        if meta.get("unit") == "m" and abs(value) > MAX_LENGTH_M:
            raise ConfigError(key, f"must be a length within +/-{MAX_LENGTH_M:g} m, got {value:g}", file)
        _check_range(value, meta, key, file)
        return value
    if hint is str:
        if not isinstance(value, str):
            raise ConfigError(key, f"must be a string, got {value!r}", file)
        choices = meta.get("choices")
        if callable(choices):   # a registry, read when the key is checked
            choices = tuple(choices())
        if choices and value not in choices:
            hint_ = difflib.get_close_matches(value, choices, n=1)
            raise ConfigError(key, f"must be one of {', '.join(choices)}, got {value!r}"
                              + (f" (did you mean {hint_[0]!r}?)" if hint_ else ""), file)
        return value
    return value


def _check_range(value: float, meta: Mapping, key: str, file) -> None:
    lo, hi = meta.get("lo"), meta.get("hi")
    if lo is not None and (value < lo or (meta.get("lo_open") and value == lo)):
        raise ConfigError(key, f"must be {'>' if meta.get('lo_open') else '>='} {lo:g}, got {value:g}", file)
    if hi is not None and value > hi:
        raise ConfigError(key, f"must be <= {hi:g}, got {value:g}", file)
