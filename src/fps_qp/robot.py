"""Serial arms loaded into Pinocchio, and their kinematic state per iteration.

A :class:`Robot` is the serial chain from the model's root to the end-effector frame;
joints off that chain are locked with Pinocchio's reduced-model builder. A *link* is the
segment from one joint origin to the next (the last one ends at the end-effector frame):
that is what the obstacle and self-collision checks see.

:meth:`Robot.state` runs Pinocchio once (forward kinematics, all joint Jacobians) and
returns a :class:`KinematicState` from which every task reads; the Jacobian of any point
on a link (Eq. 17) is a vectorised shift of the world-frame joint Jacobian, so no frame is
added to the model and nothing in it is mutated.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from .errors import UrdfError
from .urdf import planar_chain_urdf

__all__ = ["Robot", "KinematicState", "bundled_urdf", "shifted_jacobian"]

_DATA = Path(__file__).resolve().parent / "data"


def bundled_urdf(name: str) -> Path | None:
    """Path of a URDF shipped with fps-qp (``planar_5link.urdf``), or None."""
    path = _DATA / "urdf" / Path(name).name
    return path if path.is_file() else None


@dataclass(frozen=True)
class KinematicState:
    """Kinematics of one configuration, computed once per iteration.

    Attributes:
        q: Joint configuration [rad], shape (n,).
        joint_points: Origins of joints 1..n then the end-effector [m], shape (n+1, 3);
            link i runs from ``joint_points[i]`` to ``joint_points[i+1]``.
        tip: End-effector position [m], shape (3,).
        tip_jacobian: Linear Jacobian of the end-effector, world frame, shape (3, n).
        jacobian_world: Pinocchio's stacked joint Jacobian in the WORLD frame (linear
            rows are the velocity of the point at the world origin), shape (6, n).
        support: ``support[i, k]`` is True when joint k moves link i, shape (n, n).
    """

    q: np.ndarray
    joint_points: np.ndarray
    tip: np.ndarray
    tip_jacobian: np.ndarray
    jacobian_world: np.ndarray
    support: np.ndarray

    @property
    def link_starts(self) -> np.ndarray:
        """Start point of each link [m], shape (n, 3)."""
        return self.joint_points[:-1]

    @property
    def link_ends(self) -> np.ndarray:
        """End point of each link [m], shape (n, 3)."""
        return self.joint_points[1:]

    def point_jacobians(self, points: np.ndarray, links: np.ndarray) -> np.ndarray:
        """Linear Jacobians of points rigidly attached to links, Eq. (17).

        ``v_p = v_O + omega x p``: the world-frame joint Jacobian's linear rows plus the
        cross product of its angular rows with the point, keeping only the columns of the
        joints that move the link.

        Args:
            points: World positions [m], shape (p, 3).
            links: Index of the link each point belongs to, shape (p,).

        Returns:
            Shape (p, 3, n).
        """
        jac = shifted_jacobian(self.jacobian_world, points)
        return jac * self.support[links][:, None, :]


def _numba_jit():
    """numba's ``njit`` with fps-qp's options, or None (not installed, or FPS_QP_NUMBA=0).

    numba is optional: every compiled kernel has a numpy path that does the same arithmetic,
    and the tests compare both with the reference.
    """
    import os

    if os.environ.get("FPS_QP_NUMBA", "1").strip().lower() in ("0", "false", "no", "off"):
        return None
    try:
        import numba
    except ImportError:
        return None
    return numba.njit(cache=True, error_model="numpy", nogil=True)


_jit = _numba_jit()
#: True when :meth:`Robot.state` uses its compiled kernel.
COMPILED = _jit is not None

if COMPILED:
    @_jit
    def _state_kernel(jw, tip, skew, offset, points, tip_jac):
        # points[k] = skew @ jw[:3, k] + offset[k]; tip_jac = jw[:3] + omega x tip (Eq. 17).
        n = jw.shape[1]
        for k in range(n):
            vx, vy, vz = jw[0, k], jw[1, k], jw[2, k]
            for r in range(3):
                points[k, r] = (skew[r, 0] * vx + skew[r, 1] * vy + skew[r, 2] * vz) + offset[k, r]
            wx, wy, wz = jw[3, k], jw[4, k], jw[5, k]
            tip_jac[0, k] = vx + wy * tip[2] - wz * tip[1]
            tip_jac[1, k] = vy + wz * tip[0] - wx * tip[2]
            tip_jac[2, k] = vz + wx * tip[1] - wy * tip[0]
        points[n, 0] = tip[0]
        points[n, 1] = tip[1]
        points[n, 2] = tip[2]


def shifted_jacobian(jacobian_world: np.ndarray, points: np.ndarray) -> np.ndarray:
    """``J[:3] + J[3:] x p`` for each point: linear Jacobians of world points, shape (p, 3, n).

    Written out rather than with ``np.cross``, whose axis juggling costs more than the sums.
    """
    wx, wy, wz = jacobian_world[3], jacobian_world[4], jacobian_world[5]
    px, py, pz = points[:, 0:1], points[:, 1:2], points[:, 2:3]
    out = np.empty((points.shape[0], 3, jacobian_world.shape[1]))
    out[:, 0] = jacobian_world[0] + wy * pz - wz * py
    out[:, 1] = jacobian_world[1] + wz * px - wx * pz
    out[:, 2] = jacobian_world[2] + wx * py - wy * px
    return out


class Robot:
    """A serial chain ending at an end-effector frame.

    Attributes:
        model: The (reduced) Pinocchio model; never mutated after construction.
        joint_names: Controlled joints, root to tip, as named in the URDF.
        lower: Lower joint limits [rad], shape (n,).
        upper: Upper joint limits [rad], shape (n,).
        end_effector: Name of the end-effector frame.
        source: Where the model came from (a path or a description).
    """

    def __init__(self, model: pin.Model, end_effector: str = "tip", source: str = "",
                 locked_q: dict[str, float] | None = None) -> None:
        if not model.existFrame(end_effector):
            frames = sorted({f.name for f in model.frames} - {"universe"})
            raise UrdfError(f"{source or 'model'}: no frame named {end_effector!r} "
                            f"(frames: {', '.join(frames)})")
        if model.njoints > 1 and model.joints[1].shortname() in ("JointModelFreeFlyer", "JointModelPlanar"):
            raise UrdfError(f"{source or 'model'}: has a floating base; fps-qp controls fixed-base arms")
        model = _reduce_to_chain(model, end_effector, locked_q or {})
        for jid in range(1, model.njoints):
            joint = model.joints[jid]
            if joint.nq != 1 or joint.nv != 1 or not joint.shortname().startswith("JointModelR"):
                # Prismatic joints are refused for now: a link ending at one changes length,
                # which the link-point Jacobians (support mask per link) do not model yet.
                raise UrdfError(f"{source or 'model'}: joint {model.names[jid]!r} is "
                                f"{joint.shortname()}; fps-qp controls chains of 1-DoF revolute joints")
        self.model = model
        self.data = model.createData()
        self.source = source
        self.end_effector = end_effector
        self.frame_id = model.getFrameId(end_effector)
        self.joint_names = [model.names[j] for j in range(1, model.njoints)]
        self.n = model.nv
        self.lower = np.array(model.lowerPositionLimit, dtype=float)
        self.upper = np.array(model.upperPositionLimit, dtype=float)
        support = np.zeros((self.n, self.n), dtype=bool)
        for jid in range(1, model.njoints):
            for s in model.supports[jid]:
                if s > 0:
                    support[jid - 1, model.joints[s].idx_v] = True
        self._support = support
        self._support.setflags(write=False)
        self._parallel_axis = None
        self._parallel_axis = self._detect_parallel_axes()
        q0 = np.clip(np.zeros(self.n), self.lower, self.upper)
        self.link_lengths = np.linalg.norm(np.diff(self.state(q0).joint_points, axis=0), axis=1)

    def _detect_parallel_axes(self) -> tuple[np.ndarray, np.ndarray] | None:
        """``(skew(axis), axis * along)`` when every joint is revolute about one fixed axis.

        For a revolute joint the linear rows of the WORLD-frame Jacobian are the velocity of
        the world origin, ``v = p x omega``; so ``p = omega x v + omega (omega . p)``. When all
        axes are parallel and fixed (every planar chain), ``omega . p`` does not depend on
        ``q`` and the joint origins follow from the Jacobian in one product, without reading
        Pinocchio's per-joint placements one by one (the costliest part of :meth:`state`).
        Checked numerically here on random configurations; None when it does not hold.
        """
        if self.n == 0:
            return None
        rng = np.random.default_rng(12345)
        lo = np.where(np.isfinite(self.lower), self.lower, -np.pi)
        hi = np.where(np.isfinite(self.upper), self.upper, np.pi)
        axis = along = None
        for k in range(4):
            q = np.zeros(self.n) if k == 0 else rng.uniform(lo, hi)
            ref = self.state_reference(q)
            omega = ref.jacobian_world[3:]
            if axis is None:
                axis = omega[:, 0].copy()
                if abs(np.linalg.norm(axis) - 1.0) > 1e-12:
                    return None
                along = ref.joint_points[:-1] @ axis
            if not np.allclose(omega, axis[:, None], rtol=0, atol=1e-12):
                return None
            pts = ref.joint_points[:-1]
            if not np.allclose(np.cross(pts, axis), ref.jacobian_world[:3].T, rtol=0, atol=1e-12):
                return None
            if not np.allclose(pts @ axis, along, rtol=0, atol=1e-12):
                return None
        skew = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
        return skew, axis[None, :] * along[:, None]

    # -- construction -------------------------------------------------------------------
    @classmethod
    def from_urdf(cls, path: str | Path, end_effector: str = "tip",
                  locked_q: dict[str, float] | None = None) -> "Robot":
        """Load a URDF file.

        Raises:
            UrdfError: The file is missing, does not parse, or has no such frame.
        """
        path = Path(path)
        if not path.is_file():
            raise UrdfError(f"URDF file not found: {path}")
        try:
            model = pin.buildModelFromUrdf(str(path))
        except (RuntimeError, ValueError) as err:
            raise UrdfError(f"{path}: does not load as URDF ({str(err).strip().splitlines()[0]})") from err
        return cls(model, end_effector, source=str(path), locked_q=locked_q)

    @classmethod
    def from_urdf_string(cls, text: str, end_effector: str = "tip", source: str = "<urdf>") -> "Robot":
        """Load a URDF document held in memory."""
        try:
            model = pin.buildModelFromXML(text)
        except (RuntimeError, ValueError) as err:
            raise UrdfError(f"{source}: does not load as URDF ({str(err).strip().splitlines()[0]})") from err
        return cls(model, end_effector, source=source)

    @classmethod
    def planar_chain(cls, links: int, link_length: float, joint_limit_deg: float = 100.0) -> "Robot":
        """The paper's arm: ``links`` revolute joints about z, every link ``link_length`` [m]."""
        return cls.from_urdf_string(planar_chain_urdf(links, link_length, joint_limit_deg),
                                    source=f"planar_chain({links} x {link_length} m)")

    # -- kinematics ----------------------------------------------------------------------
    def state(self, q: np.ndarray) -> KinematicState:
        """Forward kinematics and all joint Jacobians at ``q`` (one Pinocchio pass).

        For a chain of revolute joints about one fixed axis (every planar arm) the joint
        origins are read off the world Jacobian in one product (see
        :meth:`_detect_parallel_axes`); otherwise, and as the reference the tests compare
        against, :meth:`state_reference` reads them from Pinocchio's placements.
        """
        fast = self._parallel_axis
        if fast is None:
            return self.state_reference(q)
        model, data = self.model, self.data
        q = np.array(q, dtype=float)
        pin.computeJointJacobians(model, data, q)  # also runs forward kinematics
        pin.updateFramePlacement(model, data, self.frame_id)
        tip = data.oMf[self.frame_id].translation.copy()
        jw = np.array(data.J, dtype=float).reshape(6, self.n)
        n = self.n
        points = np.empty((n + 1, 3))
        skew, offset = fast
        if COMPILED:
            tip_jac = np.empty((3, n))
            _state_kernel(jw, tip, skew, offset, points, tip_jac)
            return KinematicState(q=q, joint_points=points, tip=tip, tip_jacobian=tip_jac,
                                  jacobian_world=jw, support=self._support)
        np.add((skew @ jw[:3]).T, offset, out=points[:n])   # p = omega x v + omega (omega . p)
        points[n] = tip
        tx, ty, tz = tip
        wx, wy, wz = jw[3], jw[4], jw[5]
        tip_jac = np.empty((3, n))   # shifted_jacobian's sums, in its order
        tip_jac[0] = jw[0] + wy * tz - wz * ty
        tip_jac[1] = jw[1] + wz * tx - wx * tz
        tip_jac[2] = jw[2] + wx * ty - wy * tx
        return KinematicState(q=q, joint_points=points, tip=tip, tip_jacobian=tip_jac,
                              jacobian_world=jw, support=self._support)

    def state_reference(self, q: np.ndarray) -> KinematicState:
        """:meth:`state` read entirely from Pinocchio's placements (the reference path)."""
        model, data = self.model, self.data
        q = np.asarray(q, dtype=float)
        pin.computeJointJacobians(model, data, q)  # also runs forward kinematics
        pin.updateFramePlacement(model, data, self.frame_id)
        tip = data.oMf[self.frame_id].translation.copy()
        points = np.array([data.oMi[j].translation for j in range(1, model.njoints)] + [tip])
        jw = np.array(data.J, dtype=float).reshape(6, self.n)  # eigenpy returns a 6-vector when n == 1
        tip_jac = shifted_jacobian(jw, tip[None, :])[0]
        return KinematicState(q=q.copy(), joint_points=points, tip=tip, tip_jacobian=tip_jac,
                              jacobian_world=jw, support=self._support)

    def tip_position(self, q: np.ndarray) -> np.ndarray:
        """End-effector position [m] at ``q``."""
        pin.framesForwardKinematics(self.model, self.data, np.asarray(q, dtype=float))
        return self.data.oMf[self.frame_id].translation.copy()

    @property
    def reach(self) -> float:
        """Upper bound of the end-effector's distance from the first joint [m]."""
        return float(self.link_lengths.sum())

    def __repr__(self) -> str:
        return f"Robot({self.source!r}, n={self.n}, end_effector={self.end_effector!r})"


def _reduce_to_chain(model: pin.Model, end_effector: str, locked_q: dict[str, float]) -> pin.Model:
    """The serial chain from the root to the end-effector; other joints locked."""
    frame = model.frames[model.getFrameId(end_effector)]
    chain = set(model.supports[frame.parentJoint])
    to_lock = [j for j in range(1, model.njoints) if j not in chain]
    if not to_lock:
        return model
    q_ref = pin.neutral(model)
    for name, value in locked_q.items():
        if model.existJointName(name):
            j = model.getJointId(name)
            q_ref[model.joints[j].idx_q] = value
    return pin.buildReducedModel(model, to_lock, q_ref)
