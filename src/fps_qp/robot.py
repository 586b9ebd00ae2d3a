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
            if joint.nq != 1 or joint.nv != 1:
                raise UrdfError(f"{source or 'model'}: joint {model.names[jid]!r} is "
                                f"{joint.shortname()}; only 1-DoF revolute or prismatic joints are supported")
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
        q0 = np.clip(np.zeros(self.n), self.lower, self.upper)
        self.link_lengths = np.linalg.norm(np.diff(self.state(q0).joint_points, axis=0), axis=1)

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
        """Forward kinematics and all joint Jacobians at ``q`` (one Pinocchio pass)."""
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


def degrees_to_q(values_deg: list[float]) -> np.ndarray:
    """Degrees to radians, as an array."""
    return np.radians(np.asarray(values_deg, dtype=float))


