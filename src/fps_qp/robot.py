"""Serial arms loaded into Pinocchio, and their kinematic state per iteration.

A :class:`Robot` is the serial chain from the model's root to the end-effector frame;
joints off that chain are locked with Pinocchio's reduced-model builder. Joints are
revolute, bounded or continuous. A continuous joint's Pinocchio configuration is
``(cos q, sin q)`` (nq = 2, nv = 1); fps-qp's configuration vector holds one angle per
joint (nv values) and :meth:`Robot.pinocchio_q` builds Pinocchio's from it, so that
:meth:`Robot.integrate` is Pinocchio's integration on SO(2) without wrapping the angle. A *link* is the
segment from one joint origin to the next (the last one ends at the end-effector frame):
that is what the obstacle and self-collision checks see.

:meth:`Robot.state` runs Pinocchio once (forward kinematics, all joint Jacobians) and
returns a :class:`KinematicState` from which every task reads; the Jacobian of any point
on a link (Eq. 17) is a vectorised shift of the world-frame joint Jacobian, so no frame is
added to the model and nothing in it is mutated.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .chain import _check_chain, _reduce_to_chain, chain_lock  # noqa: F401 (chain_lock: also fps_qp.robot's)
from .errors import UrdfError
from .example_robots import example_robot_urdf
from .urdf import MAX_URDF_BYTES, captured_stderr, inspect_urdf, planar_chain_urdf

# Pinocchio (and numba, through :mod:`fps_qp.kinematics`) is imported where an arm is built,
# not with this module: the config schema and the result reader import it for its types and
# paths, and ``import fps_qp`` / ``fps-qp --help`` must not load them.
if TYPE_CHECKING:
    import pinocchio as pin

__all__ = ["Robot", "KinematicState", "bundled_urdf", "joint_midpoints", "shifted_jacobian"]

_DATA = Path(__file__).resolve().parent / "data"


def bundled_urdf(name: str) -> Path | None:
    """Path of a URDF shipped with fps-qp (``planar_5link.urdf``), or None."""
    path = _DATA / "urdf" / Path(name).name
    return path if path.is_file() else None


@dataclass(slots=True, eq=False)   # not frozen: built every tick, and frozen costs four times as much
class KinematicState:
    """Kinematics of one configuration, computed once per iteration (read it, never write it).

    Attributes:
        q: Joint configuration [rad], shape (n,).
        joint_points: Origins of joints 1..n then the end-effector [m], shape (n+1, 3);
            link i runs from ``joint_points[i]`` to ``joint_points[i+1]``.
        tip: End-effector position [m], shape (3,).
        tip_jacobian: Linear Jacobian of the end-effector, world frame, shape (3, n).
        jacobian_world: Pinocchio's stacked joint Jacobian in the WORLD frame (linear
            rows are the velocity of the point at the world origin), shape (6, n).
        support: ``support[i, k]`` is True when joint k moves link i, shape (n, n).
        tip_rotation: Orientation of the end-effector frame in the world, shape (3, 3).
    """

    q: np.ndarray
    joint_points: np.ndarray
    tip: np.ndarray
    tip_jacobian: np.ndarray
    jacobian_world: np.ndarray
    support: np.ndarray
    tip_rotation: np.ndarray | None = None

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


def joint_midpoints(lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """The middle of each joint's range [rad]; 0 for a joint without limits (continuous),
    whose infinite bounds must never form ``inf - inf``."""
    bounded = np.isfinite(lower) & np.isfinite(upper)
    return np.where(bounded, 0.5 * (np.where(bounded, lower, 0.0) + np.where(bounded, upper, 0.0)), 0.0)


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
        for jid in range(1, model.njoints):
            kind = model.joints[jid].shortname()
            if kind in ("JointModelFreeFlyer", "JointModelPlanar", "JointModelSpherical", "JointModelSphericalZYX"):
                raise UrdfError(f"{source or 'model'}: joint {model.names[jid]!r} is {kind[10:]}: the model has a "
                                "floating (or multi-DoF) base; fps-qp controls fixed-base serial arms (load the "
                                "URDF without a root joint, or lock the base)")
        import pinocchio

        from . import kinematics
        from .compiled import interpreted

        self._pin = pinocchio
        self._kinematics = kinematics   # looked up per call (a test may swap the kernel; a tick's fast path does not see it)
        self._integrated = interpreted(kinematics.integrated)   # numpy's expression, without a call into numba
        model = _reduce_to_chain(model, end_effector, locked_q or {})
        continuous = []
        for jid in range(1, model.njoints):
            joint = model.joints[jid]
            kind = joint.shortname()
            revolute = joint.nv == 1 and kind.startswith(("JointModelR", "JointModelRevolute"))
            if not revolute:
                # Prismatic joints are refused for now: a link ending at one changes length,
                # which the link-point Jacobians (support mask per link) do not model yet.
                raise UrdfError(f"{source or 'model'}: joint {model.names[jid]!r} is "
                                f"{kind}; fps-qp controls chains of 1-DoF revolute joints")
            if joint.nq == 2:   # continuous: (cos, sin)
                continuous.append((joint.idx_q, joint.idx_v))
        self.model = model
        self.data = model.createData()
        self.source = source
        self.urdf_path: Path | None = None
        self.locked_q = dict(locked_q or {})
        self.end_effector = end_effector
        self.frame_id = model.getFrameId(end_effector)
        self.joint_names = [model.names[j] for j in range(1, model.njoints)]
        self.n = model.nv
        #: ``(idx_q, idx_v)`` of every continuous joint: ``q_pin[idx_q:idx_q+2] = cos, sin``.
        self._continuous = np.array(continuous, dtype=int).reshape(-1, 2)
        self.continuous = np.zeros(self.n, dtype=bool)
        self.continuous[self._continuous[:, 1]] = True
        self._plain_q = np.array([model.joints[j].idx_q for j in range(1, model.njoints) if model.joints[j].nq == 1],
                                 dtype=int)
        lower = np.full(self.n, -np.inf)
        upper = np.full(self.n, np.inf)
        for jid in range(1, model.njoints):
            joint = model.joints[jid]
            if joint.nq == 1:
                lower[joint.idx_v] = model.lowerPositionLimit[joint.idx_q]
                upper[joint.idx_v] = model.upperPositionLimit[joint.idx_q]
        _check_chain(self.joint_names, lower, upper, source, end_effector)
        self.lower = lower
        self.upper = upper
        support = np.zeros((self.n, self.n), dtype=bool)
        for jid in range(1, model.njoints):
            for s in model.supports[jid]:
                if s > 0:
                    support[jid - 1, model.joints[s].idx_v] = True
        self._support = support
        self._support.setflags(write=False)
        self._parallel_axis = None
        self._parallel_axis = self._detect_parallel_axes()
        skew, offset = self._parallel_axis or (np.zeros((3, 3)), np.zeros((self.n, 3)))
        self._kernel_axis = (skew, offset, self._parallel_axis is not None)
        self._views = kinematics.pinocchio_views(self)
        q0 = np.clip(np.zeros(self.n), self.lower, self.upper)
        self.link_lengths = np.linalg.norm(np.diff(self.state(q0).joint_points, axis=0), axis=1)
        if not self.link_lengths.sum() > 1e-9:
            raise UrdfError(f"{source or 'model'}: the chain to {end_effector!r} has zero length (every joint and the "
                            "end-effector at one point): no goal is reachable; check the joints' <origin>")
        #: Radius of each link's capsule [m] (0: the segment itself, the paper's model).
        self.link_radii = np.zeros(self.n)
        #: Links of non-zero length: consecutive joint origins that coincide (a Panda's
        #: joints 1-2 and 5-6) make a zero-length link, which the self-collision check merges
        #: into its neighbours so that links meeting at one point are not reported as crossing.
        self.solid_links = np.flatnonzero(self.link_lengths > 1e-9)
        #: The joint-point rows where each solid link starts and ends (the self-collision check).
        self.solid_link_ends = (self.solid_links, self.solid_links + 1)

    @property
    def is_planar(self) -> bool:
        """Every joint turns about the world z axis, fixed: the paper's planar arm."""
        if self._parallel_axis is None:
            return False
        skew = self._parallel_axis[0]
        axis = np.array([skew[2, 1], skew[0, 2], skew[1, 0]])
        return bool(abs(abs(axis[2]) - 1.0) < 1e-12)

    def pinocchio_q(self, q: np.ndarray) -> np.ndarray:
        """Pinocchio's configuration (nq values) of fps-qp's joint angles ``q`` (nv values)."""
        q = np.asarray(q, dtype=float)
        if not self._continuous.size:
            return q
        out = np.empty(self.model.nq)
        iq = self._continuous[:, 0]
        iv = self._continuous[:, 1]
        out[self._plain_q] = q[~self.continuous]
        out[iq] = np.cos(q[iv])
        out[iq + 1] = np.sin(q[iv])
        return out

    def integrate(self, q: np.ndarray, qdot: np.ndarray, dt: float) -> np.ndarray:
        """The configuration after moving at ``qdot`` for ``dt``: Pinocchio's ``integrate``.

        On fps-qp's angle coordinates that is ``q + qdot dt`` for bounded and continuous
        joints alike (the exponential map of SO(2) adds angles); the tests check it against
        ``pin.integrate`` on Pinocchio's (cos, sin) configuration. The controller's compiled
        tick runs the same function (:func:`fps_qp.kinematics.integrated`).
        """
        return self._integrated(q, qdot, dt)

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
            UrdfError: The file is missing, does not parse, has no such frame, or makes no
                sense as an arm (:meth:`_from_text`).
        """
        path = Path(path)
        if not path.is_file():
            raise UrdfError(f"URDF file not found: {path}")
        try:
            with open(path, "rb") as fh:
                text = fh.read(MAX_URDF_BYTES + 1)
        except OSError as err:
            raise UrdfError(f"{path}: cannot be read ({err.strerror or err})") from err
        if len(text) > MAX_URDF_BYTES:
            raise UrdfError(f"{path}: is larger than {MAX_URDF_BYTES:,} bytes; fps-qp reads URDFs up to that")
        import pinocchio as pin

        robot = cls._from_text(text, end_effector, str(path), locked_q, lambda: pin.buildModelFromUrdf(str(path)))
        robot.urdf_path = path
        return robot

    @classmethod
    def from_urdf_string(cls, text: str, end_effector: str = "tip", source: str = "<urdf>",
                         locked_q: dict[str, float] | None = None) -> "Robot":
        """Load a URDF document held in memory (checked as :meth:`from_urdf` checks a file)."""
        import pinocchio as pin

        return cls._from_text(text, end_effector, source, locked_q, lambda: pin.buildModelFromXML(text))

    @classmethod
    def _from_text(cls, text: str | bytes, end_effector: str, source: str, locked_q: dict[str, float] | None,
                   parse: Callable[[], pin.Model]) -> "Robot":
        """The arm of a URDF document: checked in Python first (:func:`~fps_qp.urdf.inspect_urdf`),
        parsed by ``parse`` with the C++ parser's stderr captured into the error, then its
        chain checked (:meth:`__init__`); a mimic joint on the chain is refused (fps-qp
        would drive it as an independent joint)."""
        summary = inspect_urdf(text, source)
        failure = None
        with captured_stderr() as printed:
            try:
                model = parse()
            except (RuntimeError, ValueError) as err:
                failure = err
        if failure is not None:
            said = [line.split(":", 1)[1].strip() for line in printed if line.strip().startswith("Error:")]
            detail = (str(failure).strip().splitlines() or [type(failure).__name__])[0]
            raise UrdfError(f"{source}: does not load as URDF ({said[0][:200] if said else detail})") from failure
        robot = cls(model, end_effector, source=source, locked_q=locked_q)
        mimicking = [name for name in robot.joint_names if name in summary.mimic]
        if mimicking:
            raise UrdfError(f"{source}: joint {mimicking[0]!r} mimics {summary.mimic[mimicking[0]]!r} (<mimic>); "
                            "fps-qp does not model mimic joints yet: make it a joint of its own, or keep it "
                            "off the chain to the end-effector")
        return robot

    @classmethod
    def from_example_robot_data(cls, name: str, end_effector: str | None = None,
                                locked_q: dict[str, float] | None = None) -> "Robot":
        """An arm of example-robot-data by name (see :data:`fps_qp.example_robots.EXAMPLE_ROBOTS`).

        Args:
            name: ``panda``, ``ur5``, ``kinova``...
            end_effector: Frame name; None takes the arm's usual tool frame.
            locked_q: Values of the joints off the chain (a Panda's fingers) [rad or m].
        """
        path, frame = example_robot_urdf(name)
        robot = cls.from_urdf(path, end_effector or frame, locked_q=locked_q)
        robot.source = f"example-robot-data:{name} ({path})"
        robot.urdf_path = path
        return robot

    @classmethod
    def planar_chain(cls, links: int, link_length: float, joint_limit_deg: float = 100.0) -> "Robot":
        """The paper's arm: ``links`` revolute joints about z, every link ``link_length`` [m]."""
        return cls.from_urdf_string(planar_chain_urdf(links, link_length, joint_limit_deg),
                                    source=f"planar_chain({links} x {link_length} m)")

    # -- kinematics ----------------------------------------------------------------------
    def state(self, q: np.ndarray) -> KinematicState:
        """Forward kinematics and all joint Jacobians at ``q`` (one Pinocchio pass).

        Pinocchio's arrays are read in bulk by one kernel (:mod:`fps_qp.kinematics`), which
        adds the tip Jacobian; a chain of revolute joints about one fixed axis (every planar
        arm) gets its joint origins from the world Jacobian there (see
        :meth:`_detect_parallel_axes`). Off that path the values are
        :meth:`state_reference`'s, bit for bit.
        """
        if self._views is None:
            return self.state_reference(np.array(q, dtype=float))
        q = np.array(q, dtype=float)
        joints = self._pinocchio_pass(q)
        J, tip_in, rotation_in, _ = self._views
        arrays = self._state_arrays()
        skew, offset, parallel = self._kernel_axis
        self._kinematics.state_kernel(J, tip_in, rotation_in, joints, skew, offset, parallel, *arrays)
        return self._kernel_state(q, arrays)

    def _kernel_state(self, q: np.ndarray, arrays: tuple[np.ndarray, ...]) -> KinematicState:
        """The state at ``q`` of the state kernel's filled :meth:`_state_arrays`."""
        jw, tip, rotation, points, tip_jac = arrays
        return KinematicState(q=q, joint_points=points, tip=tip, tip_jacobian=tip_jac,
                              jacobian_world=jw, support=self._support, tip_rotation=rotation)

    def _pinocchio_pass(self, q: np.ndarray) -> np.ndarray:
        """Pinocchio's pass of :meth:`state` at ``q`` (a float array): the joint origins [m]
        the state kernel reads, shape (n, 3) (a view of Pinocchio's placements when it can be)."""
        model, data = self.model, self.data
        self._pin.computeJointJacobians(model, data, self.pinocchio_q(q))  # also runs forward kinematics
        self._pin.updateFramePlacement(model, data, self.frame_id)
        joints = self._views[3]
        if joints is None:   # placements not at one stride: read one by one
            joints = np.array([data.oMi[j].translation for j in range(1, model.njoints)]).reshape(-1, 3)
        return joints

    def _state_arrays(self) -> tuple[np.ndarray, ...]:
        """New arrays for the state kernel's outputs: ``jw`` (6, n) in Pinocchio's layout, as
        ``np.array(data.J)`` gives it, the tip (3,), its rotation (3, 3), the joint points
        (n+1, 3) and the tip Jacobian (3, n)."""
        n = self.n
        return (np.empty((6, n), order="F"), np.empty(3), np.empty((3, 3)), np.empty((n + 1, 3)),
                np.empty((3, n)))

    def state_reference(self, q: np.ndarray) -> KinematicState:
        """:meth:`state` read entirely from Pinocchio's placements, in numpy.

        The reference the tests hold :meth:`state`'s kernel to (and what
        :meth:`_detect_parallel_axes` checks the parallel-axis shortcut against).
        """
        model, data, pin = self.model, self.data, self._pin
        q = np.asarray(q, dtype=float)
        pin.computeJointJacobians(model, data, self.pinocchio_q(q))  # also runs forward kinematics
        placement = pin.updateFramePlacement(model, data, self.frame_id)
        tip = placement.translation.copy()
        points = np.array([data.oMi[j].translation for j in range(1, model.njoints)] + [tip])
        jw = np.array(data.J, dtype=float).reshape(6, self.n)  # eigenpy returns a 6-vector when n == 1
        tip_jac = shifted_jacobian(jw, tip[None, :])[0]
        return KinematicState(q=q.copy(), joint_points=points, tip=tip, tip_jacobian=tip_jac,
                              jacobian_world=jw, support=self._support, tip_rotation=placement.rotation.copy())

    def tip_position(self, q: np.ndarray) -> np.ndarray:
        """End-effector position [m] at ``q``."""
        self._pin.framesForwardKinematics(self.model, self.data, self.pinocchio_q(np.asarray(q, dtype=float)))
        return self.data.oMf[self.frame_id].translation.copy()

    @property
    def reach(self) -> float:
        """Upper bound of the end-effector's distance from the first joint [m]."""
        return float(self.link_lengths.sum())

    def __getstate__(self) -> dict:
        # The views point into this robot's Pinocchio data: a copy (pickle, deepcopy) makes its own.
        return {k: v for k, v in self.__dict__.items() if k not in ("_pin", "_kinematics", "_views", "_integrated")}

    def __setstate__(self, state: dict) -> None:
        import pinocchio

        from . import kinematics
        from .compiled import interpreted

        self.__dict__.update(state, _pin=pinocchio, _kinematics=kinematics,
                             _integrated=interpreted(kinematics.integrated))
        self._views = kinematics.pinocchio_views(self)

    def __repr__(self) -> str:
        return f"Robot({self.source!r}, n={self.n}, end_effector={self.end_effector!r})"
