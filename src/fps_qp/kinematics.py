"""The kinematic state of any serial chain read from Pinocchio in bulk, in one kernel.

:meth:`fps_qp.robot.Robot.state` runs Pinocchio's pass (``computeJointJacobians``,
``updateFramePlacement``) and hands this module's kernel numpy *views* of Pinocchio's own
arrays: the world Jacobian ``data.J``, the tip frame's placement, and the translations of
every joint placement ``data.oMi`` as one (n, 3) array (the placements lie at a fixed stride
in one ``std::vector``, :func:`joint_translations`). The kernel copies them out and adds the
tip Jacobian; no Python loop over joints, no per-joint object. A chain of revolute joints
about one fixed axis (every planar arm) reads its joint origins off the Jacobian instead.

Kept apart from :mod:`fps_qp.robot` so that importing the robot module (the config schema
and the result reader do) neither imports numba nor compiles anything.
"""

from __future__ import annotations

import numpy as np

from .compiled import jit

__all__ = ["integrated", "joint_translations", "pinocchio_views", "state_kernel"]


@jit
def integrated(q, qdot, dt):  # pragma: no cover - compiled
    """``q + qdot dt``, a new array: :meth:`~fps_qp.robot.Robot.integrate` (interpreted, it is
    numpy's expression) and the controller's compiled tick (:mod:`fps_qp.fast_tick`)."""
    return q + qdot * dt


@jit
def state_kernel(J, tip_in, rotation_in, joints, skew, offset, parallel,
                 jw, tip, rotation, points, tip_jac):  # pragma: no cover - compiled
    """Copy Pinocchio's arrays out and add the tip Jacobian (Eq. 17).

    ``tip_jac = J[:3] + J[3:] x tip`` (the sums of :func:`~fps_qp.robot.shifted_jacobian`,
    in its order) and ``points = (joint origins, tip)``: Pinocchio's placements, or for a
    parallel-axis chain (``parallel``) ``skew(axis) v_k + offset[k]`` (``p = omega x v +
    omega (omega . p)``, see :meth:`Robot._detect_parallel_axes`).

    Args:
        J: World-frame joint Jacobian, shape (6, n) (a view of ``data.J``).
        tip_in, rotation_in: The tip frame's translation [m] and rotation (views).
        joints: Joint origins [m], shape (n, 3) (read unless ``parallel``).
        skew: ``skew(axis)``, shape (3, 3) (read only when ``parallel``).
        offset: ``axis (axis . p_k)`` of each joint origin [m], shape (n, 3) (likewise).
        parallel: Whether the origins come from the Jacobian.
        jw: Out: ``J``, shape (6, n).
        tip, rotation: Out, shapes (3,) and (3, 3).
        points: Out [m], shape (n+1, 3).
        tip_jac: Out, shape (3, n).
    """
    n = J.shape[1]
    for r in range(3):
        tip[r] = tip_in[r]
        for c in range(3):
            rotation[r, c] = rotation_in[r, c]
    for k in range(n):
        for r in range(6):
            jw[r, k] = J[r, k]
        vx, vy, vz = jw[0, k], jw[1, k], jw[2, k]
        if parallel:
            for r in range(3):
                points[k, r] = (skew[r, 0] * vx + skew[r, 1] * vy + skew[r, 2] * vz) + offset[k, r]
        else:
            for r in range(3):
                points[k, r] = joints[k, r]
        wx, wy, wz = jw[3, k], jw[4, k], jw[5, k]
        tip_jac[0, k] = vx + wy * tip[2] - wz * tip[1]
        tip_jac[1, k] = vy + wz * tip[0] - wx * tip[2]
        tip_jac[2, k] = vz + wx * tip[1] - wy * tip[0]
    points[n, 0] = tip[0]
    points[n, 1] = tip[1]
    points[n, 2] = tip[2]


def joint_translations(data, njoints: int) -> np.ndarray | None:
    """One read-only (n, 3) view of the translations of ``data.oMi[1:]``, or None.

    eigenpy hands out each placement's translation as a view into the ``std::vector`` of
    placements; when those views lie at one fixed stride (they do: one SE3 apart) a single
    strided view covers them all. None when they do not (another layout), and the caller
    reads the placements one by one. The caller checks the view against those reads.
    """
    views = [data.oMi[j].translation for j in range(1, njoints)]
    if not views or any(v.shape != (3,) or v.strides != (8,) or v.dtype != np.float64 for v in views):
        return None
    addresses = np.array([v.__array_interface__["data"][0] for v in views], dtype=np.int64)
    steps = np.diff(addresses)
    if steps.size and not (steps[0] > 0 and np.all(steps == steps[0])):
        return None
    stride = int(steps[0]) if steps.size else 24
    return np.lib.stride_tricks.as_strided(views[0], shape=(len(views), 3), strides=(stride, 8), writeable=False)


def pinocchio_views(robot) -> tuple | None:
    """Live views of ``data.J``, the tip frame's translation and rotation, and the joint
    translations (:func:`joint_translations`, or None) of a :class:`~fps_qp.robot.Robot`,
    checked to follow Pinocchio's pass on random configurations before they are trusted;
    None when they do not (another eigenpy: :meth:`Robot.state` then reads as
    :meth:`Robot.state_reference` does)."""
    data, n = robot.data, robot.n
    views = (np.asarray(data.J).reshape(6, n), data.oMf[robot.frame_id].translation,
             data.oMf[robot.frame_id].rotation, joint_translations(data, robot.model.njoints))
    rng = np.random.default_rng(2024)
    lo = np.where(np.isfinite(robot.lower), robot.lower, -np.pi)
    hi = np.where(np.isfinite(robot.upper), robot.upper, np.pi)
    for _ in range(2):
        ref = robot.state_reference(rng.uniform(lo, hi))
        if views[3] is not None and not np.array_equal(views[3], ref.joint_points[:-1]):
            views = views[:3] + (None,)
        if not all(np.array_equal(v, f) for v, f in zip(views[:3], (ref.jacobian_world, ref.tip, ref.tip_rotation))):
            return None
    return views
