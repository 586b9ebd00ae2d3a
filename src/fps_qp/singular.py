"""Leaving a singular configuration whose task error the Jacobian cannot see.

From the stretched arm, a target on the arm's own line, closer to the base, lies in the
singular subspace of the task Jacobian: every column of ``J`` is perpendicular to the arm,
so ``J^T A e = 0`` and no first-order method moves the tip: the damped closed form and the
QP of Eq. 19 minimise a quadratic whose linear term is ``J^T W xdot = 0`` (``qdot = 0``),
and GGPM's and CLIK's primary term is ``J^+ xdot = 0``. The arm is not stuck for a lack of damping: the
configuration is a *stationary point* of the task error ``f(q) = 1/2 e^T A e`` (its gradient
is ``-J^T A e``), and for a target inside the reach a saddle, since bending the arm shortens
it. No potential leads out either: the manipulability ``sqrt(det(J J^T))`` has a zero
gradient there (``det`` is quadratic in the distance from the singularity), and a
near-singular start converges onto the same saddle as the arm turns to face the target.

The resolution is the textbook one for a saddle (Newton and trust-region methods use it):
step along the direction of most negative curvature of ``f``. Its Hessian is

    Hess f = J^T A J - d(J^T A e)/dq   (e held fixed),

the Gauss-Newton part plus the error-weighted second derivatives of the task map, which
first-order IK leaves out. The second term is taken by central differences of the task's
own Jacobian (so a pose task's ``Jlog3`` rows are included). Its eigenvector ``v`` of the
most negative eigenvalue ``lambda`` is deterministic, unlike a random nudge, and exists
whenever the saddle can be left at second order; at a true minimum (a target beyond the
reach, straight ahead) there is none and nothing is added.

The step ``a v`` [rad] is sized so that the second-order model's decrease,
``1/2 |lambda| a^2``, is what the common rule ``xdot = K e`` asks of one tick,
``|e|_A |xdot|_A dt``, and is capped at :data:`MAX_ESCAPE_STEP`. It is added to the
method's ``qdot`` as the velocity ``a v / dt``, scaled down to keep the hard limits' box and
rows (a QP method's limits) and signed toward the side that does not collide, then the one
with more clearance, then the smaller error.

Detection is by a dimensionless test that costs two matrix-vector products: the error is
singular when ``|J^T A e| <= SINGULAR_COSINE |A^(1/2) J|_F |A^(1/2) e|``, i.e. no unit joint
velocity reduces ``f`` by more than a thousandth of what a well-conditioned Jacobian would.
A run that never gets there (every case study) is not touched: nothing changes bit for bit.
A waypoint within tolerance is never escaped from.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from .compiled import jit
from .limits.base import gather_constraints

if TYPE_CHECKING:
    from .controller import Controller
    from .tasks.base import Tick

__all__ = ["MAX_ESCAPE_STEP", "SINGULAR_COSINE", "SingularEscape", "error_hessian", "is_singular", "singular_cosine"]

#: The weighted error counts as singular at or below this ratio (see the module's text).
SINGULAR_COSINE = 1e-3
#: Largest escape step in one tick [rad]: keeps the second-order model meaningful.
MAX_ESCAPE_STEP = 0.1
#: Step of the central differences of the task Jacobian [rad].
DIFFERENCE_STEP = 1e-6


@jit
def singular_cosine(J, axes, error):  # pragma: no cover - compiled
    """``|J^T A e| / (|A^(1/2) J|_F |A^(1/2) e|)`` with ``A = diag(axes)``, in [0, 1]; 1 for a
    zero error or Jacobian (nothing to resolve)."""
    m, n = J.shape
    gradient = 0.0     # |J^T A e|^2
    frobenius = 0.0    # |A^(1/2) J|_F^2
    for a in range(n):
        acc = 0.0
        for r in range(m):
            acc += (axes[r] * J[r, a]) * error[r]
            frobenius += axes[r] * J[r, a] * J[r, a]
        gradient += acc * acc
    norm = 0.0         # |A^(1/2) e|^2
    for r in range(m):
        norm += axes[r] * error[r] * error[r]
    scale = math.sqrt(frobenius * norm)
    return math.sqrt(gradient) / scale if scale > 0 else 1.0


@jit
def is_singular(J, axes, error):  # pragma: no cover - compiled
    """Whether the weighted error is singular: :func:`singular_cosine` not above
    :data:`SINGULAR_COSINE` (a NaN cosine, from squares that overflow, counts as singular).
    The one test of the escape and of the compiled tick (:mod:`fps_qp.fast_tick`)."""
    return not singular_cosine(J, axes, error) > SINGULAR_COSINE


def error_hessian(controller: "Controller", q: np.ndarray) -> np.ndarray:
    """``Hess f`` of ``f = 1/2 e^T A e`` at ``q`` for the controller's target, shape (n, n).

    ``J^T A J - d(J^T A e)/dq`` with ``e = e(q)`` held; the derivative by central
    differences of the task Jacobian over :data:`DIFFERENCE_STEP`, symmetrised.
    """
    task, robot = controller.target_task, controller.robot
    state = robot.state(q)
    J = task.jacobian(state)
    weighted = task.axes * task.error(state)
    n = q.size
    curvature = np.empty((n, n))
    for k in range(n):
        dq = np.zeros(n)
        dq[k] = DIFFERENCE_STEP
        plus = task.jacobian(robot.state(q + dq)).T @ weighted
        minus = task.jacobian(robot.state(q - dq)).T @ weighted
        curvature[k] = (plus - minus) / (2 * DIFFERENCE_STEP)
    return J.T @ (task.axes[:, None] * J) - 0.5 * (curvature + curvature.T)


def _feasible_fraction(constraints, qdot: np.ndarray, push: np.ndarray) -> float:
    """Largest ``t`` in [0, 1] with ``qdot + t push`` inside the box and the rows."""
    t = 1.0
    blocks = []
    if constraints.lb is not None:
        blocks += [(push, constraints.ub - qdot), (-push, qdot - constraints.lb)]
    if constraints.G is not None:
        blocks.append((constraints.G @ push, constraints.h - constraints.G @ qdot))
    for rate, slack in blocks:
        moving = rate > 0
        if moving.any():
            t = min(t, float(np.min(np.maximum(slack[moving], 0.0) / rate[moving])))
    return t


class SingularEscape:
    """The controller's resolution of a task error in the singular subspace (module text).

    Attributes:
        escapes: Ticks on which an escape step was added since the last :meth:`reset`.
    """

    def __init__(self) -> None:
        self.escapes = 0

    def reset(self) -> None:
        self.escapes = 0

    @staticmethod
    def warm_up(controller: "Controller", tick: "Tick") -> None:
        """Compile or load the check every tick runs (no escape, no state change)."""
        task = controller.target_task
        is_singular(np.ascontiguousarray(task.jacobian(tick.state)), task.axes, task.error(tick.state))

    def resolve(self, controller: "Controller", tick: "Tick", qdot: np.ndarray, error: np.ndarray) -> np.ndarray:
        """``qdot``, or ``qdot`` plus an escape velocity when the error is singular."""
        task = controller.target_task
        state = tick.state
        if not is_singular(np.ascontiguousarray(task.jacobian(state)), task.axes, error):
            return qdot
        eigenvalues, vectors = np.linalg.eigh(error_hessian(controller, state.q))
        curvature = float(eigenvalues[0])
        if not curvature < 0:
            return qdot                    # a minimum, not a saddle: nothing leads out
        direction = vectors[:, 0]
        direction = direction if direction[np.argmax(np.abs(direction))] > 0 else -direction
        xdot = task.commanded_velocity(state, tick.dt)
        decrease = math.sqrt(float(error.dot(task.axes * error)) * float(xdot.dot(task.axes * xdot))) * tick.dt
        step = min(math.sqrt(2 * decrease / -curvature), MAX_ESCAPE_STEP)
        chosen = self._signed(controller, tick, qdot, direction * (step / tick.dt))
        if chosen is not None:
            self.escapes += 1
            return chosen
        return qdot

    @staticmethod
    def _signed(controller: "Controller", tick: "Tick", qdot: np.ndarray, push: np.ndarray) -> np.ndarray | None:
        """``qdot + t (+-push)`` on the better side (no fault, feasible, along ``qdot``,
        clearance, error), or None when neither side gets closer to the target than ``q`` is
        (the step is accepted only on an actual decrease, as a trust region accepts a step).

        Near (not at) the saddle the method's own ``qdot`` already leans to one side, the
        branch the arm would take without the escape; the escape keeps it. Against it, a
        low-weight WLN control of Tables 1-4 (5 links, K = 1, W x 0.05) was pushed onto the
        other elbow branch at iteration 622 and folded into itself 34,000 iterations later."""
        constraints = None
        if controller.limits:   # the solve's own constraints of this tick; gathered again only if it kept none
            constraints = controller.method.last_constraints or gather_constraints(controller.limits, tick)
        now = controller.distance(tick.state.q)
        best, best_key = None, None
        for sign in (1.0, -1.0):
            t = 1.0 if constraints is None else _feasible_fraction(constraints, qdot, sign * push)
            if t <= 0:
                continue
            candidate = qdot + (sign * t) * push
            q_next = controller.robot.integrate(tick.state.q, candidate, tick.dt)
            distance = controller.distance(q_next)
            if not distance < now:
                continue
            clearance = controller.evaluate(q_next).min_clearance_m
            along = float(sign * push.dot(qdot)) > 1e-6 * float(push.dot(push))   # qdot above rounding noise
            key = (controller.fault_at(q_next) is None, t, along, -math.inf if clearance is None else clearance,
                   -distance)
            if best_key is None or key > best_key:
                best, best_key = candidate, key
        return best
