"""The method protocol: one iteration's joint velocity from one :class:`StepInput`."""

from __future__ import annotations

from typing import Protocol

import numpy as np

from ..tasks.base import StepInput, Task

__all__ = ["Method"]


class Method(Protocol):
    """A differential IK method.

    Attributes:
        name: Registry name (``wln``, ``ggpm``...).
        tasks: Weighted tasks whose ``weight`` a scheduler may retune (may be empty).
    """

    name: str
    tasks: list[Task]

    def step(self, step: StepInput) -> np.ndarray:
        """Joint velocity [rad/s] for this iteration, shape (n,)."""
        ...
