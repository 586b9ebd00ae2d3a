"""The secondary objective ``z`` of the gradient-projection methods (Eq. 23, 28).

``z`` gathers the same three secondary tasks as Eq. (19), as potentials to descend:

- joint limits (Liegeois): ``k_l * sum(((q_i - q_mid,i) / (q_max,i - q_min,i))^2)``;
- obstacles: ``eta * sum((1/c - 1/d0)^2)`` over the pairs with clearance ``c < d0``;
- singularity: ``-k_s * sqrt(det(J J^T) + eps^2)``: minus the manipulability, regularised
  so that its gradient stays finite at the stretched start, where ``det(J J^T) = 0``.

With the default gains the singularity term is small: the manipulability of the paper's
335 mm arm is of order 1e-2 m^2, against joint-limit terms of order 0.1-1 and obstacle
terms near contact of order 0.1. Singularities are handled mainly by the damped
pseudo-inverse (Eq. 9). Raise ``gradient.singularity_gain`` (about ``1 / reach^2``) to
make the term count. Its gradient vanishes exactly at a singularity (``det(J J^T)`` is
quadratic in the distance from it), so it cannot lead the stretched arm off a target that
lies along it; the controller resolves that saddle for every method (:mod:`fps_qp.singular`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..robot import KinematicState, joint_midpoints
from ..tasks.base import Tick

__all__ = ["SecondaryPotential", "tip_jacobian_derivatives", "adjugate"]


def tip_jacobian_derivatives(state: KinematicState, rows: tuple[int, ...]) -> np.ndarray:
    """``dJ/dq_k`` of the tip's position Jacobian rows ``rows``, for a serial chain, shape (n, m, n).

    Column j of the linear Jacobian is ``omega_j x (p_tip - p_j)`` for a revolute joint
    (the axis ``a_j`` with ``omega_j = 0`` for a prismatic one). Joint k upstream of j
    rotates both factors rigidly, so ``dJ_j/dq_k = omega_k x J_j`` for ``k <= j``; a joint
    downstream only moves the tip, so ``dJ_j/dq_k = omega_j x J_k`` for ``k > j``.
    """
    jac = state.tip_jacobian                     # (3, n)
    omega = state.jacobian_world[3:]             # (3, n) angular columns
    n = jac.shape[1]
    lo, hi = _min_max_index(n)                   # (k, j) -> min(k, j), max(k, j)
    rows = tuple(rows)
    out = np.empty((n, len(rows), n))
    # The cross product written per component (np.cross's own formulas), only for the task rows.
    for r, row in enumerate(rows):
        a, b = _CROSS[row]
        np.subtract(omega[a][lo] * jac[b][hi], omega[b][lo] * jac[a][hi], out=out[:, r, :])
    return out                                   # (k, m, j)


# Component ``row`` of ``u x v`` is ``u[a] v[b] - u[b] v[a]``.
_CROSS = {0: (1, 2), 1: (2, 0), 2: (0, 1)}
_MIN_MAX: dict[int, tuple[np.ndarray, np.ndarray]] = {}


def _min_max_index(n: int) -> tuple[np.ndarray, np.ndarray]:
    cached = _MIN_MAX.get(n)
    if cached is None:
        idx = np.arange(n)
        cached = _MIN_MAX[n] = (np.minimum.outer(idx, idx), np.maximum.outer(idx, idx))
    return cached


def _position_jacobian(J: np.ndarray, rows: tuple[int, ...]) -> np.ndarray:
    """The position rows of the task Jacobian: the manipulability term measures them (for a
    pose task the rotation rows are left out)."""
    return J if J.shape[0] == len(rows) else J[:len(rows)]


def adjugate(A: np.ndarray) -> np.ndarray:
    """Adjugate of a small square matrix (exact for sizes 1-3, ``det * inv`` beyond)."""
    m = A.shape[0]
    if m == 1:
        return np.ones((1, 1))
    if m == 2:
        return np.array([[A[1, 1], -A[0, 1]], [-A[1, 0], A[0, 0]]])
    if m == 3:
        c0, c1, c2 = A[:, 0], A[:, 1], A[:, 2]
        return np.array([np.cross(c1, c2), np.cross(c2, c0), np.cross(c0, c1)])
    return np.linalg.det(A) * np.linalg.inv(A)


@dataclass(frozen=True)
class SecondaryPotential:
    """``z(q)`` and its gradient for GGPM and CLIK.

    Attributes:
        lower, upper: Joint limits [rad].
        joint_limit_gain: ``k_l`` [dimensionless].
        obstacle_gain: ``eta`` [m^2]: with clearance in metres the term is dimensionless.
        singularity_gain: ``k_s`` [1/m^2] for a planar task (manipulability has units m^m).
        singularity_eps: ``eps`` of the regularisation [m^m].
        influence: ``d0`` of the obstacle term [m], from the obstacle surface.
    """

    lower: np.ndarray
    upper: np.ndarray
    joint_limit_gain: float = 1.0
    obstacle_gain: float = 1e-5
    singularity_gain: float = 1.0
    singularity_eps: float = 1e-4
    influence: float = 0.02

    def __post_init__(self) -> None:
        bounded = np.isfinite(self.lower) & np.isfinite(self.upper)
        # Mid-range and span of each joint; a continuous joint (no limits) gets 0 and 1, and
        # its term is left out, so no inf - inf is ever formed.
        object.__setattr__(self, "_limited", bounded)
        object.__setattr__(self, "_mid", joint_midpoints(self.lower, self.upper))
        object.__setattr__(self, "_span", np.where(bounded, np.where(bounded, self.upper, 1.0)
                                                   - np.where(bounded, self.lower, 0.0), 1.0))

    def _active(self, tick: Tick):
        d0 = self.influence
        pairs = tick.pairs
        if d0 <= 0 or not len(pairs):
            return pairs.select(np.zeros(len(pairs), bool))
        return pairs.select(pairs.clearance < d0)

    def value(self, tick: Tick, J: np.ndarray, rows: tuple[int, ...]) -> float:
        """``z`` at the tick's configuration (``J``: the task Jacobian, ``rows``: its position rows)."""
        q = tick.state.q
        z = self.joint_limit_gain * float(np.sum((((q - self._mid) / self._span)[self._limited]) ** 2))
        active = self._active(tick)
        if len(active):
            c = np.maximum(active.clearance, 1e-6)
            z += self.obstacle_gain * float(np.sum((1 / c - 1 / self.influence) ** 2))
        J = _position_jacobian(J, rows)
        z -= self.singularity_gain * float(np.sqrt(max(np.linalg.det(J @ J.T), 0.0) + self.singularity_eps**2))
        return z

    def gradient(self, tick: Tick, J: np.ndarray, rows: tuple[int, ...]) -> np.ndarray:
        """``grad z`` with respect to q, shape (n,)."""
        q = tick.state.q
        grad = 2 * self.joint_limit_gain * (q - self._mid) / self._span**2
        if not self._limited.all():
            grad[~self._limited] = 0.0   # a continuous joint has no limit to keep away from
        active = self._active(tick)
        if len(active):
            c = np.maximum(active.clearance, 1e-6)   # a pair in contact has no finite potential (the run has failed)
            # dc/dq = u^T J_sc = -J_c, so d/dq eta (1/c - 1/d0)^2 = 2 eta (1/c - 1/d0) / c^2 * J_c.
            coef = 2 * self.obstacle_gain * (1 / c - 1 / self.influence) / c**2
            grad += coef @ active.rows(tick.state)
        if self.singularity_gain:
            J = _position_jacobian(J, rows)
            A = J @ J.T
            dJ = tip_jacobian_derivatives(tick.state, rows)    # (n, m, n)
            # d det(A) / dq_k = tr(adj(A) dA_k), dA_k = dJ_k J^T + J dJ_k^T.
            dA = np.einsum("kmn,pn->kmp", dJ, J)
            ddet = 2 * np.einsum("pm,kmp->k", adjugate(A), dA)
            manip = np.sqrt(max(np.linalg.det(A), 0.0) + self.singularity_eps**2)
            grad -= self.singularity_gain * ddet / (2 * manip)
        return grad
