"""The planner's time budget: a deadline its long loops check.

A run's ``controller.max_wall_time_s`` covers planning as well as the IK loop, so the
planner gets a :class:`Deadline` and fails with :class:`PlanningTimeout` (reason code
``budget``) once it has passed. The loops that grow with the scene check it: one pass over
the obstacles per field (Eq. 3, the blocked cells, the A* penalty), the endpoint checks,
the descent's steps (Alg. 2) and the taut-path step; the compiled A* is checked before and
after (its time is bounded by the grid, whose size :func:`~fps_qp.runner.run` caps).
"""

from __future__ import annotations

import time
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from typing import TypeVar

from fps_qp.errors import PlanningError

__all__ = ["Deadline", "PlanningTimeout", "check_deadline", "each_before"]

T = TypeVar("T")


class PlanningTimeout(PlanningError):
    """Planning did not finish within its time budget."""

    reason_code = "budget"


@dataclass(frozen=True)
class Deadline:
    """A time by which planning must be done.

    Attributes:
        at: The deadline on the ``time.perf_counter()`` clock [s].
        budget_s: The budget it stands for [s] (for messages).
    """

    at: float
    budget_s: float

    @classmethod
    def after(cls, budget_s: float) -> Deadline:
        """The deadline ``budget_s`` seconds from now."""
        return cls(time.perf_counter() + budget_s, budget_s)

    def remaining(self) -> float:
        """Seconds left [s] (negative once passed)."""
        return self.at - time.perf_counter()

    def check(self, stage: str) -> None:
        """Raise :class:`PlanningTimeout` if the deadline has passed.

        Args:
            stage: What the planner was doing, for the message (``the repulsive field``).
        """
        if time.perf_counter() > self.at:
            raise PlanningTimeout(f"planning ran out of its wall-time budget of {self.budget_s:g} s "
                                  f"(controller.max_wall_time_s) while computing {stage}")


def check_deadline(deadline: Deadline | None, stage: str) -> None:
    """:meth:`Deadline.check`, or nothing without a deadline."""
    if deadline is not None:
        deadline.check(stage)


def each_before(items: Iterable[T], deadline: Deadline | None, stage: str) -> Iterator[T]:
    """``items``, with ``deadline`` checked before each one (a loop over the obstacles)."""
    if deadline is None:
        yield from items
        return
    for item in items:
        deadline.check(stage)
        yield item
