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

from ..errors import ConfigError, FpsQpError
from ..methods.registry import get_method
from ..methods.solvers import CLOSED_FORM, available_solvers
from ..planning.settings import RESOLUTION_3D, PlannerSettings
from ..scheduling.fps import FpsSettings
from .reading import short_repr
from .schema import (COMMAND_LINE, FOREIGN_META, FPS_TASKS, MAX_ITEMS, MAX_LENGTH_M, ROBOT_SOURCES,
                     SECTIONS, Config, ControllerConfig, PlanarChainConfig, RobotConfig, SceneConfig,
                     set_by)

__all__ = ["config_from_dict", "resolve_urdf", "resolve_paths"]


def config_from_dict(data: Mapping[str, Any], file: str | Path | None = None, *,
                     command_line: tuple[str, ...] | list[str] = ()) -> Config:
    """Validate a plain mapping (as read from YAML) into a :class:`Config`.

    Args:
        data: The sections, as read from YAML (call this, not :func:`fps_qp.run`, on a dict).
        file: The file it came from: named in errors, and relative paths resolve against
            it (against the working directory when None).
        command_line: Dotted keys set with ``--set``: an error about one of them names
            the command line instead of ``file``.

    Raises:
        ConfigError: Naming the first offending key.
    """
    try:
        sections = _check_keys(data, SECTIONS, "", file)
        built = {name: _build(cls, sections.get(name), name, file) for name, cls in SECTIONS.items()}
        built["robot"] = _robot_source(built["robot"], sections.get("robot") or {}, file)
        built["planner"] = _planner_resolution(built, sections.get("planner") or {}, file, command_line)
        _check_controller(built["controller"], file)
        built["scene"] = _check_geometry(built["scene"], file)
    except ConfigError as err:
        if err.key and set_by(err.key, tuple(command_line)):
            raise ConfigError(err.key, err.why, COMMAND_LINE) from err
        raise
    return Config(**built, source=str(file) if file else "", command_line=tuple(command_line))


def resolve_urdf(value: str, base: Path, key: str, file: str | Path | None) -> str:
    """The absolute path of a ``robot.urdf`` value: relative to ``base`` (the directory of
    the file that gave it, or the working directory for ``--set``), or, for a bare file name
    found nowhere else, a URDF bundled with fps-qp (``planar_5link.urdf``).

    Raises:
        ConfigError: No such file (a missing path never falls back to a bundled URDF).
    """
    path = Path(value)
    candidate = path if path.is_absolute() else Path(base) / path
    try:
        if candidate.is_file():
            return str(candidate)
        directory = candidate.is_dir()
    except (OSError, ValueError):   # a name too long, or unrepresentable
        directory = False
    if path.name == value:
        from ..robot import bundled_urdf

        bundled = bundled_urdf(value)
        if bundled is not None:
            return str(bundled)
    if directory:
        raise ConfigError(key, f"{short_repr(value)} is a directory, not a URDF file", file)
    raise ConfigError(key, f"URDF file not found: {short_repr(value)} (looked for {short_repr(str(candidate), 300)}; "
                      "a path resolves against the file that gives it, or the working directory for --set)", file)


def resolve_paths(key: str, value: Any, base: Path, file: str | Path | None) -> Any:
    """An override's value with the URDF path it holds (``robot.urdf``, or ``urdf`` in a
    ``robot`` mapping) resolved by :func:`resolve_urdf` against ``base``."""
    if key == "robot.urdf" and isinstance(value, str):
        return resolve_urdf(value, base, key, file)
    if key == "robot" and isinstance(value, Mapping) and isinstance(value.get("urdf"), str):
        return {**value, "urdf": resolve_urdf(value["urdf"], base, "robot.urdf", file)}
    return value


def _robot_source(robot: RobotConfig, given_keys: Mapping[str, Any], file) -> RobotConfig:
    """Exactly one robot source; ``planar_chain: {}`` is the default chain; a URDF path
    made absolute (:func:`resolve_urdf`, relative to the config file)."""
    has_chain = robot.planar_chain is not None or "planar_chain" in given_keys
    given = [has_chain, robot.urdf is not None, robot.example_robot_data is not None]
    if sum(given) != 1:
        raise ConfigError("robot", "give exactly one of robot.planar_chain, robot.urdf and robot.example_robot_data"
                          + (f" (got {', '.join(n for n, g in zip(ROBOT_SOURCES, given) if g)})" if any(given) else ""),
                          file)
    if has_chain and robot.planar_chain is None:
        robot = dataclasses.replace(robot, planar_chain=PlanarChainConfig())
    if robot.urdf is not None:
        base = Path(file).resolve().parent if file is not None else Path.cwd()
        robot = dataclasses.replace(robot, urdf=resolve_urdf(robot.urdf, base, "robot.urdf", file))
    return robot


def _planner_resolution(built: dict, given: Mapping[str, Any], file, command_line) -> PlannerSettings:
    """``planner`` with the 3-D default cell size :data:`RESOLUTION_3D` when the config gives
    no ``planner.resolution`` and its task is 3-D: the planar default (2 mm) would put
    ~10^8 cells on the grid of a 1 m arm, far over ``fps_qp.runner.MAX_GRID_CELLS``."""
    planner = built["planner"]
    if "resolution" in given or not _three_d_task(built, file, command_line):
        return planner
    try:
        return dataclasses.replace(planner, resolution=RESOLUTION_3D)
    except ValueError as err:
        raise ConfigError("planner.workspace", f"{err} (planner.resolution defaults to {RESOLUTION_3D:g} m "
                          "for a 3-D task)", file) from err


def _three_d_task(built: dict, file, command_line) -> bool:
    """The task is 3-D: ``controller.task`` position or pose, or ``auto`` on an arm that is
    not planar (the URDF is loaded to tell; one that does not load counts as planar, and
    building the run names its problem)."""
    task = built["controller"].task
    if task != "auto":
        return task != "planar"
    if built["robot"].planar_chain is not None:
        return False
    from ..build import build_robot

    try:
        robot = build_robot(Config(**built, source=str(file) if file else "", command_line=tuple(command_line)))
    except FpsQpError:
        return False
    return not robot.is_planar


def _check_controller(controller: ControllerConfig, file) -> None:
    """The solver is installed; hard constraints only where a QP can enforce them."""
    if controller.solver != CLOSED_FORM and controller.solver not in available_solvers():
        raise ConfigError("controller.solver",
                          f"unknown or uninstalled QP solver {short_repr(controller.solver)}; use {CLOSED_FORM!r} or one of: "
                          + ", ".join(available_solvers()), file)
    hard = [k for k in ("hard_joint_limits", "obstacle_dampers", "self_collision_avoidance") if getattr(controller, k)]
    if controller.max_joint_speed is not None:
        hard.append("max_joint_speed")
    if hard and (controller.solver == CLOSED_FORM or get_method(controller.method).closed_form_only):
        raise ConfigError("controller." + hard[0],
                          "hard constraints need the QP form: set controller.solver to a QP backend "
                          f"({', '.join(available_solvers())}) with method wln or fps; the closed form "
                          "cannot enforce inequalities", file)


#: The keys each obstacle shape takes besides ``shape`` and ``center`` (a cylinder with a
#: ``length`` is finite and takes ``axis`` too).
SHAPE_KEYS = {"cylinder": ("radius", "length", "axis"), "sphere": ("radius",), "box": ("size", "orientation"),
              "capsule": ("radius", "length", "axis"), "halfspace": ("normal",),
              "mesh": ("file", "orientation", "scale", "convex")}
_SHAPE_NEEDS = {"box": ("size",), "capsule": ("length",), "halfspace": ("normal",), "mesh": ("file",)}


def _check_geometry(scene: SceneConfig, file) -> SceneConfig:
    """Shapes of the scene: each obstacle entry (:func:`_check_obstacle`), a goal of 2 or 3
    values, a unit goal quaternion. Returns the scene with mesh files made absolute."""
    obstacles = tuple(_check_obstacle(i, obstacle, file) for i, obstacle in enumerate(scene.obstacles))
    if any(new is not old for new, old in zip(obstacles, scene.obstacles)):
        scene = dataclasses.replace(scene, obstacles=obstacles)
    if len(scene.goal) not in (2, 3):
        raise ConfigError("scene.goal", f"must have 2 values (x, y) or 3 (x, y, z), got {len(scene.goal)}", file)
    quat = scene.goal_orientation
    norm = math.hypot(*quat) if quat is not None else 1.0
    if not math.isclose(norm, 1.0, abs_tol=1e-3):
        raise ConfigError("scene.goal_orientation", f"must be a unit quaternion (x, y, z, w), got norm {norm:.4g}", file)
    return scene


def _check_obstacle(i: int, obstacle, file):
    """One ``scene.obstacles`` entry: a finite centre of 2 values (the paper's vertical
    cylinder) or 3, the keys its shape needs and none it does not take, non-zero vectors, a
    mesh file that exists (made absolute, relative to the config file)."""
    key = f"scene.obstacles[{i}]"
    shape = obstacle.shape
    if not all(math.isfinite(v) for v in obstacle.center):
        raise ConfigError(f"{key}.center", "must be finite", file)
    vertical = shape == "cylinder" and obstacle.length is None
    want = 2 if vertical else 3
    if len(obstacle.center) != want:
        what = "a vertical cylinder needs (x, y) of its axis" if vertical else f"a {shape} needs (x, y, z)"
        raise ConfigError(f"{key}.center", f"must have {want} values ({what}), got {len(obstacle.center)}", file)
    defaults = {f.name: f.default for f in dataclasses.fields(obstacle)}
    takes = SHAPE_KEYS[shape] if not vertical else ("radius",)
    for name in SHAPE_KEYS["mesh"] + SHAPE_KEYS["capsule"] + ("size", "normal"):
        if name not in takes and getattr(obstacle, name) != defaults[name]:
            raise ConfigError(f"{key}.{name}", f"a {'vertical cylinder' if vertical else shape} takes no {name} "
                              f"(its keys: center, {', '.join(takes)})", file)
    for name in _SHAPE_NEEDS.get(shape, ()):
        if getattr(obstacle, name) is None:
            raise ConfigError(f"{key}.{name}", f"a {shape} needs {name}", file)
    for name in ("axis", "normal", "orientation"):
        value = getattr(obstacle, name)
        if value is not None and not math.hypot(*value) > 1e-9:
            raise ConfigError(f"{key}.{name}", "must not be the zero vector", file)
    if shape == "mesh":
        base = Path(file).resolve().parent if file is not None else Path.cwd()
        path = Path(obstacle.file) if Path(obstacle.file).is_absolute() else base / obstacle.file
        if not path.is_file():
            raise ConfigError(f"{key}.file", f"mesh file not found: {short_repr(obstacle.file)} (looked for "
                              f"{short_repr(str(path), 300)})", file)
        if str(path) != obstacle.file:
            obstacle = dataclasses.replace(obstacle, file=str(path))
    return obstacle


def _check_keys(data: Any, allowed: Mapping[str, Any] | list[str], prefix: str, file) -> dict:
    """``data`` as a dict, every key one of ``allowed`` (an unknown one named with a suggestion)."""
    if data is None:
        return {}
    if not isinstance(data, Mapping):
        raise ConfigError(prefix or "", f"must be a mapping, got {type(data).__name__} {short_repr(data)}", file)
    names = list(allowed)
    for key in data:
        if key not in names:
            hint = difflib.get_close_matches(str(key)[:100], names, n=1)
            dotted = f"{prefix}.{_key_text(key)}" if prefix else _key_text(key)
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
                raise ConfigError(f"{prefix}.tasks[{i}]", f"must be one of {', '.join(FPS_TASKS)}, got {short_repr(name)}"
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
        if obj.self_collision_avoidance and obj.self_collision_influence <= obj.self_collision_distance:
            raise ConfigError(f"{prefix}.self_collision_influence",
                              f"must be > {prefix}.self_collision_distance ({obj.self_collision_distance:g} m), got "
                              f"{obj.self_collision_influence:g}: a link pair must get its damper row before it "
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
    """``value`` checked against its field's type ``hint`` and ``meta`` (:func:`~.schema._meta`)."""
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
            raise ConfigError(key, f"must be a mapping of name: value, got {type(value).__name__} "
                              f"{short_repr(value)}", file)
        _check_count(len(value), key, file)
        out = {}
        for name, v in value.items():
            if not isinstance(name, str):
                raise ConfigError(key, f"keys must be joint names, got {short_repr(name)}", file)
            out[name] = _coerce(v, args[1], {}, f"{key}.{_key_text(name)}", file)
        return out
    if origin is tuple:
        return _coerce_list(value, args, meta, key, file)
    return _coerce_scalar(value, hint, meta, key, file)


def _coerce_list(value: Any, args: tuple, meta: Mapping, key: str, file) -> tuple:
    """A list key: its length (``meta["length"]``, at most :data:`MAX_ITEMS`), each value
    checked with the key's unit and range; one number for all where ``meta["scalar"]``."""
    if meta.get("scalar") and isinstance(value, (int, float)) and not isinstance(value, bool):
        value = [value]
    if not isinstance(value, (list, tuple)):
        raise ConfigError(key, f"must be a list, got {type(value).__name__} {short_repr(value)}", file)
    _check_count(len(value), key, file)
    each = {k: meta.get(k) for k in ("unit", "lo", "hi", "lo_open")}
    if len(args) > 1 and args[1] is not Ellipsis:
        if len(value) != len(args):
            raise ConfigError(key, f"must have {len(args)} values, got {len(value)}", file)
        return tuple(_coerce(v, a, each, f"{key}[{i}]", file) for i, (v, a) in enumerate(zip(value, args)))
    length = meta.get("length")
    if length is not None and len(value) != length:
        raise ConfigError(key, f"must have {length} values, got {len(value)}", file)
    return tuple(_coerce(v, args[0], each, f"{key}[{i}]", file) for i, v in enumerate(value))


def _coerce_scalar(value: Any, hint: Any, meta: Mapping, key: str, file) -> Any:
    """A bool, int, float or str key: its type, range, finiteness, length bound or choices."""
    if hint is bool:
        if not isinstance(value, bool):
            raise ConfigError(key, f"must be true or false, got {short_repr(value)}", file)
        return value
    if hint is int:
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(key, f"must be an integer, got {short_repr(value)}", file)
        if value.bit_length() > 63:
            raise ConfigError(key, f"must be an integer within +/-2^63, got {short_repr(value)}", file)
        _check_range(value, meta, key, file)
        return value
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(key, f"must be a number, got {short_repr(value)}", file)
        value = float(value) if not isinstance(value, int) or value.bit_length() <= 1000 else math.inf
        if not math.isfinite(value):
            raise ConfigError(key, f"must be finite, got {short_repr(value)}", file)
        if meta.get("unit") == "m" and abs(value) > MAX_LENGTH_M:
            raise ConfigError(key, f"must be a length within +/-{MAX_LENGTH_M:g} m, got {value:g}", file)
        _check_range(value, meta, key, file)
        return value
    if hint is str:
        if not isinstance(value, str):
            raise ConfigError(key, f"must be a string, got {short_repr(value)}", file)
        choices = meta.get("choices")
        if callable(choices):   # a registry, read when the key is checked
            choices = tuple(choices())
        if choices and value not in choices:
            hint_ = difflib.get_close_matches(value[:100], choices, n=1)
            raise ConfigError(key, f"must be one of {', '.join(choices)}, got {short_repr(value)}"
                              + (f" (did you mean {hint_[0]!r}?)" if hint_ else ""), file)
        return value
    return value


def _check_count(count: int, key: str, file) -> None:
    if count > MAX_ITEMS:
        what = "obstacles" if key == "scene.obstacles" else "values"
        raise ConfigError(key, f"takes at most {MAX_ITEMS:,} {what}, got {count:,}", file)


def _key_text(key: Any) -> str:
    """A key as it appears in a dotted name, at most 60 characters."""
    text = key if isinstance(key, str) else short_repr(key)
    return text if len(text) <= 60 else text[:57] + "..."


def _check_range(value: float, meta: Mapping, key: str, file) -> None:
    lo, hi = meta.get("lo"), meta.get("hi")
    if lo is not None and (value < lo or (meta.get("lo_open") and value == lo)):
        raise ConfigError(key, f"must be {'>' if meta.get('lo_open') else '>='} {lo:g}, got {value:g}", file)
    if hi is not None and value > hi:
        raise ConfigError(key, f"must be <= {hi:g}, got {value:g}", file)
