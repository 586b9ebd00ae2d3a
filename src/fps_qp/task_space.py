"""What the end-effector task controls: the plane, the 3-D position, or the full pose.

* ``planar``: x and y of the tip (the paper's task, Sec. 3.1);
* ``position``: x, y and z of the tip;
* ``pose``: the position and the orientation of the end-effector frame.

One :class:`TaskSpace` gives the loop everything that depends on that choice: the value
stored per iteration, the error to a waypoint, the task Jacobian, the distance that says a
waypoint is reached, and the column names of the result files.

The pose error is ``(p_d - p, log3(E))`` with ``E = R_d R^T``: the translation and the
rotation vector that turns the current orientation into the goal's, both in the world
frame. Unlike the screw error ``log6(T^-1 T_d)``, this splits translation from rotation, so
the per-axis weights (in 1/m^2 for x, y, z and 1/rad^2 for the rotation) mean what they say
and the tip moves on the planned path while it turns. A pose path row is
``(x, y, z, qx, qy, qz, qw)``.

The task Jacobian is minus the exact derivative of that error, ``de/dt = -J qdot``. Its
position rows are the frame origin's linear Jacobian. The frame turns at ``omega = J_omega
qdot`` (world axes), so ``R' = [omega]x R`` and ``E' = -E [omega]x``: ``E`` moves by the
right increment ``exp(-omega dt)``, and the rotation rows are ``Jlog3(E) J_omega`` with
``Jlog3`` the right Jacobian of ``log3`` (``pinocchio.Jlog3``: ``d log3(E exp(w)) / dw`` at
0). ``Jlog3 = I`` only at ``E = I``; at 1 rad ``J_omega`` alone is off by about half the
angular velocity perpendicular to the error axis.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .robot import KinematicState

__all__ = ["TASKS", "TaskSpace", "quaternion_of", "rotation_of", "slerp_path"]

TASKS = ("planar", "position", "pose")
"""Valid values of ``controller.task`` (besides ``auto``)."""


def quaternion_of(rotation: np.ndarray) -> np.ndarray:
    """``(x, y, z, w)`` of a rotation matrix, with ``w >= 0``."""
    import pinocchio as pin

    quat = pin.Quaternion(np.asarray(rotation, dtype=float)).coeffs().copy()
    return -quat if quat[3] < 0 else quat


def rotation_of(quaternion: np.ndarray) -> np.ndarray:
    """Rotation matrix of a unit quaternion ``(x, y, z, w)``."""
    x, y, z, w = np.asarray(quaternion, dtype=float) / np.linalg.norm(quaternion)
    import pinocchio as pin

    return pin.Quaternion(w, x, y, z).toRotationMatrix()


def slerp_path(positions: np.ndarray, start: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """Pose waypoints: ``positions`` with the orientation turned from ``start`` to ``goal``
    (quaternions ``(x, y, z, w)``) in proportion to the arc length travelled, shape (r, 7)."""
    positions = np.asarray(positions, dtype=float)
    steps = np.linalg.norm(np.diff(positions, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(steps)])
    fraction = arc / arc[-1] if arc[-1] > 0 else np.linspace(0.0, 1.0, len(positions))
    import pinocchio as pin

    q0 = pin.Quaternion(start[3], *start[:3]).normalized()
    q1 = pin.Quaternion(goal[3], *goal[:3]).normalized()
    out = np.empty((len(positions), 7))
    out[:, :3] = positions
    for i, f in enumerate(fraction):
        out[i, 3:] = q0.slerp(float(f), q1).coeffs()
    out[-1, 3:] = goal / np.linalg.norm(goal)
    return out


@dataclass(frozen=True)
class TaskSpace:
    """The task the end-effector follows.

    Attributes:
        kind: ``planar``, ``position`` or ``pose``.
        orientation_tolerance: Pose only: a waypoint is reached when the rotation error is
            within this angle [rad] (and the position within the loop's tolerance).
        max_angular_speed: Pose only: clip of the commanded angular velocity [rad/s].
    """

    kind: str = "planar"
    orientation_tolerance: float = math.radians(2.0)
    max_angular_speed: float = 1.0

    def __post_init__(self) -> None:
        if self.kind not in TASKS:
            raise ValueError(f"task must be one of {', '.join(TASKS)}, got {self.kind!r}")

    @property
    def rows(self) -> tuple[int, ...]:
        """The Cartesian rows of the tip position the task controls (and obstacle normals use)."""
        return (0, 1) if self.kind == "planar" else (0, 1, 2)

    @property
    def dim(self) -> int:
        """Rows of the task Jacobian: 2, 3 or 6."""
        return {"planar": 2, "position": 3, "pose": 6}[self.kind]

    @property
    def width(self) -> int:
        """Values stored per iteration (and per path row): 2, 3 or 7 (position + quaternion)."""
        return {"planar": 2, "position": 3, "pose": 7}[self.kind]

    @property
    def columns(self) -> list[str]:
        """Names of the stored values in ``trajectory.csv``."""
        names = ["ee_x", "ee_y", "ee_z", "ee_qx", "ee_qy", "ee_qz", "ee_qw"]
        return names[:self.width]

    @property
    def path_columns(self) -> list[str]:
        """Names of the columns of ``path.csv``."""
        return [c[3:] for c in self.columns]

    def measure(self, state: KinematicState) -> np.ndarray:
        """What is stored per iteration: the tip position (and orientation), a new array."""
        if self.kind != "pose":
            return self.measure_tip(state.tip)
        return np.concatenate([state.tip, quaternion_of(state.tip_rotation)])

    def measure_tip(self, tip: np.ndarray) -> np.ndarray:
        """:meth:`measure` of a planar or position task from the tip position [m] alone."""
        return tip[:2].copy() if self.kind == "planar" else tip.copy()

    def jacobian(self, state: KinematicState, error: np.ndarray | None = None) -> np.ndarray:
        """The task Jacobian ``-de/dq`` at ``error`` (the output of :meth:`error`), shape (dim, n).

        For a pose the rotation rows are ``Jlog3(exp3(error[3:])) J_omega``; without an
        error they are the frame's ``J_omega`` (the derivative at a zero rotation error).
        The planar and position rows do not depend on the error.
        """
        if self.kind == "planar":
            return state.tip_jacobian[:2]
        if self.kind == "position":
            return state.tip_jacobian
        # Every joint of the chain moves the end-effector: its angular velocity is the sum
        # of the joints' world angular columns.
        angular = state.jacobian_world[3:]
        if error is not None:
            import pinocchio as pin

            angular = pin.Jlog3(pin.exp3(error[3:])) @ angular
        return np.vstack([state.tip_jacobian, angular])

    def default_axes(self, tolerance: float) -> np.ndarray:
        """The per-row factors of ``W`` when none are given, shape (dim,).

        1 for the position rows; for a pose's rotation rows ``(tolerance /
        orientation_tolerance)^2`` [m^2/rad^2], so that an error at the position tolerance
        costs as much as one at the orientation tolerance: the equivalence :meth:`distance`
        reaches a waypoint by (5 mm ~ 2 deg by default, 1 mm ~ 0.4 deg). A factor of 1 would
        make 1 mm cost as much as 1 mrad (0.057 deg): the hand's turn would outweigh the
        tip's path fifty-fold.

        Args:
            tolerance: The position tolerance [m].
        """
        axes = np.ones(self.dim)
        if self.kind == "pose":
            axes[3:] = (tolerance / self.orientation_tolerance) ** 2
        return axes

    def error(self, state: KinematicState, target: np.ndarray) -> np.ndarray:
        """``x_d - x`` in the task rows; for a pose, ``(p_d - p, log3(R_d R^T))``."""
        if self.kind != "pose":
            return self.tip_error(state.tip, target)
        import pinocchio as pin

        rotation = rotation_of(target[3:]) @ state.tip_rotation.T
        return np.concatenate([target[:3] - state.tip, pin.log3(rotation)])

    def tip_error(self, tip: np.ndarray, target: np.ndarray) -> np.ndarray:
        """:meth:`error` of a planar or position task from the tip position [m] alone."""
        return target - tip[:2] if self.kind == "planar" else target - tip

    def distance(self, error: np.ndarray, tolerance: float) -> float:
        """The measure a waypoint is reached by (at most ``tolerance``) [m].

        The position error's norm; for a pose, the larger of that and the rotation angle
        scaled so that ``orientation_tolerance`` counts as ``tolerance``.
        """
        if self.kind != "pose":
            return math.sqrt(error.dot(error))
        position = math.sqrt(error[:3].dot(error[:3]))
        angle = math.sqrt(error[3:].dot(error[3:]))
        return max(position, angle * tolerance / self.orientation_tolerance)

    def commanded(self, error: np.ndarray, gain: float, max_speed: float) -> np.ndarray:
        """``K e`` clipped to ``max_speed`` [m/s] (and, for a pose, its angular part to
        ``max_angular_speed`` [rad/s], separately)."""
        if self.kind != "pose":
            from .tasks.primary import commanded   # compiled; imported on first use

            return commanded(np.ascontiguousarray(error, dtype=float), float(gain), float(max_speed))
        xdot = gain * error
        for part, limit in ((slice(0, 3), max_speed), (slice(3, 6), self.max_angular_speed)):
            speed = math.sqrt(xdot[part].dot(xdot[part]))
            if speed > limit:
                xdot[part] *= limit / speed
        return xdot

    def feedforward(self, path: np.ndarray, wp: int, path_speed: float) -> np.ndarray:
        """The path's own velocity at waypoint ``wp`` (CLIK's ``xdot_d``), read-only.

        Along the segment into ``wp`` at ``path_speed``; none at the first and the last
        waypoint (where the path comes to rest), and no angular part for a pose.
        """
        out = np.zeros(self.dim)
        if 0 < wp < len(path) - 1:
            p = len(self.rows)
            seg = path[wp, :p] - path[wp - 1, :p]
            length = math.sqrt(seg.dot(seg))      # np.linalg.norm's own sum, without its wrapper
            if length > 0:
                out[:p] = seg * (path_speed / length)
        out.setflags(write=False)
        return out
