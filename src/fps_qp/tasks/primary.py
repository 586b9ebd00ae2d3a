"""The primary task: the end-effector tracks a target (Sec. 3.1, the first term of Eq. 19)."""

from __future__ import annotations

import math

import numpy as np

from ..compiled import COMPILED, jit
from ..robot import KinematicState
from ..task_space import TaskSpace
from .base import Task, Tick

__all__ = ["EndEffectorTask", "end_effector_task", "STEP_FRACTION"]

#: The default step rule's ``K dt``: the fraction of the error one tick closes. A waypoint
#: 2 mm on then takes one to two iterations (five times fewer than ``K = 10 1/s`` at
#: ``dt = 0.01 s``, WLN's and FPS's clearance and limits kept; GGPM passes closer:
#: experiments/README.md); the full step (1.0) chatters against the neo dampers' rows and
#: stalls where the half step reaches (issue 12's note).
STEP_FRACTION = 0.5


@jit
def primary_terms(J, axes, xdot, weight, H, c):  # pragma: no cover - compiled
    """``H += w J^T A J`` and ``c += w J^T A xdot`` with ``A = diag(axes)``."""
    m, n = J.shape
    for a in range(n):
        acc = 0.0
        for r in range(m):
            acc += (axes[r] * J[r, a]) * xdot[r]
        c[a] += weight * acc
        for b in range(n):
            acc = 0.0
            for r in range(m):
                acc += (axes[r] * J[r, a]) * J[r, b]
            H[a, b] += weight * acc


@jit
def commanded_kernel(error, gain, max_speed):  # pragma: no cover - compiled
    """``K e`` clipped to ``max_speed``: the common rule of a planar or position task, a new
    array (``numpy.dot``'s sum, BLAS's: the bits of the numpy expression it replaces)."""
    xdot = gain * error
    speed = math.sqrt(np.dot(xdot, xdot))   # an overflow gives inf: the clip then scales by 0
    return xdot if speed <= max_speed else xdot * (max_speed / speed)


def commanded(error: np.ndarray, gain: float, max_speed: float) -> np.ndarray:
    """:func:`commanded_kernel`; interpreted, an overflow of the square (a gain near the float
    range) is as quiet as it is compiled."""
    if COMPILED:
        return commanded_kernel(error, gain, max_speed)
    with np.errstate(over="ignore"):
        return commanded_kernel(error, gain, max_speed)


class EndEffectorTask(Task):
    """``(J qdot - xdot)^T W (J qdot - xdot)`` with ``W = w diag(a)``, tracking a target.

    The task owns its target, its error ``e = x_d - x`` (:class:`~fps_qp.task_space.TaskSpace`:
    the plane, the 3-D position or the pose), its Jacobian and the commanded velocity, the
    common rule ``xdot = K e`` clipped to ``max_tip_speed`` (and for a pose, the angular part
    to the task space's ``max_angular_speed``).

    Args:
        weight: ``w`` [1/m^2]. The paper's 0.1 per mm^2 is 1e5 per m^2.
        space: What the end-effector controls (planar by default, the paper's task).
        axes: ``a``, one factor per task row (x, y[, z][, rx, ry, rz]); the rotation rows'
            factors [m^2/rad^2] turn ``w`` into 1/rad^2. None is the space's
            :meth:`~fps_qp.task_space.TaskSpace.default_axes`: ``I`` (the paper's ``W = w I``)
            for a planar or position task; for a pose, rotation factors that make an error
            at ``tolerance`` and one at the orientation tolerance cost the same.
        gain: ``K`` [1/s]; None (the default) is :data:`STEP_FRACTION` ``/ dt`` of each
            tick: a step closes half the error, as far as ``max_tip_speed`` allows (Pink's
            and mink's task gain, a fraction of the error per step, at 0.5).
        max_tip_speed: Clip of the commanded linear velocity [m/s].
        tolerance: The position tolerance the default rotation factors are matched to [m].
    """

    name = "primary"
    reads_feedforward = False

    def __init__(self, weight: float, space: TaskSpace | None = None, axes: np.ndarray | None = None,
                 gain: float | None = None, max_tip_speed: float = 0.5, tolerance: float = 0.005) -> None:
        super().__init__(weight)
        self.space = space or TaskSpace()
        dim = self.space.dim
        self.axes = self.space.default_axes(tolerance) if axes is None else np.ascontiguousarray(axes, dtype=float)
        if self.axes.shape != (dim,):
            raise ValueError(f"weights.task_axes has {self.axes.size} values; the {self.space.kind} task has "
                             f"{dim} rows")
        self.gain = None if gain is None else float(gain)
        self.max_tip_speed = float(max_tip_speed)
        self.target: np.ndarray | None = None
        self.feedforward = np.zeros(dim)
        self._error_of: tuple[KinematicState, np.ndarray] | None = None
        self._jacobian_of: tuple[KinematicState, np.ndarray] | None = None
        #: Counts the targets set: a cache of the error keys on it (the controller's does).
        self.target_serial = 0

    def set_target(self, target: np.ndarray, feedforward: np.ndarray | None = None) -> None:
        """Track ``target`` (a row of the task's width: x, y[, z][, qx, qy, qz, qw]) with the
        optional feed-forward velocity [m/s] (CLIK's ``xdot_d``)."""
        self.target = np.asarray(target, dtype=float)
        self.feedforward = np.zeros(self.space.dim) if feedforward is None else np.asarray(feedforward, dtype=float)
        self._error_of = self._jacobian_of = None
        self.target_serial += 1

    def error(self, state: KinematicState) -> np.ndarray:
        """``x_d - x`` in the task rows (for a pose ``(p_d - p, log3(R_d R^T))``), computed
        once per state."""
        cached = self._error_of
        if cached is not None and cached[0] is state:
            return cached[1]
        if self.target is None:
            raise ValueError("the end-effector task has no target (call set_target)")
        error = self.space.error(state, self.target)
        self._error_of = (state, error)
        return error

    def jacobian(self, state: KinematicState) -> np.ndarray:
        """The task Jacobian ``-de/dq`` at the task's error, shape (dim, n), C-ordered;
        computed once per state (the solve and the singular check read it)."""
        cached = self._jacobian_of
        if cached is not None and cached[0] is state:
            return cached[1]
        jacobian = np.ascontiguousarray(self.space.jacobian(state, self.error(state)))
        self._jacobian_of = (state, jacobian)
        return jacobian

    def gain_at(self, dt: float) -> float:
        """``K`` [1/s] of a tick of ``dt`` [s]: ``gain``, or ``STEP_FRACTION / dt`` when it is None."""
        return STEP_FRACTION / dt if self.gain is None else self.gain

    def commanded_velocity(self, state: KinematicState, dt: float) -> np.ndarray:
        """``xdot = K e``, clipped to ``max_tip_speed`` [m/s] (the common rule), for a tick
        of ``dt`` [s]."""
        gain = self.gain_at(dt)
        if self.space.kind == "pose":
            return self.space.commanded(self.error(state), gain, self.max_tip_speed)
        return commanded(self.error(state), gain, self.max_tip_speed)

    def _add_terms(self, tick: Tick, H: np.ndarray, c: np.ndarray) -> None:
        state = tick.state
        primary_terms(self.jacobian(state), self.axes, self.commanded_velocity(state, tick.dt), self.weight, H, c)


def end_effector_task(tasks) -> EndEffectorTask:
    """The (first) end-effector task of a task list: the one that tracks the target.

    Raises:
        ValueError: There is none.
    """
    for task in tasks:
        if isinstance(task, EndEffectorTask):
            return task
    raise ValueError("the task list needs an EndEffectorTask (the task that tracks the target)")
