"""The four built-in tasks' objective summed in one compiled kernel (numba, optional).

:func:`~fps_qp.methods.wln.total_objective` adds each task's ``H`` and ``c`` in turn: a
handful of numpy calls per task, each costing more than its arithmetic on these small
arrays. When the task list is made of the built-in tasks only (each at most once), the
task rows are the plane (0, 1) and numba is installed, :func:`fused_objective` computes
the same sums, term for term, in one call: Eq. (19)'s
``H = J^T W J + Jc^T Wc Jc + Jl^T Wl Jl + Ws``, ``c = J^T W xdot``. The tests hold it to
the per-task reference on random configurations (it agrees to rounding: BLAS may fuse
multiply-adds where the kernel does not).
"""

from __future__ import annotations

import numpy as np

from ..robot import _numba_jit
from .base import Objective, StepInput, Task
from .damping import DampingTask
from .joint_limits import JointLimitTask
from .obstacles import ObstacleTask
from .primary import EndEffectorTask

__all__ = ["COMPILED", "fused_objective"]

_jit = _numba_jit()
#: True when the fused kernel is available (numba installed and not disabled).
COMPILED = _jit is not None

_KINDS = (EndEffectorTask, ObstacleTask, JointLimitTask, DampingTask)

if COMPILED:
    from ..geometry import _rows_kernel  # the obstacle rows, compiled once for both callers

    @_jit
    def _objective_kernel(J, xdot, w_primary, jw, support, point, normal, link, clearance, w_obstacle, d0,
                          q, lower, upper, margin, w_limit, w_damping, use_obstacle, use_limit, H, c):
        m, n = J.shape
        # Primary: w J^T J and w J^T xdot.
        for a in range(n):
            acc = 0.0
            for r in range(m):
                acc += J[r, a] * xdot[r]
            c[a] = w_primary * acc
            for b in range(n):
                acc = 0.0
                for r in range(m):
                    acc += J[r, a] * J[r, b]
                H[a, b] = w_primary * acc
        # Obstacles: rows J_ci = -u^T J_sci of the pairs inside d0, weighted by the activation.
        if use_obstacle and d0 > 0:
            p_total = clearance.shape[0]
            count = 0
            for p in range(p_total):
                if clearance[p] < d0:
                    count += 1
            if count:
                index = np.empty(count, dtype=np.int64)
                w = np.empty(count)
                k = 0
                for p in range(p_total):
                    if clearance[p] < d0:
                        index[k] = p
                        ratio = min(max(clearance[p] / d0, 0.0), 1.0)
                        w[k] = w_obstacle * (0.5 * (1.0 + np.cos(np.pi * ratio)))
                        k += 1
                rows = np.empty((count, n))
                _rows_kernel(jw, point, normal, link, index, support, rows)   # Eq. (16)
                for a in range(n):
                    for b in range(n):
                        acc = 0.0
                        for k in range(count):
                            acc += rows[k, a] * (w[k] * rows[k, b])
                        H[a, b] += acc
        # Joint limits (Eq. 10): zero unless a joint is within the margin of a limit.
        if use_limit:
            for i in range(n):
                from_lower = min(max((q[i] - lower[i]) / margin, 0.0), 1.0)
                from_upper = min(max((upper[i] - q[i]) / margin, 0.0), 1.0)
                ramp = min(from_lower, from_upper)
                H[i, i] += 0.5 * w_limit * (1.0 + np.cos(np.pi * ramp))
        # Damping (Eq. 8).
        for i in range(n):
            H[i, i] += w_damping


_SLOTS: dict[tuple[type, ...], tuple[int, int, int, int] | bool] = {}


def _slots(kinds: tuple[type, ...]) -> tuple[int, int, int, int] | bool:
    """Index in the task list of each built-in kind (-1: absent), or False when the list
    holds another type or a kind twice."""
    if any(kind not in _KINDS for kind in kinds) or len(set(kinds)) != len(kinds):
        return False
    return tuple(kinds.index(kind) if kind in kinds else -1 for kind in _KINDS)


def fused_objective(tasks: list[Task], step: StepInput) -> Objective | None:
    """Eq. (19)'s ``H`` and ``c`` of built-in tasks in one kernel call, or None when the
    kernel does not apply (numba missing, another task type, non-planar task rows)."""
    if not COMPILED or tuple(step.task_rows) != (0, 1):
        return None
    kinds = tuple(map(type, tasks))
    slots = _SLOTS.get(kinds)
    if slots is None:
        slots = _SLOTS[kinds] = _slots(kinds)
    if slots is False:
        return None
    primary, obstacle, limit, damping = (tasks[i] if i >= 0 else None for i in slots)
    if primary is not None and primary.axes is not None:
        return None   # per-axis weights: the kernel takes one scalar weight
    state = step.state
    n = state.q.size
    J = np.ascontiguousarray(step.task_jacobian, dtype=float)
    pairs = step.pairs
    H = np.empty((n, n))
    c = np.empty(n)
    lower = limit.lower if limit is not None else state.q
    upper = limit.upper if limit is not None else state.q
    _objective_kernel(J, np.ascontiguousarray(step.xdot, dtype=float),
                      primary.weight if primary is not None else 0.0,
                      state.jacobian_world, state.support,
                      pairs.point, pairs.normal, np.ascontiguousarray(pairs.link, dtype=np.int64), pairs.clearance,
                      obstacle.weight if obstacle is not None else 0.0, float(step.influence_distance),
                      state.q, lower, upper, limit.margin if limit is not None else 1.0,
                      limit.weight if limit is not None else 0.0,
                      damping.weight if damping is not None else 0.0,
                      obstacle is not None and len(pairs) > 0, limit is not None, H, c)
    return Objective(H, c)
