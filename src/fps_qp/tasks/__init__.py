"""The weighted tasks of Eq. (19): one primary and three secondary, and the task protocol."""

from .base import Objective, Task, Tick, assemble_objective
from .damping import DampingTask
from .joint_limits import JointLimitTask, joint_limit_weights
from .obstacles import ObstacleTask, obstacle_activation
from .primary import EndEffectorTask

__all__ = [
    "Objective",
    "Task",
    "Tick",
    "assemble_objective",
    "EndEffectorTask",
    "DampingTask",
    "JointLimitTask",
    "ObstacleTask",
    "joint_limit_weights",
    "obstacle_activation",
]
