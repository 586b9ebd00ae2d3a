"""FPS as a method: WLN (Eq. 19/22) whose task weights the Alg. 5 scheduler retunes."""

from __future__ import annotations

from ..errors import ConfigError
from ..scheduling import FpsScheduler, WeightChange
from ..tasks.base import Task
from .base import HOOKS
from .registry import register_method
from .solvers import CLOSED_FORM, SolverProfile, load_profile
from .wln import WeightedLeastNorm

__all__ = ["FlexiblePrioritySolution"]


@register_method
class FlexiblePrioritySolution(WeightedLeastNorm):
    """WLN with the FPS weight scheduler running alongside the controller (Sec. 3.5, Alg. 5).

    The scheduler counts the solves spent on the current target and changes the chosen
    tasks' weights when a target takes too long ("slow") or is reached quickly ("fast").

    Args:
        scheduler: Alg. 5's counter, bound to the tasks whose weights it changes.
        profile: A QP backend profile, or None for the closed form.
    """

    name = "fps"
    config_sections = ("fps",)

    def __init__(self, scheduler: FpsScheduler, profile: SolverProfile | None = None) -> None:
        super().__init__(profile)
        self.scheduler = scheduler

    @classmethod
    def from_config(cls, config, robot, tasks: list[Task]) -> "FlexiblePrioritySolution":
        try:
            scheduler = FpsScheduler(config.fps, tasks)
        except ValueError as err:
            raise ConfigError("fps.tasks", str(err), config.source or None) from err
        solver = config.controller.solver
        return cls(scheduler, None if solver == CLOSED_FORM else load_profile(solver))

    @property
    def hooks_change_only_weights(self) -> bool:
        """Alg. 5's scheduler changes nothing but the chosen tasks' weights (one of one's own may)."""
        cls = type(self)
        return type(self.scheduler) is FpsScheduler and all(getattr(cls, hook) is _OWN_HOOKS[hook] for hook in HOOKS)

    def before_solve(self, tick_index: int, target_index: int) -> None:
        self.scheduler.on_iteration(tick_index, target_index)

    def on_reached(self, tick_index: int, target_index: int) -> None:
        self.scheduler.on_waypoint_reached(tick_index, target_index)

    def on_new_target(self) -> None:
        self.scheduler.restart_count()

    def reset(self) -> None:
        super().reset()
        self.scheduler.reset()

    @property
    def weight_changes(self) -> list[WeightChange]:
        return self.scheduler.history


_OWN_HOOKS = {hook: getattr(FlexiblePrioritySolution, hook) for hook in HOOKS}   # as defined here
