"""Hard constraints of the QP form of Eq. (19): box bounds and inequalities on ``qdot``."""

from .base import Bounds, Constraint, Limit, QpConstraints, active_constraints, gather_constraints
from .dampers import ObstacleDamper
from .joints import JointPositionLimit, JointVelocityLimit
from .self_collision import SelfCollisionDamper

__all__ = ["Bounds", "Constraint", "Limit", "QpConstraints", "active_constraints", "gather_constraints", "JointPositionLimit",
           "JointVelocityLimit", "ObstacleDamper", "SelfCollisionDamper"]
