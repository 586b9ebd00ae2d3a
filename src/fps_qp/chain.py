"""The serial chain of a model: the joints from the root to the end-effector frame, which
fps-qp controls, and the others, which it locks at Pinocchio's neutral configuration (or the
config's ``robot.locked_joints``). One reduction for the robot, the exact collision model,
the carried volume and the viewer's bodies.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .errors import UrdfError

if TYPE_CHECKING:
    import pinocchio as pin

__all__ = ["chain_lock"]


def _check_chain(joint_names: list[str], lower: np.ndarray, upper: np.ndarray, source: str,
                 end_effector: str) -> None:
    """A chain fps-qp can control: at least one joint, each with ``lower <= upper``.

    Raises:
        UrdfError: Naming the joint.
    """
    if not joint_names:
        raise UrdfError(f"{source or 'model'}: no movable joint on the chain to {end_effector!r}: nothing to "
                        "control (are all its joints fixed?)")
    for name, lo, hi in zip(joint_names, lower, upper):
        if not lo <= hi:
            raise UrdfError(f"{source or 'model'}: joint {name!r} has its lower limit {lo:g} above its upper "
                            f"limit {hi:g} (<limit lower=... upper=...>, in rad)")


def chain_lock(model: pin.Model, end_effector: str,
               locked_q: dict[str, float] | None = None) -> tuple[list[int], np.ndarray]:
    """``(joints to lock, reference configuration)`` that reduce ``model`` to the chain from
    the root to ``end_effector``: Pinocchio's neutral configuration, with ``locked_q``'s
    values [rad or m] for the named joints off the chain.

    Raises:
        UrdfError: A locked joint that does not exist, lies on the chain, or is given a value
            outside its limits.
    """
    frame = model.frames[model.getFrameId(end_effector)]
    chain = set(model.supports[frame.parentJoint])
    to_lock = [j for j in range(1, model.njoints) if j not in chain]
    import pinocchio as pin

    q_ref = pin.neutral(model)
    for name, value in (locked_q or {}).items():
        if not model.existJointName(name):
            raise UrdfError(f"robot.locked_joints: no joint named {name!r}")
        j = model.getJointId(name)
        if j in chain:
            raise UrdfError(f"robot.locked_joints: {name!r} is on the chain to {end_effector!r}; "
                            "fps-qp controls it (give its start in robot.initial_q_deg)")
        joint = model.joints[j]
        if joint.nq == 2:
            q_ref[joint.idx_q:joint.idx_q + 2] = np.cos(value), np.sin(value)
            continue
        if joint.nq != 1:
            raise UrdfError(f"robot.locked_joints: {name!r} has {joint.nq} configuration values; "
                            "only 1-DoF joints can be given a value")
        lo, hi = model.lowerPositionLimit[joint.idx_q], model.upperPositionLimit[joint.idx_q]
        if not lo - 1e-12 <= value <= hi + 1e-12:
            raise UrdfError(f"robot.locked_joints: {name!r} = {value:g} is outside its limits [{lo:g}, {hi:g}]")
        q_ref[joint.idx_q] = value
    return to_lock, q_ref


def _reduce_to_chain(model: pin.Model, end_effector: str, locked_q: dict[str, float]) -> pin.Model:
    """The serial chain from the root to the end-effector; other joints locked."""
    to_lock, q_ref = chain_lock(model, end_effector, locked_q)
    if not to_lock:
        return model
    import pinocchio as pin

    return pin.buildReducedModel(model, to_lock, q_ref)
