"""From a config to the objects of one run: robot, scene, tasks, limits, method, controller.

Every way of running fps-qp (``fps-qp run``, :func:`fps_qp.run`, the harness,
:meth:`fps_qp.Controller.from_config`) builds through these functions, so a key means the
same thing everywhere.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .config import MAX_LENGTH_M, Config
from .controller import Controller
from .errors import ConfigError, UrdfError
from .faults import capsule_pairs, configuration_faults
from .limits import JointPositionLimit, JointVelocityLimit, Limit, ObstacleDamper, SelfCollisionDamper
from .methods.registry import get_method
from .robot import Robot, joint_midpoints
from .scene import Obstacle, Scene
from .self_collision import SelfCollisionModel
from .task_space import TaskSpace
from .tasks import DampingTask, EndEffectorTask, JointLimitTask, ObstacleTask, Task

__all__ = ["build_controller", "build_limits", "build_obstacle_pairs", "build_robot", "build_scene", "build_task_space",
           "build_tasks", "default_start", "initial_configuration"]


def build_robot(config: Config) -> Robot:
    """The arm the config names, with its link radii.

    Raises:
        ConfigError: The URDF is missing, does not load or makes no sense as an arm (no
            joint on the chain, a joint's limits reversed, zero length, a mimic joint on the
            chain), lacks the end-effector frame, or a locked joint or a link radius does not
            fit it; named on the key, and on the command line for a ``--set`` value.
    """
    rc = config.robot
    locked = dict(rc.locked_joints or {})
    source = ("robot.example_robot_data" if rc.example_robot_data is not None else
              "robot.urdf" if rc.urdf is not None else "robot.planar_chain")
    try:
        if rc.planar_chain is not None:
            pc = rc.planar_chain
            robot = Robot.planar_chain(pc.links, pc.link_length, pc.joint_limit_deg)
            if (rc.end_effector or "tip") != "tip" or locked:
                robot = Robot(robot.model, rc.end_effector or "tip", robot.source, locked_q=locked)
        elif rc.example_robot_data is not None:
            robot = Robot.from_example_robot_data(rc.example_robot_data, rc.end_effector, locked_q=locked)
        else:
            # config validation made the path absolute (resolve_urdf): no fallback here
            robot = Robot.from_urdf(Path(rc.urdf), rc.end_effector or "tip", locked_q=locked)
    except UrdfError as err:
        text = str(err)
        if text.startswith("robot.locked_joints: "):
            raise ConfigError("robot.locked_joints", text.split(": ", 1)[1], config.origin("robot.locked_joints")) from err
        key = "robot.end_effector" if "no frame named" in text else source
        raise ConfigError(key, text, config.origin(key)) from err
    if robot.reach > MAX_LENGTH_M:
        raise ConfigError(source, f"the arm is {robot.reach:.3g} m long; fps-qp takes arms up to {MAX_LENGTH_M:g} m",
                          config.origin(source))
    if rc.link_radii is not None:
        radii = np.asarray(rc.link_radii, dtype=float)
        if radii.size not in (1, robot.n):
            raise ConfigError("robot.link_radii", f"needs one value per link ({robot.n}) or one for all, "
                              f"got {radii.size}", config.origin("robot.link_radii"))
        robot.link_radii = np.broadcast_to(radii, (robot.n,)).copy()
    return robot


def build_obstacle_pairs(config: Config, robot: Robot, scene: Scene):
    """``state -> ObstaclePairs``: capsules around the links (``robot.collision: capsules``)
    or the URDF's collision geometry through coal (``urdf``), called right after
    ``robot.state`` (it reuses that pass's placements).

    Raises:
        ConfigError: ``urdf`` for a model without collision geometry (or its meshes).
    """
    if config.robot.collision == "capsules":
        if not any(o.is_exact for o in scene.obstacles):
            return capsule_pairs(robot, scene)
        from .shapes import ShapeDistances, scene_pairs, split_scene

        classic, classic_index, exact = split_scene(scene)
        try:
            shapes = ShapeDistances(exact, robot.link_radii)
        except (OSError, RuntimeError, ValueError) as err:    # a mesh that does not load
            raise ConfigError("scene.obstacles", str(err), config.origin("scene.obstacles")) from err
        return scene_pairs(capsule_pairs(robot, classic), classic_index, shapes)
    from .collision import ExactDistances

    try:
        exact = ExactDistances.from_robot(robot, scene.obstacles)
    except UrdfError as err:
        raise ConfigError("robot.collision", str(err), config.origin("robot.collision")) from err
    return lambda state: exact.pairs(robot.pinocchio_q(state.q), robot.data, kinematics_done=True)


def build_task_space(config: Config, robot: Robot) -> TaskSpace:
    """The task space: ``controller.task``, or for ``auto`` planar for a planar arm, else
    position.

    Raises:
        ConfigError: The goal's size does not fit the task.
    """
    c = config.controller
    goal = config.scene.goal
    kind = c.task
    if kind == "auto":
        kind = "planar" if robot.is_planar else "position"
    want = 2 if kind == "planar" else 3
    if len(goal) != want:
        raise ConfigError("scene.goal", f"the {kind} task needs {want} values "
                          f"({'x, y' if want == 2 else 'x, y, z'}), got {len(goal)}"
                          + (f" (controller.task: auto picks {kind} for this arm)" if c.task == "auto" else ""),
                          config.origin("scene.goal"))
    if kind == "planar":
        for i, o in enumerate(config.scene.obstacles):
            if o.shape != "cylinder" or o.length is not None:
                raise ConfigError(f"scene.obstacles[{i}].shape", "a planar task takes vertical cylinders only "
                                  "(a sphere needs controller.task: position or pose)",
                                  config.origin(f"scene.obstacles[{i}].shape"))
    if config.scene.goal_orientation is not None and kind != "pose":
        raise ConfigError("scene.goal_orientation", f"is for controller.task: pose (the task is {kind})",
                          config.origin("scene.goal_orientation"))
    axes = config.weights.task_axes
    if axes is not None and len(axes) != TaskSpace(kind).dim:
        raise ConfigError("weights.task_axes", f"the {kind} task has {TaskSpace(kind).dim} rows, got {len(axes)} values",
                          config.origin("weights.task_axes"))
    return TaskSpace(kind, math.radians(c.orientation_tolerance_deg), c.max_tip_angular_speed)


def initial_configuration(config: Config, robot: Robot, obstacle_pairs=None) -> np.ndarray:
    """``robot.initial_q_deg`` in radians, checked against the joint count and limits; when
    it is not given, :func:`default_start`.

    Args:
        obstacle_pairs: ``state -> ObstaclePairs`` (:func:`build_obstacle_pairs`), with which
            the default start of a 3-D arm is checked for collisions; None: not checked.
    """
    file = config.origin("robot.initial_q_deg")
    if config.robot.initial_q_deg is None:
        return default_start(config, robot, obstacle_pairs)
    q = np.radians(np.asarray(config.robot.initial_q_deg, dtype=float))
    if q.size != robot.n:
        raise ConfigError("robot.initial_q_deg", f"needs one value per joint ({robot.n}), got {q.size}", file)
    outside = np.flatnonzero((q < robot.lower - 1e-12) | (q > robot.upper + 1e-12))
    if outside.size:
        i = int(outside[0])
        raise ConfigError("robot.initial_q_deg",
                          f"{robot.joint_names[i]} = {math.degrees(q[i]):g} deg is outside its limits "
                          f"[{math.degrees(robot.lower[i]):g}, {math.degrees(robot.upper[i]):g}] deg", file)
    return q


SINGULAR_START = 1e-3
"""Smallest singular value of the tip's Jacobian, relative to the arm's reach [m/rad per m],
below which :func:`default_start` counts a candidate start as singular."""


def default_start(config: Config, robot: Robot, obstacle_pairs=None) -> np.ndarray:
    """The start when ``robot.initial_q_deg`` is not given [rad].

    A planar arm starts stretched, at all zeros clipped into the limits (the paper's start;
    its singular first step is resolved by the controller, :mod:`fps_qp.singular`). A 3-D arm
    starts at the midpoint of its joint limits (0 for a joint without limits) or at the
    clipped zeros, whichever is collision-free and has the larger smallest singular value of
    the tip's position Jacobian (ties: the midpoint). The midpoint keeps every joint as far
    from its limits as it can be, and for the Panda it is an elbow-bent pose (0, 0, 0, -90,
    0, 107, 0) deg, near the Franka "ready" pose; where it is singular (the Kinova's is the
    arm folded at 180 deg) the zeros usually are not.

    Raises:
        ConfigError: On ``robot.initial_q_deg``, when both candidates collide or are singular
            (smallest singular value below :data:`SINGULAR_START` times the reach).
    """
    zero = np.clip(np.zeros(robot.n), robot.lower, robot.upper)
    if robot.is_planar:
        return zero
    middle = joint_midpoints(robot.lower, robot.upper)
    usable = []
    for q in (middle, zero):
        state = robot.state(q)
        pairs = None if obstacle_pairs is None else obstacle_pairs(state)
        if pairs is not None and configuration_faults(robot, state, pairs, config.controller.self_collision):
            continue
        usable.append((float(np.linalg.svd(state.tip_jacobian, compute_uv=False)[-1]), q))
    best = max(usable, key=lambda scored: scored[0], default=None)
    if best is None or best[0] < SINGULAR_START * robot.reach:
        why = "collide" if best is None else "are singular"
        raise ConfigError("robot.initial_q_deg", f"not given, and both default starts of this 3-D arm {why} (the midpoint "
                          f"of the joint limits, {np.round(np.degrees(middle), 1).tolist()} deg, and all zeros): give a "
                          f"start pose, {robot.n} angles in deg ({', '.join(robot.joint_names)})",
                          config.origin("robot.initial_q_deg"))
    return best[1]


def build_scene(config: Config) -> Scene:
    """The scene the config names."""
    sc = config.scene
    return Scene(goal=np.array(sc.goal),
                 obstacles=tuple(_obstacle(o) for o in sc.obstacles),
                 obstacle_influence=sc.obstacle_influence,
                 goal_orientation=None if sc.goal_orientation is None else np.array(sc.goal_orientation))


def _obstacle(entry) -> Obstacle:
    """The :class:`~fps_qp.scene.Obstacle` of a ``scene.obstacles`` entry (the paper's
    shapes from centre, radius and shape alone, as always)."""
    if entry.shape in ("sphere", "cylinder") and entry.length is None:
        return Obstacle(np.array(entry.center), entry.radius, entry.shape)
    return Obstacle(np.array(entry.center), entry.radius, entry.shape, size=entry.size, orientation=entry.orientation,
                    length=entry.length, axis=entry.axis, normal=entry.normal, file=entry.file, scale=entry.scale,
                    convex=entry.convex)


def build_tasks(config: Config, robot: Robot, space: TaskSpace) -> list[Task]:
    """Eq. (19)'s tasks, in the order their terms are summed: primary, obstacle, joint
    limits, damping, and the soft self-collision task when ``weights.self_collision`` > 0."""
    c, w = config.controller, config.weights
    axes = None if w.task_axes is None else np.array(w.task_axes, dtype=float)
    tasks = [EndEffectorTask(w.primary, space, axes, c.gain, c.max_tip_speed, c.tolerance),
             ObstacleTask(w.obstacle, config.scene.obstacle_influence),
             JointLimitTask(w.joint_limit, robot.lower, robot.upper, math.radians(w.joint_limit_margin_deg)),
             DampingTask(w.damping)]
    if w.self_collision > 0:
        from .tasks.self_collision import SelfCollisionTask

        tasks.append(SelfCollisionTask(SelfCollisionModel(robot, c.self_collision_distance), w.self_collision,
                                       c.self_collision_influence))
    return tasks


def build_limits(config: Config, robot: Robot) -> list[Limit]:
    """The hard limits the config switches on: joint position box, joint speed box, obstacle
    velocity dampers, self-collision dampers (folded in this order)."""
    c = config.controller
    limits: list[Limit] = []
    if c.hard_joint_limits:
        limits.append(JointPositionLimit(robot.lower, robot.upper, robot.joint_names))
    if c.max_joint_speed:
        limits.append(JointVelocityLimit(c.max_joint_speed, robot.n, robot.joint_names))
    if c.obstacle_dampers:
        limits.append(ObstacleDamper(c.damper_gain, c.safety_distance, c.damper_influence, c.dt,
                                     c.damper_form, c.damper_speed))
    if c.self_collision_avoidance:
        limits.append(SelfCollisionDamper(SelfCollisionModel(robot, c.self_collision_distance), c.damper_gain,
                                          c.self_collision_distance, c.self_collision_influence, c.dt,
                                          c.damper_form, c.damper_speed))
    return limits


def build_controller(config: Config) -> Controller:
    """The :class:`~fps_qp.controller.Controller` of a config (its target: ``scene.goal``).

    Raises:
        ConfigError: Input that cannot run at all.
    """
    robot = build_robot(config)
    scene = build_scene(config)
    obstacle_pairs = build_obstacle_pairs(config, robot, scene)
    q0 = initial_configuration(config, robot, obstacle_pairs)
    space = build_task_space(config, robot)
    tasks = build_tasks(config, robot, space)
    try:
        method_class = get_method(config.controller.method)
    except KeyError as err:
        raise ConfigError("controller.method", str(err.args[0]), config.origin("controller.method")) from err
    method = method_class.from_config(config, robot, tasks)
    limits = build_limits(config, robot)   # config validation refused limits for a closed form
    return Controller(robot, scene, tasks, limits, method, q0=q0, tolerance=config.controller.tolerance,
                      self_collision=config.controller.self_collision,
                      obstacle_pairs=obstacle_pairs)
