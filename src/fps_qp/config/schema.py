"""The schema of a config: its sections as frozen dataclasses.

Every key carries its documentation, unit and range in its field's metadata (``_f``); the
sections whose dataclasses live with their subsystem (``planner``, ``fps``) get theirs from
:data:`FOREIGN_META`. :mod:`.validation` checks values against them, :mod:`.keys` prints them.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping

from ..limits.dampers import DAMPER_FORMS
from ..methods.registry import method_names
from ..methods.solvers import CLOSED_FORM
from ..planning.settings import ALGORITHMS, PlannerSettings
from ..scene import SHAPES
from ..scheduling.fps import DIRECTIONS, FUNCTIONS, FpsSettings
from ..task_space import TASKS
from ..urdf import MAX_JOINTS

__all__ = [
    "Config", "RobotConfig", "PlanarChainConfig", "SceneConfig", "ObstacleConfig",
    "ControllerConfig", "WeightsConfig", "GradientConfig", "SECTIONS", "FOREIGN_META",
    "MAX_LINKS", "FPS_TASKS", "MAX_LENGTH_M", "ROBOT_SOURCES", "COLLISION_MODELS",
    "TASK_CHOICES", "MAX_ITEMS", "COMMAND_LINE", "config_to_dict", "set_by",
]

MAX_LINKS = MAX_JOINTS
"""Upper bound of ``robot.planar_chain.links`` (and of a URDF's movable joints,
:data:`fps_qp.urdf.MAX_JOINTS`): building the model grows much faster than linearly in the
joint count (300 links take ~2 GB)."""
FPS_TASKS = ("primary", "obstacle", "joint_limit", "damping")
MAX_LENGTH_M = 1e3
"""Largest magnitude a length key (unit m) accepts: a bound on nonsense, far above any arm,
that keeps squares and grids of lengths finite."""
MAX_ITEMS = 1000
"""Longest list a key accepts (``scene.obstacles`` included): a bound on nonsense that keeps
the planner's field and the loop's obstacle pairs affordable."""
COMMAND_LINE = "command line (--set)"
"""Where an error says a value came from when it was set with ``--set``."""


def _meta(doc: str, unit: str = "", lo: float | None = None, hi: float | None = None,
          lo_open: bool = False, choices: tuple | Callable[[], list[str]] | None = None,
          length: int | None = None, scalar: bool = False, shown_default: str | None = None) -> dict:
    """A key's documentation and checks: unit (a unit expression such as ``m/s`` or
    ``1/rad^2``, empty when dimensionless), range (``lo_open``: ``lo`` excluded; for a list,
    of each value), choices (a tuple, or a function that lists them when the key is checked),
    length; ``scalar``: a list key that also takes one value (for all); ``shown_default``:
    the default as the key table states it, when the field's own default is not the whole
    story (``planner.resolution``)."""
    return {"doc": doc, "unit": unit, "lo": lo, "hi": hi, "lo_open": lo_open,
            "choices": choices, "length": length, "scalar": scalar, "shown_default": shown_default}


def _f(default: Any, *args: Any, **kw: Any) -> Any:
    """A dataclass field with its default and :func:`_meta`."""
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
    initial_q_deg: tuple[float, ...] | None = _f(None, "start configuration, one value per joint; default: a planar arm starts at all zeros (clipped into the limits), "
                                                "a 3-D arm at the midpoint of its joint limits or at all zeros, whichever is collision-free and farther from "
                                                "singularity (larger smallest singular value of the tip's Jacobian), refused with a clear error when neither is usable", "deg")
    end_effector: str | None = _f(None, "end-effector frame name; default tip (planar_chain, urdf) or the arm's tool frame (example_robot_data)")
    locked_joints: dict[str, float] | None = _f(None, "values of the joints off the chain to the end-effector, in their URDF units (rad or m); default Pinocchio's neutral")
    link_radii: tuple[float, ...] | None = _f(None, "capsule radius of each link, or one value for all; default 0 (the segment, the paper's model)", "m",
                                               lo=0, scalar=True)
    collision: str = _f("capsules", "link-obstacle distances: capsules around the links, or urdf (the URDF's collision geometry, exact, through coal)",
                        choices=COLLISION_MODELS)


@dataclass(frozen=True)
class ObstacleConfig:
    center: tuple[float, ...] = _f((0.0, 0.0), "centre: (x, y) of a cylinder's axis, (x, y, z) of a sphere", "m")
    radius: float = _f(0.012, "radius", "m", lo=0, lo_open=True)
    shape: str = _f("cylinder", "cylinder (vertical, infinite height: the paper's; finite with length), sphere, box, capsule, halfspace or mesh "
                    "(the last four and the finite cylinder for 3-D tasks, measured exactly through coal)", choices=SHAPES)
    size: tuple[float, ...] | None = _f(None, "box: full extents along its own axes (x, y, z)", "m", lo=0, lo_open=True, length=3)
    orientation: tuple[float, ...] | None = _f(None, "box, mesh: orientation of its axes as a quaternion (x, y, z, w); default the world's", length=4)
    length: float | None = _f(None, "capsule, cylinder: length of the axis segment through center (a cylinder with a length is finite and needs center (x, y, z))", "m",
                              lo=0, lo_open=True)
    axis: tuple[float, ...] | None = _f(None, "capsule, finite cylinder: direction of the axis; default (0, 0, 1)", length=3)
    normal: tuple[float, ...] | None = _f(None, "halfspace: normal of its boundary plane through center, pointing into free space (a floor: (0, 0, 1))", length=3)
    file: str | None = _f(None, "mesh: file coal loads (STL, OBJ, DAE...), relative to the config file; placed at center, turned by orientation")
    scale: float = _f(1.0, "mesh: factor on the file's coordinates (0.001 for a file in mm)", lo=0, lo_open=True)
    convex: bool = _f(False, "mesh: use the mesh's convex hull (it has an inside, which a triangle soup has not)")


@dataclass(frozen=True)
class SceneConfig:
    goal: tuple[float, ...] = _f((0.002, 0.140), "end-effector goal: (x, y) for a planar task, (x, y, z) in 3-D", "m")
    goal_orientation: tuple[float, ...] | None = _f(None, "pose task: goal orientation as a quaternion (x, y, z, w); default the start orientation", length=4)
    obstacles: tuple[ObstacleConfig, ...] = _f((), "obstacles, a list of entries {center: [x, y], radius: r} (a vertical cylinder, "
                                                  "the planar task's only shape; shape: cylinder is the default) or {center: [x, y, z], radius: r, "
                                                  "shape: sphere} (3-D tasks); e.g. obstacles: [{center: [0.1, 0.12], radius: 0.012}]; "
                                                  "3-D tasks also take {shape: box, center: [x, y, z], size: [sx, sy, sz], orientation: [qx, qy, qz, qw]}, "
                                                  "{shape: capsule, center, radius, length, axis}, {shape: cylinder, center: [x, y, z], radius, length, axis}, "
                                                  "{shape: halfspace, center, normal} and {shape: mesh, file, center, orientation, scale, convex}")
    obstacle_influence: float = _f(0.02, "d0 of the obstacle task, from the obstacle surface", "m", lo=0)


@dataclass(frozen=True)
class ControllerConfig:
    method: str = _f("fps", "IK method: fps, wln, ggpm, clik, or a name registered with fps_qp.register_method",
                     choices=method_names)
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
    gain: float | None = _f(None, "K of the common rule xdot = K (x_d - x), clipped to max_tip_speed; default (null) 0.5/dt, "
                            "a step closes half the error (Pink's and mink's task gain 0.5); the experiments pin 10 (the default before), 1 (the slow profile) or 50 (this rule at dt = 0.01 s)",
                            "1/s", lo=0, lo_open=True)
    max_tip_speed: float = _f(0.5, "clip of the commanded end-effector speed", "m/s", lo=0, lo_open=True)
    path_speed: float = _f(0.05, "CLIK's feed-forward speed along the path", "m/s", lo=0)
    hard_joint_limits: bool = _f(False, "QP only: box bounds keep every joint inside its limits")
    max_joint_speed: float | None = _f(None, "QP only: joint speed bound (AX-12: about 6)", "rad/s", lo=0, lo_open=True)
    obstacle_dampers: bool = _f(False, "QP only: velocity-damper inequalities keep clearance >= safety_distance")
    damper_gain: float = _f(0.5, "xi of the step damper form: the fraction of the margin c - d_s one step of controller.dt may close (rate damper_gain / dt)", lo=0, hi=1, lo_open=True)
    damper_form: str = _f("step", "velocity-damper rows J qdot <= rate (c - d_s): step (rate damper_gain / dt, a one-step barrier) or neo (Faverjon-Tournassoud / NEO: rate damper_speed / (damper_influence - safety_distance), independent of dt)",
                          choices=DAMPER_FORMS)
    damper_speed: float = _f(1.0, "xi of the neo damper form: the approach speed allowed where a pair enters damper_influence, slowing linearly to 0 at safety_distance", "m/s", lo=0, lo_open=True)
    safety_distance: float = _f(0.002, "d_s of the velocity damper, from the obstacle surface", "m", lo=0)
    damper_influence: float = _f(0.03, "a pair gets a damper row below this clearance", "m", lo=0, lo_open=True)
    self_collision: bool = _f(True, "fail when two non-adjacent links cross")
    self_collision_avoidance: bool = _f(False, "QP only: velocity dampers (damper_form, damper_gain, damper_speed) keep every checked pair of link capsules "
                                        "(robot.link_radii) >= self_collision_distance apart; the pairs: non-adjacent links, minus those the arm's SRDF "
                                        "disables (example-robot-data's, found beside its URDF) and those always closer than self_collision_distance")
    self_collision_distance: float = _f(0.01, "d_s of the self-collision dampers, between two link capsule surfaces", "m", lo=0)
    self_collision_influence: float = _f(0.05, "a link pair gets a self-collision damper row below this distance", "m", lo=0, lo_open=True)


@dataclass(frozen=True)
class WeightsConfig:
    primary: float = _f(1.0e5, "W of the end-effector task (paper: 0.1 per mm^2)", "1/m^2", lo=0)
    obstacle: float = _f(2.0e7, "Wc of the obstacle task (paper: 20 per mm^2)", "1/m^2", lo=0)
    joint_limit: float = _f(50.0, "W_W, peak of the joint-limit weight Eq. (10)", "1/rad^2", lo=0)
    damping: float = _f(50.0, "Ws, singularity damping Eq. (8)", "1/rad^2", lo=0)
    self_collision: float = _f(0.0, "weight of the soft self-collision task (the obstacle task's term on each link pair closer than controller.self_collision_influence, "
                               "pairs as for controller.self_collision_avoidance); 0: no task", "1/m^2", lo=0)
    task_axes: tuple[float, ...] | None = _f(None, "per-axis factors of W, one per task row (x, y[, z][, rx, ry, rz]), each >= 0; default 1 for the position rows and, for a pose task, (tolerance / orientation_tolerance)^2 m^2/rad^2 for the rotation rows, so that an error at the position tolerance and one at the orientation tolerance cost the same (5 mm ~ 2 deg: 1 mm ~ 0.4 deg)",
                                              lo=0)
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
        command_line: The dotted keys set on the command line (``--set``), which errors
            attribute to the command line (:meth:`origin`); not part of the config's value.
    """

    robot: RobotConfig = field(default_factory=lambda: RobotConfig(planar_chain=PlanarChainConfig()))
    scene: SceneConfig = field(default_factory=SceneConfig)
    planner: PlannerSettings = field(default_factory=PlannerSettings)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    weights: WeightsConfig = field(default_factory=WeightsConfig)
    fps: FpsSettings = field(default_factory=FpsSettings)
    gradient: GradientConfig = field(default_factory=GradientConfig)
    source: str = ""
    command_line: tuple[str, ...] = field(default=(), compare=False)

    @property
    def name(self) -> str:
        return Path(self.source).stem if self.source else "run"

    def origin(self, key: str) -> str | None:
        """Where the value of dotted ``key`` came from, for an error message:
        :data:`COMMAND_LINE` for a key set with ``--set``, else the config file (None in code)."""
        return COMMAND_LINE if set_by(key, self.command_line) else (self.source or None)

    def replace(self, overrides: Mapping[str, Any] | list[str]) -> "Config":
        """A copy with dotted-key overrides (a list: ``--set`` items) applied and validated again."""
        # The loaders build Configs, so they are imported when used, not by the schema.
        from .loading import apply_overrides
        from .validation import config_from_dict

        data = config_to_dict(self)
        command_line = apply_overrides(data, overrides, self.source or None)
        return config_from_dict(data, self.source or None, command_line=(*self.command_line, *command_line))


SECTIONS = {"robot": RobotConfig, "scene": SceneConfig, "planner": PlannerSettings,
            "controller": ControllerConfig, "weights": WeightsConfig, "fps": FpsSettings,
            "gradient": GradientConfig}


WHEN_SLOW_DOC = (
    "what FPS does to W when a waypoint is slow: `decrease` (the paper's literal rule) or `increase`. `decrease` is "
    "the default because it needs fewer iterations at the default step rule (K = 0.5/dt), where a waypoint takes one to two "
    "iterations, so that its fast branch raises W; FPS/daqp iterations, decrease vs increase (`fps-qp run "
    "experiments/<config>.yaml --set fps.when_slow=... --set controller.gain=K`): at K = 0.5/dt = 50, case_study_1 "
    "(20 links) 123 vs 311, case_study_2 (5 links) 126 vs 653, panda_spheres 107 vs 662, panda_table 99 vs 686, "
    "ur5_shelf 97 vs 116; at K = 10, case_study_1 609 vs 1295, case_study_2 623 vs 1329, panda_spheres 688 vs 749, "
    "ur5_shelf 534 vs 534; at K = 1, case_study_1 6285 vs 6416, case_study_2 33681 vs 6510. `increase` wins only on "
    "5 links at K = 1.")
"""The documentation of ``fps.when_slow``, with the measurements that chose its default."""


# Ranges of the sections whose dataclasses live elsewhere (they check themselves in
# __post_init__ with a ValueError; checking here first names the full dotted key).
FOREIGN_META: dict[type, dict[str, dict]] = {
    PlannerSettings: {
        "algorithm": _meta("", choices=ALGORITHMS),
        "resolution": _meta("", "m", lo=0, lo_open=True, shown_default="0.002 (planar), 0.01 (3-D)"),
        "attractive_gain": _meta("", "1/m", lo=0),
        "repulsive_gain": _meta("", "m^2", lo=0),
        "influence": _meta("", "m", lo=0, lo_open=True),
        "clearance": _meta("", "m", lo=0),
        "potential_weight": _meta("", lo=0),
        "max_reach": _meta("", "m", lo=0, lo_open=True),
        "min_reach": _meta("", "m", lo=0),
        "waypoint_spacing": _meta("", "m", lo=0, lo_open=True),
        "workspace": _meta("", "m"),
        "smoothing": _meta(""),
    },
    FpsSettings: {
        "max_count": _meta("", lo=1),
        "min_count": _meta("", lo=0),
        "function": _meta("", choices=FUNCTIONS),
        "step": _meta("", lo=0, lo_open=True),
        "scale_min": _meta("", lo=0, hi=1, lo_open=True),
        "scale_max": _meta("", lo=1),
        "when_slow": _meta(WHEN_SLOW_DOC, choices=DIRECTIONS),
    },
}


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
    data.pop("command_line", None)
    if data["robot"]["planar_chain"] is None:
        data["robot"].pop("planar_chain")
    for key in ("urdf", "example_robot_data"):
        if data["robot"][key] is None:
            data["robot"].pop(key)
    return data


def set_by(key: str, keys: tuple[str, ...] | list[str]) -> bool:
    """True when dotted ``key`` (``scene.obstacles[0].radius``) is one of ``keys`` or inside one."""
    return any(key == k or key.startswith((k + ".", k + "[")) for k in keys)
