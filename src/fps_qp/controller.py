"""The per-tick IK API: :class:`Controller` turns a measured ``q`` into one step's ``qdot``.

Users of this field call IK once per control tick with a moving target (Pink's
``solve_ik``, mink, PlaCo). fps-qp's offline run (:func:`fps_qp.run`), its comparison
harness and the rig are clients of this one class::

    ctrl = fps_qp.Controller.from_config(fps_qp.load_config("experiments/case_study_2.yaml"))
    q = ctrl.q0
    ctrl.set_target([0.10, 0.15])
    for _ in range(500):
        step = ctrl.step(q, dt=0.01)
        if step.fault:
            break
        q = step.q_next

A tick evaluates the kinematics at ``q`` (reused when ``q`` is the last tick's
``q_next``), checks the target, asks the method for ``qdot`` (every task, limit and FPS
scheduler takes part), integrates, and checks the new configuration for collision. Faults
are returned in :attr:`Step.fault`, never raised. A task error the Jacobian cannot see (the
stretched arm, a target back along it: a saddle of the error) gets an escape step along
the error's direction of most negative curvature, for every method (:mod:`fps_qp.singular`).
"""

from __future__ import annotations

import math
import operator
from typing import TYPE_CHECKING, Callable, Sequence

import numpy as np

from .errors import NoSolutionFound
from .fast_tick import FastTick
from .faults import capsule_pairs, configuration_faults
from .geometry import ObstaclePairs, pair_index
from .limits.base import Limit, NonFiniteConstraints, active_constraints
from .methods.base import Method
from .robot import KinematicState, Robot
from .scene import Scene
from .singular import SingularEscape
from .step import Evaluation, Step
from .tasks.base import Task, Tick
from .tasks.primary import EndEffectorTask, end_effector_task

if TYPE_CHECKING:
    from .config import Config
    from .tracking import Track

__all__ = ["Controller", "Evaluation", "Step"]   # the last two from fps_qp.step


class Controller:
    """One IK tick at a time: tasks, limits and a method on one robot and scene.

    Args:
        robot: The arm.
        scene: Obstacles and the default target (``scene.goal``, ``scene.goal_orientation``).
        tasks: The weighted tasks; one must be an :class:`EndEffectorTask` (the target).
        limits: Hard constraints (for a method that ``uses_limits``).
        method: Computes ``qdot`` from the tasks and limits.
        q0: Start configuration [rad] (default the zero configuration clipped into the limits).
        tolerance: The target is reached within this distance [m].
        self_collision: Report two non-adjacent links crossing as a fault.
        obstacle_pairs: ``state -> ObstaclePairs`` (default: capsules of ``robot.link_radii``).

    Raises:
        ValueError: No end-effector task, or limits for a method that cannot honour them.
    """

    def __init__(self, robot: Robot, scene: Scene, tasks: Sequence[Task], limits: Sequence[Limit] = (),
                 method: Method | None = None, *, q0: np.ndarray | None = None, tolerance: float = 0.005,
                 self_collision: bool = True,
                 obstacle_pairs: Callable[[KinematicState], ObstaclePairs] | None = None) -> None:
        if method is None:
            from .methods.wln import WeightedLeastNorm
            method = WeightedLeastNorm()
        self.robot = robot
        self.scene = scene
        self.tasks = list(tasks)
        self.limits = list(limits)
        self.method = method
        if self.limits and not method.uses_limits:
            raise ValueError(f"method {method.name!r} ({method.solver_name}) cannot honour hard limits; "
                             "use a QP solver or no limits")
        self.target_task: EndEffectorTask = end_effector_task(self.tasks)
        self.q0 = np.clip(np.zeros(robot.n), robot.lower, robot.upper) if q0 is None else np.array(q0, dtype=float)
        if self.q0.shape != (robot.n,) or not np.all(np.isfinite(self.q0)):
            raise ValueError(f"q0: needs {robot.n} finite joint values, got {np.asarray(q0).tolist()}")
        self.tolerance = float(tolerance)
        self.self_collision = bool(self_collision)
        self.obstacle_pairs = obstacle_pairs or capsule_pairs(robot, scene)
        self._q_shape = (robot.n,)
        self._pose = self.target_task.space.kind == "pose"
        self._last_distance: tuple[np.ndarray, float, float] | None = None
        self.ticks = 0                 # solves so far
        self.targets_reached = 0
        self._reached = False
        #: For track's stall check: the closest distance to this target [m], the ticks on it
        #: until then, the ticks on it so far.
        self._closest = [math.inf, 0, 0]
        self._last: tuple[bytes, Evaluation] | None = None
        self.singular = SingularEscape()   # leaves a saddle of the task error (fps_qp.singular)
        self._fast: FastTick | None = None   # the compiled tick of these pieces (fps_qp.fast_tick)
        self._tracking = None   # the fused ticks of the last track() (fps_qp.tracking)
        self._warmed: tuple | None = None   # the pieces warm_up compiled the kernels of
        self._set_default_target()

    @classmethod
    def from_config(cls, config: "Config") -> "Controller":
        """The controller a config describes: its robot, scene, tasks, limits and method.

        Raises:
            ConfigError: Input that cannot run (bad URDF, joint count, start outside the
                limits, a setting the method cannot honour...).
        """
        from .build import build_controller

        return build_controller(config)

    # -- the contract ------------------------------------------------------------------
    @property
    def joint_names(self) -> list[str]:
        """Joint names, root to tip, as in the URDF."""
        return self.robot.joint_names

    @property
    def reads_feedforward(self) -> bool:
        """Whether the method or a task reads the target's feed-forward velocity (the
        ``velocity`` of :meth:`set_target`); a waypoint follower may skip it otherwise."""
        return self.method.reads_feedforward or any(task.reads_feedforward for task in self.tasks)

    @property
    def space(self):
        """The end-effector task's :class:`~fps_qp.task_space.TaskSpace`."""
        return self.target_task.space

    def set_target(self, position: Sequence[float], orientation: Sequence[float] | None = None,
                   velocity: Sequence[float] | None = None) -> None:
        """Track a new target in a straight line from wherever the arm is.

        Args:
            position: ``[x, y]`` for a planar task, ``[x, y, z]`` otherwise [m].
            orientation: Pose task only: quaternion ``(x, y, z, w)``; None keeps the current
                target orientation (the start's before any).
            velocity: Feed-forward velocity of the target [m/s] (CLIK uses it), as many
                values as the task has rows.

        Raises:
            ValueError: A size that does not fit the task, or a non-finite value.
        """
        space = self.space
        position = _finite_vector(position, len(space.rows), "position")
        if space.kind == "pose":
            if orientation is None:
                orientation = self.target_task.target[3:]
            quat = _finite_vector(orientation, 4, "orientation")
            norm = float(np.linalg.norm(quat))
            if norm == 0.0:
                raise ValueError("orientation: a quaternion of norm 0")
            target = np.concatenate([position, quat / norm if norm != 1.0 else quat])
        elif orientation is not None:
            raise ValueError(f"orientation is for a pose task (this one is {space.kind})")
        else:
            target = position
        feedforward = None if velocity is None else _finite_vector(velocity, space.dim, "velocity")
        self.target_task.set_target(target, feedforward)
        self._reached = False
        self._closest[:] = (math.inf, 0, 0)
        self.method.on_new_target()

    @staticmethod
    def _checked_dt(dt) -> float:
        if not (type(dt) is float or isinstance(dt, (int, float, np.floating, np.integer))) or not 0.0 < float(dt) < math.inf:
            raise ValueError(f"dt: must be a finite number of seconds > 0, got {dt!r}")
        return float(dt)

    def _checked_q(self, q) -> np.ndarray:
        if type(q) is np.ndarray and q.dtype == _FLOAT and q.shape == self._q_shape:
            return q            # already what asarray(...).reshape(-1) would give
        q = np.asarray(q, dtype=float).reshape(-1)
        if q.size != self.robot.n:
            raise ValueError(f"q: needs {self.robot.n} joint values ({', '.join(self.joint_names)}), got {q.size}")
        return q

    def step(self, q: np.ndarray, dt: float) -> Step:
        """One tick from the measured ``q`` [rad] over ``dt`` [s].

        Raises:
            ValueError: ``q`` of the wrong size, or ``dt`` not a finite number > 0 (a
                non-finite ``q`` is a ``non_finite`` fault, as a measurement can be).
        """
        q = self._checked_q(q)
        dt = self._checked_dt(dt)
        fast = self._fast_tick()
        here = self._measured(q, fast)
        if here is None:
            fault = ("non_finite", f"the measured configuration is not finite at iteration {self.ticks + 1}")
            return Step(np.zeros(self.robot.n), q.copy(), np.full(self.space.dim, np.nan), math.nan,
                        self.evaluate(self.q0), fault=fault, pose=self.space.kind == "pose")
        error = self._error_at(here)
        distance = self._distance_of(error)
        reached = self._arrived(distance)
        if not self._reached:
            self.method.before_solve(self.ticks, self.targets_reached)   # a reached target costs FPS nothing
        return self._solved_step(here, error, distance, reached, dt, fast)

    def set_waypoint(self, path: np.ndarray, waypoint: int, path_speed: float = 0.05) -> None:
        """:meth:`set_target` of row ``waypoint`` of ``path`` (shape (r, ``space.width``)),
        with the path's own velocity there (:meth:`~fps_qp.task_space.TaskSpace.feedforward`)
        when a method or task reads it."""
        from .tracking import set_waypoint

        set_waypoint(self, path, waypoint, path_speed, self.reads_feedforward)

    def track(self, q: np.ndarray, dt: float, max_ticks: int, *, deadline: float = math.inf, stall_ticks: int = 0,
              path: np.ndarray | None = None, waypoint: int = 0, path_speed: float = 0.05,
              measures: bool = True) -> "Track":
        """Tick (:meth:`step`'s ticks, bit for bit) from ``q`` toward the target until it is
        within tolerance, a fault, at most ``max_ticks`` ticks, ``time.perf_counter()`` at or
        past ``deadline``, or ``stall_ticks`` ticks of ``track`` (0: never) not 1 um closer
        than the closest since the target was set; with a ``path`` whose row ``waypoint`` is
        the target (:meth:`set_waypoint`), go on with each next row when it is reached.
        Returns a :class:`~fps_qp.tracking.Track` (where it stopped, why, and each tick's
        ``q_next``, clearance and, when ``measures``, the measure ``trajectory.csv`` records);
        with the built-in pieces a tick is two compiled calls around Pinocchio's pass
        (:mod:`fps_qp.tracking`)."""
        from .tracking import track

        return track(self, q, dt, max_ticks, deadline, stall_ticks, path, waypoint, path_speed, measures)

    def _solved_step(self, here: Evaluation, error: np.ndarray, distance: float, reached: bool, dt: float,
                     fast: FastTick) -> Step:
        """The rest of :meth:`step` once the method was told of the solve: the solve, the
        integration, the evaluation at ``q_next`` and its collision check."""
        pose = self._pose
        qdot, fault = self._solve(here, dt, error, fast)
        if fault is None:
            q_next = None
            if fast.advances:   # one kernel when nothing is special, else the general path decides
                q_next = fast.advance(here.q, qdot, dt, here.tip_jacobian(), error, distance > self.tolerance)
            if q_next is None:
                fault, qdot, q_next = self._advance(here.tick(dt), qdot, error, distance)
        if fault is not None:
            return Step(np.zeros(self.robot.n), here.q.copy(), error, distance, here, reached, fault, pose=pose)
        self.ticks += 1
        there = self._evaluated(q_next, fast)
        there._finite_q = True
        fault = self._faults_at(there)
        if fault is not None:
            fault = (fault[0], f"{fault[1]} at iteration {self.ticks}")
        return Step(qdot, q_next, error, distance, there, reached, fault, True, self._active_of(here, dt, qdot), pose)

    def _faults_at(self, here: Evaluation) -> tuple[str, str] | None:
        """:func:`~fps_qp.faults.configuration_faults` at ``here``, answered at once when the
        fast tick found it clear (no obstacle reached, no links crossing)."""
        hit, clearance, fast = here._self_hit, here._min_clearance, here._fast
        if fast is not None and (clearance is None or clearance >= 0) and \
                (hit[0] < 0 if hit is not None else not (self.self_collision and fast.checks_self)):
            return None
        return configuration_faults(self.robot, here.state, here.pairs, self.self_collision, here.min_clearance_m,
                                    hit)

    def _advance(self, tick: Tick, qdot: np.ndarray, error: np.ndarray,
                 distance: float) -> tuple[tuple[str, str] | None, np.ndarray, np.ndarray | None]:
        """``(fault, qdot, q_next)`` after the solve: ``qdot`` finite, the singular escape
        when the target is not within tolerance, the integration, ``q_next`` finite."""
        if not _finite(qdot):
            return ("non_finite", f"the joint velocity is not finite at iteration {self.ticks + 1}"), qdot, None
        if distance > self.tolerance:
            qdot = self.singular.resolve(self, tick, qdot, error)
        q_next = self.robot.integrate(tick.state.q, qdot, tick.dt)
        if not _finite(q_next):
            return ("non_finite", f"the configuration is not finite at iteration {self.ticks + 1}"), qdot, None
        return None, qdot, q_next

    def target_reached(self, q: np.ndarray) -> bool:
        """Whether ``q`` is within tolerance of the target for the first time since it was set.

        The first time, the method is told (FPS changes its weights "for fast" then); a
        waypoint follower calls this before :meth:`step` and moves on without solving.
        """
        return self._arrived(self.distance(q))

    def _arrived(self, distance: float) -> bool:
        """:meth:`target_reached` for a known ``distance`` [m] at the current configuration."""
        if self._reached or distance > self.tolerance:
            return False
        self._reached = True
        self.method.on_reached(self.ticks, self.targets_reached)
        self.targets_reached += 1
        return True

    def reset(self) -> None:
        """Back to the state after construction: counters, the method's own state (FPS scale,
        task weights, the warm solver), the kinematics cache and the default target."""
        self.ticks = 0
        self.targets_reached = 0
        self._last = None
        self._closest[:] = (math.inf, 0, 0)
        for task in self.tasks:
            task.weight = task.base_weight
        self.method.reset()
        self.singular.reset()
        self._set_default_target()

    # -- helpers the loop and the runner use -------------------------------------------
    def evaluate(self, q: np.ndarray) -> Evaluation:
        """Kinematics and pairs at ``q``, reused when ``q`` is the last evaluated one."""
        q = q if type(q) is np.ndarray and q.dtype == _FLOAT else np.asarray(q, dtype=float)
        return self._evaluated(q)

    def _evaluated(self, q: np.ndarray, fast: FastTick | None = None) -> Evaluation:
        """:meth:`evaluate` of a float array ``q``, through the fast tick's kernel when it applies."""
        key = q.tobytes()
        last = self._last
        # Compared by value (bit for bit), never by identity: a caller may refill its q buffer in place.
        if last is not None and key == last[0]:
            return last[1]
        fast = fast or self._fast_tick()
        if fast.evaluates:
            q = q.copy()     # the evaluation's own: the caller may write to its array
            buffer, obstacles, smallest, hit = fast.evaluate(q, self.self_collision)
            evaluation = Evaluation(None, None, q, fast, buffer, obstacles)
            evaluation._min_clearance = smallest
            evaluation._self_hit = hit
        else:
            state = self.robot.state(q)
            evaluation = Evaluation(state, self.obstacle_pairs(state))
        self._last = (key, evaluation)
        return evaluation

    def _measured(self, q: np.ndarray, fast: FastTick) -> Evaluation | None:
        """:meth:`evaluate` of a measured ``q``, or None when it is not finite (then nothing
        is evaluated); a ``q`` known to be finite (the last ``q_next``) is not summed again."""
        last = self._last
        if last is not None and last[1]._finite_q and q.tobytes() == last[0]:
            return last[1]
        if not _finite(q):
            return None
        here = self._evaluated(q, fast)
        here._finite_q = True
        return here

    def _fast_tick(self) -> FastTick:
        """The compiled tick of the controller's present robot, pairs, task and escape."""
        fast = self._fast
        if fast is None or not fast.fits(self):
            fast = self._fast = FastTick(self.robot, self.obstacle_pairs, self.target_task, self.singular)
        return fast

    def distance(self, q: np.ndarray) -> float:
        """The distance from ``q`` to the target that ``reached`` compares with the tolerance [m]."""
        return self._distance_of(self._error_at(self.evaluate(q)))

    def _error_at(self, here: Evaluation) -> np.ndarray:
        """The target task's error at ``here``, once per evaluation and target; from the fast
        tick's buffer for the built-in task of a planar or position space."""
        task = self.target_task
        cached = here._error
        if cached is not None and cached[0] is task and cached[1] == task.target_serial and cached[2] is task.target:
            return cached[3]
        fast = here._fast
        if here._state is None and task.target is not None and fast.reads_tip_error(self):
            error = task.space.tip_error(fast.tip(here.buffer), task.target)
        else:
            error = task.error(here.state)
        here._error = (task, task.target_serial, task.target, error)
        return error

    def _distance_of(self, error: np.ndarray) -> float:
        """``space.distance(error, tolerance)``, once per error array (the loop asks before
        each tick, and the tick again)."""
        cached = self._last_distance
        if cached is not None and cached[0] is error and cached[1] == self.tolerance:
            return cached[2]
        distance = self.space.distance(error, self.tolerance)
        self._last_distance = (error, self.tolerance, distance)
        return distance

    def fault_at(self, q: np.ndarray) -> tuple[str, str] | None:
        """``(reason_code, reason)`` if the configuration collides, else None."""
        return self._faults_at(self.evaluate(q))

    def warm_up(self, q: np.ndarray, dt: float) -> None:
        """Compile or load every kernel a tick runs, without changing any state, so that a
        machine's first run does not time numba's compilation as IK work (once for the same
        pieces and ``dt``)."""
        pieces = (float(dt), self.self_collision, self.robot, self.method, self.obstacle_pairs, self.scene.obstacles,
                  *self.tasks, *self.limits)
        warmed = self._warmed
        if warmed and warmed[:2] == pieces[:2] and len(warmed) == len(pieces) and \
                all(map(operator.is_, warmed[2:], pieces[2:])):
            return
        here = self.evaluate(q)
        tick = here.tick(float(dt))
        self.method.warm_up(tick, self.tasks, self.limits)
        self.singular.warm_up(self, tick)
        fast = self._fast_tick()
        if fast.advances:
            error = self._error_at(here)
            fast.advance(here.q, np.zeros(self.robot.n), tick.dt, here.tip_jacobian(), error, True)
            if here.buffer is not None:   # the fused solve from the buffer, its outcome dropped
                from .tracking import warm_up as warm_track

                kept = self.method.last_constraints
                try:
                    self._fused_step(here, error, tick.dt)
                    warm_track(self, here, error, tick.dt)     # and Controller.track's
                except (ArithmeticError, ValueError, NoSolutionFound):   # the first tick reports it
                    pass
                self.method.last_constraints = kept
        self.fault_at(q)
        self._warmed = pieces     # once it went through

    # -- internals ---------------------------------------------------------------------
    def _set_default_target(self) -> None:
        """``scene.goal`` (and ``scene.goal_orientation``, else the start's, for a pose)."""
        space = self.space
        goal = _finite_vector(self.scene.goal, len(space.rows), "scene.goal")
        if space.kind == "pose":
            orientation = self.scene.goal_orientation
            if orientation is None:
                orientation = space.measure(self.evaluate(self.q0).state)[3:]
            self.target_task.set_target(np.concatenate([goal, orientation]))
        else:
            self.target_task.set_target(goal)

    def _solve(self, here: Evaluation, dt: float, error: np.ndarray,
               fast: FastTick) -> tuple[np.ndarray, tuple[str, str] | None]:
        """``(qdot, fault)`` at ``here`` over ``dt``: the method's fused step from the fast
        tick's buffer when it has one, else its :meth:`~fps_qp.methods.base.Method.step`;
        numerical failures of the method become ``solver_failed``."""
        n = self.robot.n
        try:
            qdot = None
            if here._state is None and here._fast is fast and fast.advances:   # the built-in task: ``error`` is its own
                qdot = self._fused_step(here, error, dt)
            if qdot is None:
                qdot = self.method.step(here.tick(dt), self.tasks, self.limits)
            if type(qdot) is not np.ndarray or qdot.dtype != _FLOAT:
                qdot = np.asarray(qdot, dtype=float)
        except NoSolutionFound as err:
            from .infeasibility import explain_infeasibility

            try:
                why = explain_infeasibility(self.limits, here.tick(dt))     # which hard constraints conflict
            except (ValueError, ArithmeticError, ImportError):     # an explanation never costs the fault
                why = None
            return np.zeros(n), ("solver_failed", f"at iteration {self.ticks + 1}: {err}" + (f"; {why}" if why else ""))
        except NonFiniteConstraints as err:     # a backend would drop a NaN row silently
            return np.zeros(n), ("non_finite", f"at iteration {self.ticks + 1}: {err}")
        except (np.linalg.LinAlgError, ArithmeticError) as err:
            err = NoSolutionFound(self.method.solver_name, f"{type(err).__name__}: {err}")
            return np.zeros(n), ("solver_failed", f"at iteration {self.ticks + 1}: {err}")
        if qdot.shape != self._q_shape:
            err = NoSolutionFound(self.method.solver_name,
                                  f"the joint velocity has shape {qdot.shape}, expected ({n},)")
            return np.zeros(n), ("solver_failed", f"at iteration {self.ticks + 1}: {err}")
        return qdot, None    # its finite check comes with the integration (_advance, or the fast tick)

    def _fused_step(self, here: Evaluation, error: np.ndarray, dt: float) -> np.ndarray | None:
        """The method's :meth:`~fps_qp.methods.base.Method.fused_step` from ``here``'s buffer,
        with the target task's ``error`` there."""
        n = self.robot.n
        return self.method.fused_step(n, self.tasks, self.limits, self.target_task, error, here.q, here.buffer,
                                      pair_index(n, here._obstacles)[0], self.robot._support, dt)

    def _active_of(self, here: Evaluation, dt: float, qdot: np.ndarray) -> Callable[[], tuple[str, ...]] | None:
        """The ``active`` names of this solve, worked out only if someone asks."""
        constraints = self.method.last_constraints
        if constraints is None or not self.limits:
            return None
        limits, qdot = list(self.limits), qdot.copy()
        return lambda: active_constraints(limits, here.tick(dt), constraints, qdot)


_FLOAT = np.dtype(float)


def _finite(vector: np.ndarray) -> bool:
    """Every value finite (a NaN or an infinity makes the sum non-finite; one C loop, without
    ``ndarray.sum``'s Python wrapper)."""
    return math.isfinite(_add_reduce(vector))


_add_reduce = np.add.reduce


def _finite_vector(value: Sequence[float], size: int, name: str) -> np.ndarray:
    vector = np.array(value, dtype=float)
    if vector.ndim != 1:
        vector = vector.reshape(-1)
    if vector.size != size:
        raise ValueError(f"{name}: needs {size} values, got {vector.size}")
    # A finite sum has finite terms; a sum that is not may be finite values overflowing, so
    # then ask again of vector * 0 (0 for every finite value, NaN else).
    if not math.isfinite(_add_reduce(vector)) and not math.isfinite(_add_reduce(vector * 0.0)):
        raise ValueError(f"{name}: must be finite, got {vector.tolist()}")
    return vector
