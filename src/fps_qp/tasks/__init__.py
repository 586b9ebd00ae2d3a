"""The weighted tasks of Eq. (19): one primary and three secondary."""

from .base import Objective, StepInput, Task
from .damping import DampingTask
from .joint_limits import JointLimitTask, joint_limit_weights
from .obstacles import ObstacleTask, obstacle_activation
from .primary import EndEffectorTask

__all__ = [
    "Objective",
    "StepInput",
    "Task",
    "EndEffectorTask",
    "DampingTask",
    "JointLimitTask",
    "ObstacleTask",
    "joint_limit_weights",
    "obstacle_activation",
]
