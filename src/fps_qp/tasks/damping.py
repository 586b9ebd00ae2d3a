"""Singularity avoidance by damping (Eq. 8-9)."""

from __future__ import annotations

import numpy as np

from ..compiled import jit
from .base import Task, Tick

__all__ = ["DampingTask"]


@jit
def damping_terms(weight, H):  # pragma: no cover - compiled
    """``H += ws I`` (Eq. 8)."""
    for i in range(H.shape[0]):
        H[i, i] += weight


class DampingTask(Task):
    """``Ws qdot^T qdot`` with ``Ws = ws I``: damped least squares, Eq. (8)-(9).

    Args:
        weight: ``ws`` [dimensionless, per rad^2]; the paper's 50.
    """

    name = "damping"
    reads_feedforward = False

    def _add_terms(self, tick: Tick, H: np.ndarray, c: np.ndarray) -> None:
        damping_terms(self.weight, H)
