"""The controller's tick in compiled calls around the solve, for the built-in pieces.

A tick of :class:`~fps_qp.controller.Controller` runs, besides the method's solve, a dozen
small steps in Python: the singular check (:mod:`fps_qp.singular`), the integration, three
finite checks, then at ``q_next`` Pinocchio's pass, the state kernel, the link-obstacle
pairs, their smallest clearance and the self-collision check, each its own call. With the
built-in pieces (the robot's own :meth:`~fps_qp.robot.Robot.state` and ``integrate``, the
default capsule pairs, a planar or position :class:`~fps_qp.tasks.EndEffectorTask`, the
controller's :class:`~fps_qp.singular.SingularEscape`) :class:`FastTick` runs them as two
kernels, :func:`advance_kernel` and :func:`evaluation_kernel`, which call the very kernels
the general path calls, in the same order: the results are the general path's bit for bit
(``tests/core/test_fast_tick.py``).

:func:`evaluation_kernel` writes the state and the pairs into one new buffer
(:func:`evaluation_layout`). The controller builds the :class:`~fps_qp.robot.KinematicState`
and :class:`~fps_qp.geometry.ObstaclePairs` objects from it (views, :meth:`FastTick.state_of`,
:meth:`FastTick.pairs_of`) only when someone reads them: the task's error and the recorded
tip come from the buffer's tip, and a method with a compiled step reads the buffer itself
(:meth:`~fps_qp.methods.base.Method.fused_step`; WLN and FPS do, through
:mod:`fps_qp.methods.fused`).

Where a kernel cannot be sure of the general path's answer (a singular error, a value that
is not finite, or one so large that numpy's sum of the vector might overflow) it says so,
and the controller takes the general path for that tick. Without numba (``FPS_QP_NUMBA=0``)
there is no fast tick: the general path is the same functions, in numpy.
"""

from __future__ import annotations

import math

import numpy as np

from .compiled import COMPILED, interpreted, jit
from .faults import CapsulePairs, checks_self_collision
from .geometry import (SELF_CONTACT_DISTANCE, ObstaclePairs, chain_collision_kernel, pairs_kernel, pairs_of,
                       scene_arrays)
from .kinematics import integrated, state_kernel
from .robot import KinematicState, Robot
from .singular import SingularEscape, is_singular
from .task_space import TaskSpace
from .tasks.primary import EndEffectorTask

__all__ = ["FastTick", "advance_kernel", "evaluation_kernel", "surely_finite_sum"]

#: Below this magnitude [any unit] no sum of ``n`` finite values can overflow, in any order.
_HALF_MAX = 0.5 * np.finfo(float).max


@jit
def surely_finite_sum(vector):  # pragma: no cover - compiled
    """Whether ``numpy.add.reduce(vector)`` is finite: 1 yes, 0 no, -1 cannot tell.

    A value that is not finite makes any sum non-finite (0). When every value is below
    ``max / (2 n)`` in magnitude no partial sum, in any order, can overflow (1). Between the
    two, only numpy's own order of summation decides (-1).
    """
    bound = _HALF_MAX / max(vector.size, 1)
    answer = 1
    for value in vector:
        if not math.isfinite(value):
            return 0
        if abs(value) >= bound:
            answer = -1
    return answer


@jit
def advance_kernel(q, qdot, dt, tip_jacobian, rows, axes, error, check_singular):  # pragma: no cover - compiled
    """``(done, q_next)``: what the controller does after the solve, when nothing is special.

    ``qdot`` finite (the controller's check), the singular check of
    :meth:`SingularEscape.resolve <fps_qp.singular.SingularEscape.resolve>` when
    ``check_singular`` (the target not within tolerance), ``q_next = q + qdot dt``
    (:func:`~fps_qp.kinematics.integrated`) and ``q_next`` finite. ``done`` is False when
    ``qdot`` or ``q_next`` is not surely finite or the error is singular: the general path
    then decides (``q_next`` is ``q`` unchanged).

    Args:
        tip_jacobian: The state's tip Jacobian, shape (3, n); the task's Jacobian is its
            first ``rows`` rows (a planar or position task).
    """
    if surely_finite_sum(qdot) != 1:
        return False, q
    if check_singular and is_singular(tip_jacobian[:rows], axes, error):
        return False, q
    q_next = integrated(q, qdot, dt)
    if surely_finite_sum(q_next) != 1:
        return False, q
    return True, q_next


@jit
def evaluation_layout(n, pairs):  # pragma: no cover - compiled
    """Where one configuration's buffer holds each part, for ``n`` joints and ``pairs``
    link-obstacle pairs: the world Jacobian (6 n, Pinocchio's (6, n) column-major order) from
    0, then the tip (3), its rotation (9), the joint points (3 (n+1)), the tip Jacobian (3 n),
    the pairs' closest points and normals (3 pairs each) and clearances (pairs); the last
    value is the buffer's size."""
    tip = 6 * n
    rotation = tip + 3
    points = rotation + 9
    tip_jac = points + 3 * (n + 1)
    point = tip_jac + 3 * n
    normal = point + 3 * pairs
    clearance = normal + 3 * pairs
    return tip, rotation, points, tip_jac, point, normal, clearance, clearance + pairs


@jit
def evaluation_views(buffer, n, pairs):  # pragma: no cover - compiled
    """``(jw, tip, rotation, points, tip_jac, point, normal, clearance)``: the parts of a
    buffer laid out by :func:`evaluation_layout`, as views of the shapes
    :class:`~fps_qp.robot.KinematicState` and :class:`~fps_qp.geometry.ObstaclePairs` hold
    (``jw`` column-major, as ``np.array(data.J)`` gives it)."""
    tip, rotation, points, tip_jac, point, normal, clearance, end = evaluation_layout(n, pairs)
    return (buffer[:tip].reshape((n, 6)).T, buffer[tip:rotation], buffer[rotation:points].reshape((3, 3)),
            buffer[points:tip_jac].reshape((n + 1, 3)), buffer[tip_jac:point].reshape((3, n)),
            buffer[point:normal].reshape((pairs, 3)), buffer[normal:clearance].reshape((pairs, 3)),
            buffer[clearance:end])


@jit
def evaluation_kernel(J, tip_in, rotation_in, joints, skew, offset, parallel, obstacles, link_radii, starts, ends,
                      check_self, contact, buffer):  # pragma: no cover - compiled
    """The kinematic state, the link-obstacle pairs, their smallest clearance and the
    self-collision check of one configuration, into ``buffer`` (:func:`evaluation_layout`):
    ``(smallest clearance, i, j)``.

    :func:`~fps_qp.kinematics.state_kernel` (its arguments up to ``parallel``), then
    :func:`~fps_qp.geometry.pairs_kernel` on its points when there are obstacles, the
    smallest clearance as ``numpy.minimum.reduce`` gives it (NaN if one is; ``inf`` without
    pairs), and when ``check_self`` :func:`~fps_qp.geometry.chain_collision_kernel`'s pair
    of solid links, ``(-1, -1)`` for none (and when not checked).
    """
    n = J.shape[1]
    jw, tip, rotation, points, tip_jac, point, normal, clearance = evaluation_views(
        buffer, n, n * obstacles.shape[0])
    state_kernel(J, tip_in, rotation_in, joints, skew, offset, parallel, jw, tip, rotation, points, tip_jac)
    smallest = math.inf
    if clearance.size:
        pairs_kernel(points, obstacles, link_radii, point, normal, clearance)
        smallest = clearance[0]
        for p in range(1, clearance.size):
            value = clearance[p]
            if value != value:
                smallest = value
                break
            if value < smallest:
                smallest = value
    i = j = -1
    if check_self:
        i, j = chain_collision_kernel(points, starts, ends, contact)
    return smallest, i, j


class FastTick:
    """The kernels for one controller's robot, pairs, task and escape (see the module).

    :attr:`evaluates` and :attr:`advances` say which of the two applies (neither when a piece
    is not the built-in one, or nothing is compiled); :meth:`fits` says whether the
    controller still holds the pieces it was built for.
    """

    __slots__ = ("robot", "pairs", "task", "space", "singular", "evaluates", "advances", "_robot_methods",
                 "_rows", "checks_self", "_scene", "_tip_at", "_tip_jacobian_at")

    def __init__(self, robot: Robot, pairs, task, singular) -> None:
        self.robot, self.pairs, self.task, self.singular = robot, pairs, task, singular
        self.space = task.space
        self._robot_methods = _robot_methods(robot)
        state, pinocchio_pass, integrate, overridden = self._robot_methods
        self.evaluates = COMPILED and not overridden and (state is _BUILT_IN[0] and pinocchio_pass is _BUILT_IN[1]
                                       and robot._views is not None and type(pairs) is CapsulePairs)
        self.advances = COMPILED and not overridden and (integrate is _BUILT_IN[2] and type(task) is EndEffectorTask
                         and type(self.space) is TaskSpace and self.space.kind != "pose"
                         and type(singular) is SingularEscape)
        self._rows = len(self.space.rows)
        #: Whether the chain is long enough for the self-collision check.
        self.checks_self = checks_self_collision(robot)
        self._scene: tuple = (None,)   # (obstacles, radii, their arrays, buffer size) of the last evaluation
        self._tip_at, self._tip_jacobian_at = (int(at) for at in _layout(robot.n, 0)[:4:3])   # where they sit

    def fits(self, controller) -> bool:
        """Whether the controller still holds the pieces this was built for."""
        return (controller.robot is self.robot and controller.obstacle_pairs is self.pairs
                and controller.target_task is self.task and self.task.space is self.space
                and controller.singular is self.singular and _robot_methods(self.robot) == self._robot_methods)

    def advance(self, q: np.ndarray, qdot: np.ndarray, dt: float, tip_jacobian: np.ndarray, error: np.ndarray,
                check_singular: bool) -> np.ndarray | None:
        """``q_next``, or None when the general path must decide (:func:`advance_kernel`)."""
        axes = self.task.axes
        if type(axes) is not np.ndarray or type(error) is not np.ndarray or axes.shape != error.shape \
                or axes.shape[0] != self._rows:
            return None     # what numpy would broadcast, or refuse: the general path
        done, q_next = advance_kernel(q, qdot, dt, tip_jacobian, self._rows, axes, error, check_singular)
        return q_next if done else None

    def evaluate(self, q: np.ndarray, check_self: bool) -> tuple[np.ndarray, int, float | None,
                                                                 tuple[int, int] | None]:
        """``(buffer, obstacles, smallest clearance or None without pairs, self-collision hit)``
        at ``q`` (a float array no-one writes to): :meth:`Robot.state` and the capsule pairs,
        bit for bit, in one new buffer (:func:`evaluation_layout`; :meth:`state_of` and
        :meth:`pairs_of` read it). The hit is
        :func:`~fps_qp.geometry.first_chain_self_collision`'s on the solid links, ``(-1, -1)``
        for none, or None when not checked (``check_self`` False, or a chain too short)."""
        robot = self.robot
        joints = robot._pinocchio_pass(q)
        J, tip_in, rotation_in, _ = robot._views
        skew, offset, parallel = robot._kernel_axis
        obstacles, radii, size = self._scene_arrays()
        buffer = np.empty(size)
        check = check_self and self.checks_self
        starts, ends = robot.solid_link_ends
        smallest, i, j = evaluation_kernel(J, tip_in, rotation_in, joints, skew, offset, parallel, obstacles, radii,
                                           starts, ends, check, SELF_CONTACT_DISTANCE, buffer)
        hit = self_hit(i, j, check)
        k = obstacles.shape[0]
        return buffer, k, (float(smallest) if k else None), hit

    def _scene_arrays(self) -> tuple[np.ndarray, np.ndarray, int]:
        """:func:`~fps_qp.geometry.scene_arrays` of the scene's present obstacles and the link
        radii, and the size of an evaluation's buffer; worked out again only when either is
        replaced."""
        scene, radii = self.pairs.scene.obstacles, self.pairs.radii
        cached = self._scene
        if cached[0] is not scene or cached[1] is not radii or (radii is not None and cached[3] is not radii):
            n = self.robot.n   # radii the kernel cannot read as they are (a list...) are converted every call
            obstacles, link_radii = scene_arrays(self.pairs.scene, n, radii)
            cached = self._scene = (scene, radii, obstacles, link_radii, int(_layout(n, n * obstacles.shape[0])[-1]))
        return cached[2], cached[3], cached[4]

    def state_of(self, q: np.ndarray, buffer: np.ndarray, obstacles: int) -> KinematicState:
        """The :class:`KinematicState` of :meth:`evaluate`'s buffer at ``q`` (views of it)."""
        n = self.robot.n
        return self.robot._kernel_state(q, _views(buffer, n, n * obstacles)[:5])

    def pairs_of(self, buffer: np.ndarray, obstacles: int) -> ObstaclePairs:
        """The :class:`ObstaclePairs` of :meth:`evaluate`'s buffer (views of it)."""
        n = self.robot.n
        point, normal, clearance = _views(buffer, n, n * obstacles)[5:]
        return pairs_of(obstacles, point, normal, clearance)

    def reads_tip_error(self, controller) -> bool:
        """Whether the controller's target error is its task space's built-in one, so that
        the buffer's tip gives it: this tick's pieces still the controller's, and no ``error``
        of one's own on the task, its class, its space or the space's class."""
        task = self.task
        return (self.advances and self.fits(controller) and EndEffectorTask.error is _TASK_ERROR
                and TaskSpace.error is _SPACE_ERROR and "error" not in task.__dict__
                and "error" not in getattr(task.space, "__dict__", _NOTHING))

    def tip(self, buffer: np.ndarray) -> np.ndarray:
        """The tip position [m] in :meth:`evaluate`'s buffer (a view)."""
        at = self._tip_at
        return buffer[at:at + 3]

    def tip_jacobian(self, buffer: np.ndarray) -> np.ndarray:
        """The tip Jacobian, shape (3, n), in :meth:`evaluate`'s buffer (a view)."""
        n, at = self.robot.n, self._tip_jacobian_at
        return buffer[at:at + 3 * n].reshape(3, n)


def self_hit(i: int, j: int, checked: bool) -> tuple[int, int] | None:
    """The self-collision answer of :func:`evaluation_kernel`'s ``(i, j)``: the pair,
    ``(-1, -1)`` for none, None when not ``checked``."""
    return ((int(i), int(j)) if i >= 0 else (-1, -1)) if checked else None


_layout = interpreted(evaluation_layout)   # the same functions, for the Python side without a call into numba
_views = interpreted(evaluation_views)


def _robot_methods(robot: Robot) -> tuple:
    """The robot's methods the fast tick stands in for, and whether the instance overrides
    one of them (a test may swap one on the class, a user on the instance)."""
    cls = type(robot)
    own = getattr(robot, "__dict__", _NOTHING)
    return cls.state, cls._pinocchio_pass, cls.integrate, not own.keys().isdisjoint(_STOOD_IN)


_NOTHING: dict = {}


#: The names of those methods.
_STOOD_IN = ("state", "_pinocchio_pass", "integrate")


#: Robot's own methods, as this module was imported (a test may swap them on the class).
_BUILT_IN = (Robot.state, Robot._pinocchio_pass, Robot.integrate)
#: The task's and the task space's own error, likewise.
_TASK_ERROR, _SPACE_ERROR = EndEffectorTask.error, TaskSpace.error
