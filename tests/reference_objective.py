"""Eq. (19)'s terms written out in numpy: the independent reference the task kernels are held to."""

from __future__ import annotations

import numpy as np

from fps_qp.tasks import DampingTask, EndEffectorTask, JointLimitTask, ObstacleTask, Tick

from .reference import rows_reference


def term_reference(task, tick: Tick) -> tuple[np.ndarray, np.ndarray]:
    """``(H, c)`` of one built-in task, written from the paper's equations."""
    n = tick.n
    q = tick.state.q
    if isinstance(task, EndEffectorTask):
        J = task.jacobian(tick.state)
        W = task.weight * np.diag(task.axes)
        return J.T @ W @ J, J.T @ W @ task.commanded_velocity(tick.state, tick.dt)
    if isinstance(task, ObstacleTask):
        active = np.flatnonzero(tick.pairs.clearance < task.influence)
        if not active.size or task.influence <= 0:
            return np.zeros((n, n)), np.zeros(n)
        Jc = rows_reference(tick.pairs, tick.state, active)
        ratio = np.clip(tick.pairs.clearance[active] / task.influence, 0.0, 1.0)
        Wc = np.diag(task.weight * 0.5 * (1.0 + np.cos(np.pi * ratio)))
        return Jc.T @ Wc @ Jc, np.zeros(n)
    if isinstance(task, JointLimitTask):
        ramp = np.minimum(np.clip((q - task.lower) / task.margin, 0, 1), np.clip((task.upper - q) / task.margin, 0, 1))
        return np.diag(0.5 * task.weight * (1.0 + np.cos(np.pi * ramp))), np.zeros(n)
    if isinstance(task, DampingTask):
        return task.weight * np.eye(n), np.zeros(n)
    return task.compute_qp_objective(tick)


def objective_reference(tasks, tick: Tick) -> tuple[np.ndarray, np.ndarray]:
    """Sum of :func:`term_reference` over the tasks."""
    n = tick.n
    H, c = np.zeros((n, n)), np.zeros(n)
    for task in tasks:
        H_t, c_t = term_reference(task, tick)
        H += H_t
        c += c_t
    return H, c
