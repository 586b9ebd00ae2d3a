"""GGPM (Eq. 23) and CLIK (Eq. 28): damped pseudo-inverse plus null-space descent of z.

The primary term uses the damped pseudo-inverse (Eq. 9), which stays bounded at the
singular stretched start. The secondary term must not use it: ``I - J^+ J`` built from a
damped ``J^+`` is not a projector (``J (I - J^+ J) = rho^2 (J J^T + rho^2 I)^{-1} J != 0``),
so its "null-space" motion moves the tip: on the paper's 5-link scene at K = 1, d0 = 20 mm,
by a median quarter of the primary tip velocity, at times more than all of it. The
null-space term takes the exact orthogonal projector onto the null space of ``J`` from its
SVD instead: the damping bounds the primary step, the projection stays exact (as in
Chiaverini's singularity-robust task priority, 1997). ``N = I - V_r V_r^T``, ``V_r`` the
right singular vectors of the singular values above numpy's rank threshold
``sigma_max max(m, n) eps``. ``N`` is a projector at every configuration (``J N = 0`` to
rounding, ``N^2 = N``), singular ones included, where a direction ``J`` cannot move joins
the null space.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from ..errors import ConfigError
from ..limits.base import Limit
from ..tasks.base import Task, Tick
from ..tasks.primary import EndEffectorTask, end_effector_task
from .base import Method
from .potential import SecondaryPotential
from .registry import register_method
from .solvers import CLOSED_FORM

__all__ = ["GradientProjection", "ClosedLoopInverseKinematics", "damped_pseudo_inverse", "null_space_projection"]


def damped_pseudo_inverse(J: np.ndarray, damping: float) -> np.ndarray:
    """``J^+ = J^T (J J^T + rho^2 I)^{-1}`` (Eq. 9) [rad/m for a position task]."""
    m = J.shape[0]
    return np.linalg.solve(J @ J.T + damping**2 * np.eye(m), J).T


def null_space_projection(J: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``N v`` with ``N = I - V_r V_r^T`` the orthogonal projector onto the null space of ``J``.

    ``V_r``: the right singular vectors of ``J`` whose singular values exceed
    ``sigma_max max(m, n) eps`` (numpy's ``matrix_rank`` threshold); the others span
    directions ``J`` maps to rounding, which belong to the null space.
    """
    _, sigma, vt = np.linalg.svd(J, full_matrices=False)
    if sigma.size == 0:
        return v.copy()
    rows = vt[sigma > sigma[0] * max(J.shape) * np.finfo(float).eps]
    return v - rows.T @ (rows @ v)


@register_method
class GradientProjection(Method):
    """GGPM, Eq. (23): ``qdot = J^+ v - alpha N grad z`` with ``v = xdot``, the common
    commanded velocity, ``J^+`` the damped pseudo-inverse and ``N`` the exact projector onto
    the null space of ``J`` (:func:`null_space_projection`; the module's text says why not
    ``I - J^+ J`` with the damped ``J^+``).

    (The paper writes ``(J^+ J - I)`` with ``+alpha``: the projector with the opposite
    sign; both descend ``z``.) The method reads only the end-effector task; the secondary
    objectives are the potential ``z``.

    Args:
        potential: The secondary objective z.
        alpha: Step along ``-grad z`` [rad^2/s per unit of z].
        damping: ``rho`` of the pseudo-inverse [m].
    """

    name = "ggpm"
    reads_feedforward = False      # v is the common rule; CLIK's adds the feed-forward
    closed_form_only = True
    config_sections = ("gradient",)

    def __init__(self, potential: SecondaryPotential, alpha: float, damping: float) -> None:
        self.potential = potential
        self.alpha = float(alpha)
        self.damping = float(damping)

    @classmethod
    def from_config(cls, config, robot, tasks: list[Task]) -> "GradientProjection":
        c, w, g = config.controller, config.weights, config.gradient
        if c.solver != CLOSED_FORM:
            raise ConfigError("controller.solver", f"{c.method} is a closed-form method; use solver {CLOSED_FORM!r}",
                              config.source or None)
        damping = g.damping if g.damping is not None else math.sqrt(w.damping / w.primary) if w.primary > 0 else 0.0
        potential = SecondaryPotential(robot.lower, robot.upper, g.joint_limit_gain, g.obstacle_gain,
                                       g.singularity_gain, influence=config.scene.obstacle_influence)
        return cls._from_settings(potential, g.alpha, damping, config)

    @classmethod
    def _from_settings(cls, potential, alpha, damping, config) -> "GradientProjection":
        return cls(potential, alpha, damping)

    def primary_velocity(self, task: EndEffectorTask, tick: Tick) -> np.ndarray:
        """``v`` of the primary term: the common commanded velocity."""
        return task.commanded_velocity(tick.state, tick.dt)

    def step(self, tick: Tick, tasks: Sequence[Task], limits: Sequence[Limit]) -> np.ndarray:
        task = end_effector_task(tasks)
        J = task.jacobian(tick.state)
        J_pinv = damped_pseudo_inverse(J, self.damping)
        primary = J_pinv @ self.primary_velocity(task, tick)
        grad = self.potential.gradient(tick, J, task.space.rows)
        return primary - self.alpha * null_space_projection(J, grad)


@register_method
class ClosedLoopInverseKinematics(GradientProjection):
    """CLIK, Eq. (28): GGPM with ``v = xdot_d + K_P e``, the path's feed-forward velocity
    plus proportional feedback, clipped to the tip-speed limit.

    Args:
        potential, alpha, damping: As :class:`GradientProjection`.
        kp: ``K_P`` [1/s].
        max_tip_speed: Clip of the commanded linear velocity [m/s].

    With ``gradient.kp`` equal to the common rule's ``K`` (``controller.gain``, or 0.5/dt when
    it is unset) and ``controller.path_speed: 0`` (no
    feed-forward), ``v`` is the common commanded velocity and CLIK steps exactly as GGPM:
    how the paper's reproduction compares the four methods on one step rule.
    """

    name = "clik"
    reads_feedforward = True

    def __init__(self, potential: SecondaryPotential, alpha: float, damping: float, kp: float = 10.0,
                 max_tip_speed: float = np.inf) -> None:
        super().__init__(potential, alpha, damping)
        self.kp = float(kp)
        self.max_tip_speed = float(max_tip_speed)

    @classmethod
    def _from_settings(cls, potential, alpha, damping, config) -> "ClosedLoopInverseKinematics":
        return cls(potential, alpha, damping, config.gradient.kp, config.controller.max_tip_speed)

    def primary_velocity(self, task: EndEffectorTask, tick: Tick) -> np.ndarray:
        """``v = xdot_d + K_P e``, clipped as the common rule clips (its linear part to
        ``max_tip_speed`` [m/s]; a pose's angular part to the task space's
        ``max_angular_speed`` [rad/s], separately): one norm over m/s and rad/s would let a
        turn slow the tip."""
        v = task.feedforward + self.kp * task.error(tick.state)
        return task.space.commanded(v, 1.0, self.max_tip_speed)
