"""What a tick reads and returns: :class:`Evaluation` (one configuration's kinematics and
link-obstacle pairs) and :class:`Step` (the outcome of
:meth:`Controller.step <fps_qp.controller.Controller.step>`)."""

from __future__ import annotations

import math
from typing import Callable

import numpy as np

from .fast_tick import FastTick
from .geometry import ObstaclePairs
from .robot import KinematicState
from .task_space import TaskSpace
from .tasks.base import Tick

__all__ = ["Evaluation", "Step"]

_MEASURE = TaskSpace.measure   # as its module defined it (a test may swap it on the class)


class Evaluation:
    """Kinematics and link-obstacle pairs of one configuration (what a tick reads).

    From the fast tick (:mod:`fps_qp.fast_tick`) both sit in one buffer, and the state and
    pairs objects are built only when someone reads them: a tick of the built-in pieces
    builds neither.
    """

    __slots__ = ("q", "buffer", "_obstacles", "_fast", "_state", "_pairs", "_min_clearance", "_self_hit",
                 "_finite_q", "_error", "_tick")

    def __init__(self, state: KinematicState | None, pairs: ObstaclePairs | None, q: np.ndarray | None = None,
                 fast: FastTick | None = None, buffer: np.ndarray | None = None, obstacles: int = 0) -> None:
        self._state, self._pairs = state, pairs
        self.q = state.q if state is not None else q
        self._fast, self.buffer, self._obstacles = fast, buffer, obstacles
        self._min_clearance: float | None = math.nan    # NaN: not yet worked out
        #: The self-collision check's answer when the fast tick made it (faults.configuration_faults).
        self._self_hit: tuple[int, int] | None = None
        #: Known to be a finite configuration (the controller checked it).
        self._finite_q = False
        self._error: tuple[tuple, np.ndarray] | None = None    # ((task, its target serial), its error)
        self._tick: Tick | None = None

    @property
    def state(self) -> KinematicState:
        if self._state is None:
            self._state = self._fast.state_of(self.q, self.buffer, self._obstacles)
        return self._state

    @property
    def pairs(self) -> ObstaclePairs:
        if self._pairs is None:
            self._pairs = self._fast.pairs_of(self.buffer, self._obstacles)
        return self._pairs

    def tick(self, dt: float) -> Tick:
        """The :class:`~fps_qp.tasks.base.Tick` of this configuration over ``dt`` [s]."""
        tick = self._tick
        if tick is None or tick.dt != dt:
            tick = self._tick = Tick(self.state, self.pairs, dt)
        return tick

    def measure(self, space) -> np.ndarray:
        """``space.measure(state)`` (:meth:`~fps_qp.task_space.TaskSpace.measure`), from the
        buffer's tip for a planar or position space."""
        if self._state is None and type(space).measure is _MEASURE and "measure" not in getattr(space, "__dict__", ()) \
                and space.kind != "pose":
            return space.measure_tip(self._fast.tip(self.buffer))
        return space.measure(self.state)

    def tip_jacobian(self) -> np.ndarray:
        """The tip's linear Jacobian, shape (3, n), without building the state."""
        return self._state.tip_jacobian if self._state is not None else self._fast.tip_jacobian(self.buffer)

    @property
    def min_clearance_m(self) -> float | None:
        """Smallest link-obstacle clearance [m]; None without obstacles (worked out once)."""
        value = self._min_clearance
        if value is not None and value != value:    # NaN: not yet
            # np.minimum.reduce: ndarray.min without its Python wrapper (the same value)
            value = self._min_clearance = float(np.minimum.reduce(self.pairs.clearance)) if len(self.pairs) else None
        return value


class Step:
    """The outcome of one :meth:`Controller.step`.

    Attributes:
        qdot: Joint velocity [rad/s] (zero on a reached or faulted tick).
        q_next: ``q`` integrated over ``dt`` [rad]; ``q`` itself when nothing moved (the
            target is within tolerance, or a fault came before integrating).
        distance: The measure ``reached`` compares with the tolerance [m]: ``error_m``, or
            for a pose the larger of it and the angle scaled by the tolerances' ratio.
        min_clearance_m: Smallest link-obstacle clearance at ``q_next`` [m]; None without
            obstacles.
        reached: True on the tick the target is first within tolerance.
        fault: None, or ``(reason_code, reason)`` as in ``result.json``.
        moved: Whether ``q_next`` is a new configuration (a collision fault still moved).
    """

    __slots__ = ("qdot", "q_next", "distance", "min_clearance_m", "reached",
                 "fault", "moved", "_next", "_active", "_error", "_pose")

    def __init__(self, qdot: np.ndarray, q_next: np.ndarray, error: np.ndarray, distance: float,
                 next_evaluation: Evaluation, reached: bool = False, fault: tuple[str, str] | None = None,
                 moved: bool = False, active: Callable[[], tuple[str, ...]] | None = None,
                 pose: bool = False) -> None:
        self.qdot = qdot
        self.q_next = q_next
        self._error = error
        self._pose = pose
        self.distance = distance
        self._next = next_evaluation
        self.min_clearance_m = next_evaluation.min_clearance_m
        self.reached = reached
        self.fault = fault
        self.moved = moved
        self._active = active

    @property
    def error_m(self) -> float:
        """Position error to the target at ``q`` [m]."""
        position = self._error[:3] if self._pose else self._error
        return math.sqrt(float(position.dot(position)))

    @property
    def orientation_error_rad(self) -> float | None:
        """Rotation error at ``q`` for a pose task [rad], else None."""
        return math.sqrt(float(self._error[3:].dot(self._error[3:]))) if self._pose else None

    @property
    def next_state(self) -> KinematicState:
        """Kinematics at ``q_next`` (what the next tick reuses)."""
        return self._next.state

    def next_measure(self, space) -> np.ndarray:
        """``space.measure(self.next_state)``: the tip's task coordinates at ``q_next`` (what
        the offline loop records), without building the state where it can."""
        return self._next.measure(space)

    @property
    def active(self) -> tuple[str, ...]:
        """The hard constraints active at the solution, e.g. ``"joint4 upper"``,
        ``"joint4 velocity"``, ``"damper link6 obstacle2"`` (empty for the closed form);
        worked out on first access."""
        if callable(self._active):
            self._active = self._active()
        return self._active if self._active is not None else ()

    def __repr__(self) -> str:
        return (f"Step(error_m={self.error_m:.6g}, reached={self.reached}, fault={self.fault}, "
                f"min_clearance_m={self.min_clearance_m})")
