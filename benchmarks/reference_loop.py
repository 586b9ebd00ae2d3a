"""The 20-line reference loop of issue 12: the floor a Python IK step can reach.

Pinocchio forward kinematics and the tip's position Jacobian, ``H = J^T W J + lambda I``,
the joint box, ``daqp.solve``, integrate: no obstacles, no checks, no other task. The peer
benchmark (``benchmarks/peers.py``) times it step for step beside fps-qp on the same path
with the same gain, tolerance and ``dt``. Not part of fps-qp; nothing imports it but the
benchmarks.
"""

from __future__ import annotations

import daqp
import numpy as np
import pinocchio as pin


class ReferenceLoop:
    """Tip position IK of one Pinocchio model: ``qdot = argmin |J qdot - v|_W^2 + lambda |qdot|^2``
    within the joint box, ``v = K (x_d - x)`` clipped to ``max_tip_speed``.

    Args:
        model: Pinocchio model of the arm (its ``q`` is Pinocchio's, ``nq`` values).
        frame: Name of the tip frame.
        rows: Task rows of the position (2 for a planar arm, 3 in 3-D).
        gain: K [1/s]; weight: W [1/m^2]; damping: lambda; dt [s]; max_tip_speed [m/s].
    """

    def __init__(self, model: pin.Model, frame: str, rows: int = 3, gain: float = 10.0, weight: float = 1e5,
                 damping: float = 50.0, dt: float = 0.01, max_tip_speed: float = 0.5) -> None:
        self.model, self.data, self.fid, self.rows = model, model.createData(), model.getFrameId(frame), rows
        self.gain, self.weight, self.damping, self.dt, self.vmax = gain, weight, damping, dt, max_tip_speed
        self.lower, self.upper = model.lowerPositionLimit, model.upperPositionLimit
        self.eye = np.eye(model.nv)
        self.A = np.zeros((0, model.nv))       # no general rows: daqp reads the nv bounds as a box
        self.sense = np.zeros(model.nv, dtype=np.int32)

    def step(self, q: np.ndarray, target: np.ndarray, tolerance: float = 0.0) -> tuple[np.ndarray, float]:
        """``(q_next, error)``: one tick from ``q`` towards ``target``; the error [m] is at ``q``
        (within ``tolerance`` nothing is solved and ``q_next`` is ``q``)."""
        model, data, r = self.model, self.data, self.rows
        pin.computeJointJacobians(model, data, q)                      # forward kinematics too
        x = pin.updateFramePlacement(model, data, self.fid).translation[:r]
        J = pin.getFrameJacobian(model, data, self.fid, pin.LOCAL_WORLD_ALIGNED)[:r]
        e = target - x
        error = float(np.sqrt(e @ e))
        if error <= tolerance:
            return q, error
        v = self.gain * e
        speed = float(np.sqrt(v @ v))
        if speed > self.vmax:
            v *= self.vmax / speed
        H = self.weight * (J.T @ J) + self.damping * self.eye
        f = -self.weight * (J.T @ v)
        upper = (self.upper - q) / self.dt
        lower = (self.lower - q) / self.dt
        qdot = daqp.solve(H, f, self.A, upper, lower, self.sense)[0]
        return pin.integrate(model, q, qdot * self.dt), error

    def follow(self, q0: np.ndarray, path: np.ndarray, tolerance: float = 0.005,
               max_iterations: int = 200_000) -> tuple[np.ndarray, int, int]:
        """Follow the waypoints of ``path`` as fps-qp's loop does; ``(q, iterations, reached)``."""
        q, iterations, reached = np.array(q0, dtype=float), 0, 0
        for waypoint in path:
            while iterations < max_iterations:
                q_next, error = self.step(q, waypoint[:self.rows], tolerance)
                if error <= tolerance:
                    break
                q, iterations = q_next, iterations + 1
            else:
                break
            reached += 1
        return q, iterations, reached
