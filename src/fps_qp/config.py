"""Experiment configs: YAML -> frozen dataclasses, every value checked before anything runs.

The keys, their units and defaults are documented in ``experiments/README.md`` (generated
from the field metadata here by ``fps-qp config-keys``). SI units throughout: metres,
radians, seconds; degrees only where a key ends in ``_deg``.

Weights that multiply a squared length (``weights.primary``, ``weights.obstacle``) are in
1/m^2: the paper's 0.1 and 20 "per mm^2" become 1e5 and 2e7.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import re
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import yaml

from .errors import ConfigError
from .methods.solvers import CLOSED_FORM, available_solvers
from .planning.settings import ALGORITHMS, PlannerSettings
from .scene import SHAPES
from .scheduling.fps import DIRECTIONS, FUNCTIONS, FpsSettings
from .task_space import TASKS

__all__ = [
    "Config", "RobotConfig", "PlanarChainConfig", "SceneConfig", "ObstacleConfig",
    "ControllerConfig", "WeightsConfig", "GradientConfig", "METHODS",
    "load_config", "config_from_dict", "config_to_dict", "parse_overrides",
]

METHODS = ("fps", "wln", "ggpm", "clik")
MAX_LINKS = 100
"""Upper bound of ``robot.planar_chain.links`` (and of a URDF's joints): building the model
grows much faster than linearly in the joint count (300 links take ~2 GB)."""
FPS_TASKS = ("primary", "obstacle", "joint_limit", "damping")
MAX_LENGTH_M = 1e3
"""Largest magnitude a length key (unit m) accepts: a bound on nonsense, far above any arm,
that keeps squares and grids of lengths finite."""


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


def _meta(doc: str, unit: str = "", lo: float | None = None, hi: float | None = None,
          lo_open: bool = False, choices: tuple | None = None, length: int | None = None) -> dict:
    return {"doc": doc, "unit": unit, "lo": lo, "hi": hi, "lo_open": lo_open,
            "choices": choices, "length": length}


def _f(default: Any, *args: Any, **kw: Any) -> Any:
    if isinstance(default, (list, dict)):
        return field(default_factory=lambda: type(default)(default), metadata=_meta(*args, **kw))
    return field(default=default, metadata=_meta(*args, **kw))


@dataclass(frozen=True)
class PlanarChainConfig:
    links: int = _f(5, "number of links (= revolute joints)", lo=1, hi=MAX_LINKS)
    link_length: float = _f(0.067, "length of every link", "m", lo=0, lo_open=True)
    joint_limit_deg: float = _f(100.0, "symmetric joint limit", "deg", lo=0, hi=180, lo_open=True)


ROBOT_SOURCES = ("planar_chain", "urdf", "example_robot_data")
COLLISION_MODELS = ("capsules", "urdf")
TASK_CHOICES = ("auto", *TASKS)


@dataclass(frozen=True)
class RobotConfig:
    planar_chain: PlanarChainConfig | None = _f(None, "a generated planar chain (exactly one of planar_chain, urdf, example_robot_data)")
    urdf: str | None = _f(None, "URDF file, relative to the config file (or a bundled name such as planar_5link.urdf)")
    example_robot_data: str | None = _f(None, "an arm of example-robot-data by name: panda, ur5, kinova... (list in experiments/README.md)")
    initial_q_deg: tuple[float, ...] | None = _f(None, "start configuration, one value per joint; default all zeros (clipped into the limits)", "deg")
    end_effector: str | None = _f(None, "end-effector frame name; default tip (planar_chain, urdf) or the arm's tool frame (example_robot_data)")
    locked_joints: dict[str, float] | None = _f(None, "values of the joints off the chain to the end-effector, in their URDF units (rad or m); default Pinocchio's neutral")
    link_radii: tuple[float, ...] | None = _f(None, "capsule radius of each link, or one value for all; default 0 (the segment, the paper's model)", "m")
    collision: str = _f("capsules", "link-obstacle distances: capsules around the links, or urdf (the URDF's collision geometry, exact, through coal)",
                        choices=COLLISION_MODELS)


@dataclass(frozen=True)
class ObstacleConfig:
    center: tuple[float, ...] = _f((0.0, 0.0), "centre: (x, y) of a cylinder's axis, (x, y, z) of a sphere", "m")
    radius: float = _f(0.012, "radius", "m", lo=0, lo_open=True)
    shape: str = _f("cylinder", "cylinder (vertical, infinite height: the paper's) or sphere", choices=SHAPES)


@dataclass(frozen=True)
class SceneConfig:
    goal: tuple[float, ...] = _f((0.002, 0.140), "end-effector goal: (x, y) for a planar task, (x, y, z) in 3-D", "m")
    goal_orientation: tuple[float, ...] | None = _f(None, "pose task: goal orientation as a quaternion (x, y, z, w); default the start orientation", length=4)
    obstacles: tuple[ObstacleConfig, ...] = _f((), "obstacles: vertical cylinders and spheres")
    obstacle_influence: float = _f(0.02, "d0 of the obstacle task, from the obstacle surface", "m", lo=0)


@dataclass(frozen=True)
class ControllerConfig:
    method: str = _f("fps", "IK method", choices=METHODS)
    task: str = _f("auto", "what the end-effector task controls: planar (x, y), position (x, y, z), pose (position and orientation); auto: planar for a planar arm, else position",
                   choices=TASK_CHOICES)
    orientation_tolerance_deg: float = _f(2.0, "pose task: a waypoint is reached within this rotation angle (and the position tolerance)", "deg", lo=0, lo_open=True)
    max_tip_angular_speed: float = _f(1.0, "pose task: clip of the commanded angular velocity", "rad/s", lo=0, lo_open=True)
    solver: str = _f(CLOSED_FORM, "closed-form (Eq. 22) or a qpsolvers backend name (Eq. 19 as a QP)")
    tolerance: float = _f(0.005, "a waypoint is reached within this distance", "m", lo=0, lo_open=True)
    max_iterations: int = _f(200_000, "iteration budget of the whole run", lo=1)
    max_wall_time_s: float = _f(600.0, "wall-time budget of the IK loop", "s", lo=0, lo_open=True)
    stall_iterations: int = _f(5000, "fail (budget) after this many iterations without getting closer to the waypoint; 0 = never", lo=0)
    dt: float = _f(0.01, "integration step", "s", lo=0, lo_open=True)
    gain: float = _f(10.0, "K of the common rule xdot = K (x_d - x); 10 as CLIK's K_P", "1/s", lo=0, lo_open=True)
    max_tip_speed: float = _f(0.5, "clip of the commanded end-effector speed", "m/s", lo=0, lo_open=True)
    path_speed: float = _f(0.05, "CLIK's feed-forward speed along the path", "m/s", lo=0)
    hard_joint_limits: bool = _f(False, "QP only: box bounds keep every joint inside its limits")
    max_joint_speed: float | None = _f(None, "QP only: joint speed bound (AX-12: about 6)", "rad/s", lo=0, lo_open=True)
    obstacle_dampers: bool = _f(False, "QP only: velocity-damper inequalities keep clearance >= safety_distance")
    damper_gain: float = _f(0.5, "xi of the velocity damper", lo=0, hi=1, lo_open=True)
    safety_distance: float = _f(0.002, "d_s of the velocity damper, from the obstacle surface", "m", lo=0)
    damper_influence: float = _f(0.03, "a pair gets a damper row below this clearance", "m", lo=0, lo_open=True)
    self_collision: bool = _f(True, "fail when two non-adjacent links cross")


@dataclass(frozen=True)
class WeightsConfig:
    primary: float = _f(1.0e5, "W of the end-effector task (paper: 0.1 per mm^2)", "1/m^2", lo=0)
    obstacle: float = _f(2.0e7, "Wc of the obstacle task (paper: 20 per mm^2)", "1/m^2", lo=0)
    joint_limit: float = _f(50.0, "W_W, peak of the joint-limit weight Eq. (10)", "1/rad^2", lo=0)
    damping: float = _f(50.0, "Ws, singularity damping Eq. (8)", "1/rad^2", lo=0)
    task_axes: tuple[float, ...] | None = _f(None, "per-axis factors of W, one per task row (x, y[, z][, rx, ry, rz]); default all 1")
    joint_limit_margin_deg: float = _f(10.0, "rho of Eq. (10): width of the ramp inside each limit", "deg",
                                       lo=0, lo_open=True)


@dataclass(frozen=True)
class GradientConfig:
    alpha: float = _f(1.0, "step along -grad z (GGPM, CLIK)", lo=0)
    damping: float | None = _f(None, "rho of the damped pseudo-inverse; default sqrt(weights.damping / weights.primary), the WLN damping", "m", lo=0)
    kp: float = _f(10.0, "K_P of CLIK (Eq. 26)", "1/s", lo=0)
    joint_limit_gain: float = _f(1.0, "k_l of the joint-limit potential", lo=0)
    obstacle_gain: float = _f(1.0e-5, "eta of the obstacle potential eta (1/c - 1/d0)^2", "m^2", lo=0)
    singularity_gain: float = _f(1.0, "k_s of the manipulability term -k_s sqrt(det(J J^T))", "1/m^2", lo=0)


@dataclass(frozen=True)
class Config:
    """A fully resolved experiment.

    Attributes:
        source: The file it came from ("" when built in code); relative paths resolve against it.
    """

    robot: RobotConfig = field(default_factory=lambda: RobotConfig(planar_chain=PlanarChainConfig()))
    scene: SceneConfig = field(default_factory=SceneConfig)
    planner: PlannerSettings = field(default_factory=PlannerSettings)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    weights: WeightsConfig = field(default_factory=WeightsConfig)
    fps: FpsSettings = field(default_factory=FpsSettings)
    gradient: GradientConfig = field(default_factory=GradientConfig)
    source: str = ""

    @property
    def name(self) -> str:
        return Path(self.source).stem if self.source else "run"

    def replace(self, overrides: Mapping[str, Any] | list[str]) -> "Config":
        """A copy with dotted-key overrides applied and validated again."""
        data = config_to_dict(self)
        _apply_overrides(data, parse_overrides(overrides) if isinstance(overrides, list) else dict(overrides),
                         self.source or None)
        return config_from_dict(data, self.source or None)


_SECTIONS = {"robot": RobotConfig, "scene": SceneConfig, "planner": PlannerSettings,
             "controller": ControllerConfig, "weights": WeightsConfig, "fps": FpsSettings,
             "gradient": GradientConfig}


# -- loading ------------------------------------------------------------------------------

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
    try:
        data = yaml_load(text)
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark else ""
        problem = getattr(err, "problem", None) or str(err).splitlines()[0]
        raise ConfigError("", f"YAML syntax error at {where}{problem}", path) from err
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError("", f"the top level must be a mapping of sections, got {type(data).__name__}", path)
    if overrides:
        _apply_overrides(data, parse_overrides(overrides) if isinstance(overrides, list) else dict(overrides),
                         path)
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


def _apply_overrides(data: dict, overrides: Mapping[str, Any], file: str | Path | None) -> None:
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


def config_from_dict(data: Mapping[str, Any], file: str | Path | None = None) -> Config:
    """Validate a plain mapping (as read from YAML) into a :class:`Config`.

    Raises:
        ConfigError: Naming the first offending key.
    """
    sections = _check_keys(data, _SECTIONS, "", file)
    built = {name: _build(cls, sections.get(name), name, file) for name, cls in _SECTIONS.items()}
    robot: RobotConfig = built["robot"]
    has_chain = robot.planar_chain is not None or "planar_chain" in (sections.get("robot") or {})
    given = [has_chain, robot.urdf is not None, robot.example_robot_data is not None]
    if sum(given) != 1:
        raise ConfigError("robot", "give exactly one of robot.planar_chain, robot.urdf and robot.example_robot_data"
                          + (f" (got {', '.join(n for n, g in zip(ROBOT_SOURCES, given) if g)})" if any(given) else ""),
                          file)
    if has_chain and robot.planar_chain is None:
        built["robot"] = dataclasses.replace(robot, planar_chain=PlanarChainConfig())
    if robot.urdf is not None and file is not None:
        base = Path(file).resolve().parent
        resolved = (base / robot.urdf)
        if resolved.is_file():
            built["robot"] = dataclasses.replace(built["robot"], urdf=str(resolved))
    controller: ControllerConfig = built["controller"]
    if controller.solver != CLOSED_FORM and controller.solver not in available_solvers():
        raise ConfigError("controller.solver",
                          f"unknown or uninstalled QP solver {controller.solver!r}; use {CLOSED_FORM!r} or one of: "
                          + ", ".join(available_solvers()), file)
    hard = [k for k in ("hard_joint_limits", "obstacle_dampers") if getattr(controller, k)]
    if controller.max_joint_speed is not None:
        hard.append("max_joint_speed")
    if hard and (controller.solver == CLOSED_FORM or controller.method in ("ggpm", "clik")):
        raise ConfigError("controller." + hard[0],
                          "hard constraints need the QP form: set controller.solver to a QP backend "
                          f"({', '.join(available_solvers())}) with method wln or fps; the closed form "
                          "cannot enforce inequalities", file)
    for i, obstacle in enumerate(built["scene"].obstacles):
        if not all(math.isfinite(v) for v in obstacle.center):
            raise ConfigError(f"scene.obstacles[{i}].center", "must be finite", file)
        want = 3 if obstacle.shape == "sphere" else 2
        if len(obstacle.center) != want:
            what = "a sphere needs (x, y, z)" if want == 3 else "a vertical cylinder needs (x, y) of its axis"
            raise ConfigError(f"scene.obstacles[{i}].center", f"must have {want} values ({what}), got "
                              f"{len(obstacle.center)}", file)
    if len(built["scene"].goal) not in (2, 3):
        raise ConfigError("scene.goal", f"must have 2 values (x, y) or 3 (x, y, z), got {len(built['scene'].goal)}", file)
    radii = robot.link_radii
    if radii is not None and any(not (r >= 0) for r in radii):
        raise ConfigError("robot.link_radii", f"must be >= 0, got {list(radii)}", file)
    quat = built["scene"].goal_orientation
    norm = math.hypot(*quat) if quat is not None else 1.0
    if not math.isclose(norm, 1.0, abs_tol=1e-3):
        raise ConfigError("scene.goal_orientation", f"must be a unit quaternion (x, y, z, w), got norm {norm:.4g}", file)
    return Config(**built, source=str(file) if file else "")


def _check_keys(data: Any, allowed: Mapping[str, Any] | list[str], prefix: str, file) -> dict:
    if data is None:
        return {}
    if not isinstance(data, Mapping):
        raise ConfigError(prefix or "", f"must be a mapping, got {type(data).__name__} {data!r}", file)
    names = list(allowed)
    for key in data:
        if key not in names:
            hint = difflib.get_close_matches(str(key), names, n=1)
            dotted = f"{prefix}.{key}" if prefix else str(key)
            why = f"unknown key" + (f"; did you mean {hint[0]!r}?" if hint else f"; valid keys: {', '.join(names)}")
            if isinstance(key, str) and ":" in key:
                why += " (YAML needs a space after the colon of 'key: value')"
            raise ConfigError(dotted, why, file)
    return dict(data)


# Ranges of the sections whose dataclasses live elsewhere (they check themselves in
# __post_init__ with a ValueError; checking here first names the full dotted key).
_FOREIGN_META: dict[type, dict[str, dict]] = {
    PlannerSettings: {
        "algorithm": _meta("", choices=ALGORITHMS),
        "resolution": _meta("", "m", lo=0, lo_open=True),
        "attractive_gain": _meta("", lo=0),
        "repulsive_gain": _meta("", lo=0),
        "influence": _meta("", "m", lo=0, lo_open=True),
        "clearance": _meta("", "m", lo=0),
        "potential_weight": _meta("", lo=0),
        "max_reach": _meta("", "m", lo=0, lo_open=True),
        "min_reach": _meta("", "m", lo=0),
        "waypoint_spacing": _meta("", "m", lo=0, lo_open=True),
        "workspace": _meta("", "m"),
    },
    FpsSettings: {
        "max_count": _meta("", lo=1),
        "min_count": _meta("", lo=0),
        "function": _meta("", choices=FUNCTIONS),
        "step": _meta("", lo=0, lo_open=True),
        "scale_min": _meta("", lo=0, hi=1, lo_open=True),
        "scale_max": _meta("", lo=1),
        "when_slow": _meta("", choices=DIRECTIONS),
    },
}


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
    foreign = _FOREIGN_META.get(cls, {})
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


# -- output -------------------------------------------------------------------------------

def config_to_dict(config: Config) -> dict:
    """The config as plain data (lists, dicts, numbers), as written to ``result.json``."""
    def plain(obj: Any) -> Any:
        if dataclasses.is_dataclass(obj):
            return {f.name: plain(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
        if isinstance(obj, (list, tuple)):
            return [plain(v) for v in obj]
        return obj
    data = plain(config)
    data.pop("source", None)
    if data["robot"]["planar_chain"] is None:
        data["robot"].pop("planar_chain")
    for key in ("urdf", "example_robot_data"):
        if data["robot"][key] is None:
            data["robot"].pop(key)
    return data


def _docstring_attributes(cls: type) -> dict[str, str]:
    """``{name: text}`` from the ``Attributes:`` section of a Google-style class docstring."""
    lines = (cls.__doc__ or "").splitlines()
    out: dict[str, str] = {}
    inside, name = False, None
    for line in lines:
        stripped = line.strip()
        if stripped == "Attributes:":
            inside = True
            continue
        if not inside:
            continue
        if not stripped:
            continue
        indent = len(line) - len(line.lstrip())
        if ":" in stripped and indent <= 8 and not stripped.startswith(("``", "-")):
            head, _, rest = stripped.partition(":")
            if head.isidentifier():
                name = head
                out[name] = rest.strip()
                continue
        if indent <= 4:
            break
        if name:
            out[name] += " " + stripped
    # Markdown, not reStructuredText: ``x`` -> `x`, :func:`~a.b` -> `a.b`.
    def markdown(text: str) -> str:
        text = re.sub(r":\w+:`~?([^`]+)`", r"`\1`", " ".join(text.split()))
        return text.replace("``", "`")
    return {k: markdown(v) for k, v in out.items()}


def describe_keys() -> list[tuple[str, str, str, str]]:
    """``(dotted key, default, unit, doc)`` for every key, for the docs."""
    rows = []

    def walk(cls: type, prefix: str) -> None:
        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            key = f"{prefix}.{f.name}"
            hint = hints[f.name]
            inner = [a for a in typing.get_args(hint) if a is not type(None)]
            nested = hint if dataclasses.is_dataclass(hint) else (inner[0] if inner and dataclasses.is_dataclass(inner[0]) else None)
            default = f.default if f.default is not dataclasses.MISSING else (
                f.default_factory() if f.default_factory is not dataclasses.MISSING else "")
            if nested is not None and key != "scene.obstacles":
                walk(nested, key)
                continue
            doc = f.metadata.get("doc") or _docstring_attributes(cls).get(f.name, "")
            unit = f.metadata.get("unit", "")
            if not unit and "[" in doc and "]" in doc.split("[", 1)[1]:
                unit = doc.split("[", 1)[1].split("]", 1)[0]
            rows.append((key, repr(default) if not isinstance(default, str) else default, unit, doc))

    for name, cls in _SECTIONS.items():
        walk(cls, name)
    return rows
