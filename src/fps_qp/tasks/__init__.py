"""The weighted tasks of Eq. (19): one primary and three secondary, and the task protocol.

The protocol (:mod:`.base`) imports nothing heavy; the built-in tasks' modules (their
compiled kernels) load when one of their names is first used, so that the limits, the
scheduler and the config schema can import :class:`Task` and :class:`Tick` cheaply.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ..lazy import lazy_names
from .base import Objective, Task, Tick, assemble_objective

_LAZY = {
    "DampingTask": "damping",
    "JointLimitTask": "joint_limits", "joint_limit_weights": "joint_limits",
    "ObstacleTask": "obstacles", "obstacle_activation": "obstacles",
    "EndEffectorTask": "primary",
}

if TYPE_CHECKING:  # pragma: no cover - for type checkers and IDEs only
    from .damping import DampingTask
    from .joint_limits import JointLimitTask, joint_limit_weights
    from .obstacles import ObstacleTask, obstacle_activation
    from .primary import EndEffectorTask

__getattr__, __dir__ = lazy_names(__name__, _LAZY, globals())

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
