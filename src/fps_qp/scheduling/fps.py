"""FPS, the flexible priority solution (Sec. 3.5, Alg. 5).

A counter counts the iterations spent on the current waypoint. Past ``max_count`` the
chosen tasks' weights change "for slow" and the counter restarts; when a waypoint is
reached with the counter below ``min_count`` they change "for fast". The paper's literal
rule lowers the primary weight when slow and raises it when fast; the chosen tasks and
the direction are settings, so the alternatives (raise the primary weight when slow, or
lower the secondary weights when slow) are one key away.

The weights move through one scale factor ``s`` in ``[scale_min, scale_max]``: every
chosen task's weight is its configured weight times ``s``. Functions (Alg. 5's "chosen
function"): linear ``s -/+ step``, geometric ``s * / step``, quadratic
``s -/+ step * k^2`` with ``k`` the number of consecutive changes in the same direction.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

from ..tasks.base import Task

__all__ = ["FpsSettings", "FpsScheduler", "WeightChange"]

FUNCTIONS = ("linear", "geometric", "quadratic")
DIRECTIONS = ("decrease", "increase")


@dataclass(frozen=True)
class FpsSettings:
    """Parameters of Alg. 5.

    Attributes:
        max_count: Iterations on one waypoint before the weights change "for slow".
        min_count: A waypoint reached in fewer iterations changes them "for fast".
        function: ``linear``, ``geometric`` or ``quadratic``.
        step: ``delta`` (linear, quadratic) or ``gamma`` > 1 (geometric), on the scale.
        scale_min: Lower bound of the scale factor.
        scale_max: Upper bound of the scale factor.
        tasks: Names of the tasks whose weights FPS changes (``primary``, ``obstacle``,
            ``joint_limit``, ``damping``).
        when_slow: ``decrease`` (the paper's literal rule) or ``increase``.
    """

    max_count: int = 40
    min_count: int = 5
    function: str = "geometric"
    step: float = 1.5
    scale_min: float = 0.05
    scale_max: float = 20.0
    tasks: tuple[str, ...] = ("primary",)
    when_slow: str = "decrease"

    def __post_init__(self) -> None:
        if self.function not in FUNCTIONS:
            raise ValueError(f"fps.function must be one of {FUNCTIONS}, got {self.function!r}")
        if self.when_slow not in DIRECTIONS:
            raise ValueError(f"fps.when_slow must be one of {DIRECTIONS}, got {self.when_slow!r}")
        if not 0 <= self.min_count < self.max_count:
            raise ValueError("fps needs 0 <= min_count < max_count")
        if not 0 < self.scale_min <= 1 <= self.scale_max:
            raise ValueError("fps needs 0 < scale_min <= 1 <= scale_max")
        if self.function == "geometric" and not self.step > 1:
            raise ValueError("fps.step must be > 1 for the geometric function")
        if self.function != "geometric" and not self.step > 0:
            raise ValueError("fps.step must be > 0")


class WeightChange(NamedTuple):
    """One change of the scale, for the run's record."""

    iteration: int
    waypoint: int
    scale: float


class FpsScheduler:
    """Alg. 5's counter and weight changes, applied to the chosen tasks' ``weight``.

    The loop calls :meth:`on_iteration` before each solve (Alg. 5 lines 4-8) and
    :meth:`on_waypoint_reached` when a waypoint is within tolerance (lines 20-24).
    """

    def __init__(self, settings: FpsSettings, tasks: list[Task]) -> None:
        by_name = {t.name: t for t in tasks}
        missing = [name for name in settings.tasks if name not in by_name]
        if missing:
            raise ValueError(f"fps.tasks names {missing}; the method's tasks are {sorted(by_name)}")
        self.settings = settings
        self.chosen = [by_name[name] for name in settings.tasks]
        self.scale = 1.0
        self.counter = 0
        self.streak = 0          # consecutive changes in the same direction (signed)
        self.history: list[WeightChange] = []

    def _change(self, lower: bool, iteration: int, waypoint: int) -> None:
        s = self.settings
        sign = -1 if lower else 1
        self.streak = self.streak + sign if self.streak * sign > 0 else sign
        k = abs(self.streak)
        if s.function == "linear":
            scale = self.scale + sign * s.step
        elif s.function == "geometric":
            scale = self.scale * s.step**sign
        else:
            scale = self.scale + sign * s.step * k**2
        scale = min(max(scale, s.scale_min), s.scale_max)
        if scale != self.scale:
            self.scale = scale
            for task in self.chosen:
                task.weight = task.base_weight * scale
            self.history.append(WeightChange(iteration, waypoint, scale))

    def on_iteration(self, iteration: int, waypoint: int) -> None:
        """Alg. 5 lines 4-8: count, and change the weights "for slow" past ``max_count``."""
        self.counter += 1
        if self.counter > self.settings.max_count:
            self._change(self.settings.when_slow == "decrease", iteration, waypoint)
            self.counter = 0

    def reset(self) -> None:
        """Back to the configured weights, scale 1, no history."""
        self.scale = 1.0
        self.counter = 0
        self.streak = 0
        self.history = []
        for task in self.chosen:
            task.weight = task.base_weight

    def restart_count(self) -> None:
        """A new target: its count starts from zero (a no-op right after a reached one)."""
        self.counter = 0

    def on_waypoint_reached(self, iteration: int, waypoint: int) -> None:
        """Alg. 5 lines 20-24: change the weights "for fast" below ``min_count``, reset."""
        if self.counter < self.settings.min_count:
            self._change(self.settings.when_slow != "decrease", iteration, waypoint)
        self.counter = 0
