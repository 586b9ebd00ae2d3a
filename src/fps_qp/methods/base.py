"""The method protocol: one tick's joint velocity from the tasks and limits."""

from __future__ import annotations

from typing import TYPE_CHECKING, Sequence

import numpy as np

if TYPE_CHECKING:
    from ..config import Config
    from ..limits.base import Limit
    from ..robot import Robot
    from ..scheduling import WeightChange
    from ..tasks.base import Task, Tick

__all__ = ["HOOKS", "Method"]

#: The methods the controller calls around its solves.
HOOKS = ("before_solve", "on_reached", "on_new_target")


class Method:
    """A differential IK method: ``qdot`` for one tick, from a list of tasks and of limits.

    A method is registered by name (:func:`~fps_qp.methods.registry.register_method`) and
    built from a config by :meth:`from_config`. The controller calls :meth:`before_solve`
    and :meth:`on_reached` around its solves; a method that retunes weights (FPS) uses them.

    Attributes:
        name: Registry name (``wln``, ``fps``, ``ggpm``...).
        solver_name: The QP backend, or ``closed-form``.
        uses_limits: Whether this instance honours hard limits (a closed form cannot).
        closed_form_only: The method has no QP form at all (GGPM, CLIK): a config that asks
            it for a QP solver or hard limits is refused.
        config_sections: The method-specific config sections it reads (``fps``,
            ``gradient``): a run's identity leaves the others out.
        reads_feedforward: Whether a solve reads the target's feed-forward velocity
            (``EndEffectorTask.feedforward``, CLIK's ``xdot_d``); the offline loop works it
            out for each waypoint only when the method or a task reads it. True for a method
            of your own (and a subclass with its own ``step``) unless it says otherwise.
    """

    name = "method"
    solver_name = "closed-form"
    #: The constraints of the last QP solve (what ``Step.active`` reads): a
    #: :class:`~fps_qp.limits.base.QpConstraints`, or the fused solve's
    #: :class:`~fps_qp.methods.fused.FusedConstraints` with the same attributes (built when
    #: read); None for a method that solves without them.
    last_constraints = None
    uses_limits = False
    closed_form_only = False
    config_sections: tuple[str, ...] = ()
    reads_feedforward = True
    #: Whether the hooks (:meth:`before_solve`, :meth:`on_reached`, :meth:`on_new_target`)
    #: change nothing but the tasks' ``weight`` (FPS's scheduler does that): a run of ticks
    #: (:meth:`Controller.track <fps_qp.controller.Controller.track>`) then checks the other
    #: pieces once, before its first tick. False for a subclass with a hook of its own unless
    #: it says so.
    hooks_change_only_weights = True

    def __init_subclass__(cls, **kwargs) -> None:
        super().__init_subclass__(**kwargs)
        if "reads_feedforward" not in cls.__dict__ and ("step" in cls.__dict__ or "primary_velocity" in cls.__dict__):
            cls.reads_feedforward = True      # a step (or GGPM's primary velocity) of its own may read it
        if not cls.__dict__.keys().isdisjoint(HOOKS) and "hooks_change_only_weights" not in cls.__dict__:
            cls.hooks_change_only_weights = False   # it may change anything: each tick checks again

    @classmethod
    def from_config(cls, config: "Config", robot: "Robot", tasks: "list[Task]") -> "Method":
        """The method as ``config`` describes it, for ``robot`` and the config's tasks.

        Raises:
            ConfigError: A setting the method cannot honour.
        """
        return cls()

    def step(self, tick: "Tick", tasks: "Sequence[Task]", limits: "Sequence[Limit]") -> np.ndarray:
        """Joint velocity [rad/s] for this tick, shape (n,).

        Raises:
            NoSolutionFound: The solve failed.
        """
        raise NotImplementedError

    def fused_step(self, n: int, tasks: "Sequence[Task]", limits: "Sequence[Limit]", task: "Task",
                   error: np.ndarray, q: np.ndarray, evaluation: np.ndarray, link: np.ndarray,
                   support: np.ndarray, dt: float) -> "np.ndarray | None":
        """:meth:`step` at ``q`` computed from the controller's fast tick
        (:mod:`fps_qp.fast_tick`): its ``evaluation`` buffer, ``error`` (the target ``task``'s,
        an end-effector task of ``tasks``), each pair's ``link`` and the robot's ``support``,
        without the tick's objects. None (the default), or when ``error`` is not the error of
        the task the method's solve tracks: the controller builds the tick and calls
        :meth:`step`."""
        return None

    def tracker(self, n: int, tasks: "Sequence[Task]", limits: "Sequence[Limit]", task: "Task", dt: float,
                link: np.ndarray, support: np.ndarray):
        """For a run of ticks over ``dt`` in which nothing changes but the tasks' weights
        (:meth:`Controller.track <fps_qp.controller.Controller.track>`): an object whose
        ``step(q, error, evaluation)`` is :meth:`fused_step` followed by the controller's
        integration, in one compiled call, giving ``q_next`` or None (the controller then
        takes the tick itself), and whose ``finish()`` leaves :attr:`last_constraints` as
        those steps would. None (the default): the run calls :meth:`step` tick by tick."""
        return None

    def warm_up(self, tick: "Tick", tasks: "Sequence[Task]", limits: "Sequence[Limit]") -> None:
        """Compile or load whatever a first step would, without changing any state."""

    def before_solve(self, tick_index: int, target_index: int) -> None:
        """Called before each solve (``tick_index`` solves done so far, on target ``target_index``)."""

    def on_reached(self, tick_index: int, target_index: int) -> None:
        """Called on the tick target ``target_index`` is first reached."""

    def on_new_target(self) -> None:
        """Called when the controller is given a new target."""

    def reset(self) -> None:
        """Forget what earlier ticks left (a warm solver, a scheduler's state)."""
        self.last_constraints = None

    @property
    def weight_changes(self) -> "list[WeightChange] | None":
        """The weight changes so far, for a method that retunes weights; else None."""
        return None
