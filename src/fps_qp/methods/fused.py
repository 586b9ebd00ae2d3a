"""Eq. (19)'s QP for the built-in tasks and limits, assembled and solved in one compiled call.

:meth:`WeightedLeastNorm.step <fps_qp.methods.wln.WeightedLeastNorm.step>` adds the tasks'
terms one by one, gathers the limits' boxes and rows, and calls the warm solver: with four
tasks and a box that is a dozen Python calls and two dozen small numpy operations per tick,
most of a 3-D step. When every task and limit is one of the built-in classes below (not a
subclass: its kernel is known), :class:`FusedQp` runs the same kernels in one call: each
task's term (``primary_terms``, ``obstacle_terms``, ``joint_limit_terms``,
``damping_terms``), each limit's box or rows (``position_bounds``, the damper's rule on
``rows_kernel``), the boxes folded as :func:`~fps_qp.limits.base.gather_constraints` folds
them, then DAQP's C solver (:mod:`~fps_qp.methods.daqp_direct`) or, in closed form, the
LAPACK kernel of :mod:`~fps_qp.methods.closed_form`: the same operations in the same order,
so the step is the general path's bit for bit (``tests/core/test_fused.py``). A task of
one's own, a pose task, the self-collision pairs or another backend take the general path.

The constraints of the solve (``Step.active``, the singular escape) are built from the
call's buffer only when someone reads them (:class:`FusedConstraints`).
"""

from __future__ import annotations

import operator

import numpy as np

from ..compiled import COMPILED, interpreted, jit
from ..fast_tick import evaluation_views
from ..geometry import rows_kernel
from ..limits.base import Bounds, QpConstraints, fold_box
from ..limits.dampers import ObstacleDamper, damper_bounds
from ..limits.joints import JointPositionLimit, JointVelocityLimit, position_bounds
from ..tasks.damping import DampingTask, damping_terms
from ..tasks.joint_limits import JointLimitTask, joint_limit_terms
from ..tasks.obstacles import ObstacleTask, obstacle_terms
from ..tasks.primary import EndEffectorTask, commanded_kernel, primary_terms
from .closed_form import closed_form_kernel, lapack, raise_for
from .daqp_direct import daqp_kernel

__all__ = ["FusedConstraints", "FusedQp"]

PRIMARY, OBSTACLE, JOINT_LIMIT, DAMPING = 0, 1, 2, 3
TASK_KINDS = {EndEffectorTask: PRIMARY, ObstacleTask: OBSTACLE, JointLimitTask: JOINT_LIMIT, DampingTask: DAMPING}
POSITION, VELOCITY, DAMPER = 0, 1, 2
LIMIT_KINDS = {JointPositionLimit: POSITION, JointVelocityLimit: VELOCITY, ObstacleDamper: DAMPER}

#: The kernel's answer when a bound or row is not finite: the general path then raises
#: :class:`~fps_qp.limits.base.NonFiniteConstraints` with the limit's name.
NON_FINITE = -1_000_000

# fparams: gain, max tip speed, obstacle influence, joint-limit margin, damper gain, safety
# distance, damper influence, dt_ref, damper speed.
_F_SIZE = 9


@jit
def _objective(kinds, weights, fparams, axes, jl_lower, jl_upper, tip_jac, jw, support, q, error,
               point, normal, link, clearance, H, c):  # pragma: no cover - compiled
    """Every task's term into ``H``, ``c`` (zeroed), in list order (assemble_objective)."""
    H[:, :] = 0.0
    c[:] = 0.0
    for k in range(kinds.size):
        kind, weight = kinds[k], weights[k]
        if kind == PRIMARY:
            xdot = commanded_kernel(error, fparams[0], fparams[1])
            primary_terms(tip_jac[:axes.size], axes, xdot, weight, H, c)
        elif kind == OBSTACLE:
            if clearance.size:
                obstacle_terms(jw, support, point, normal, link, clearance, weight, fparams[2], H)
        elif kind == JOINT_LIMIT:
            joint_limit_terms(q, jl_lower, jl_upper, fparams[3], weight, H)
        else:
            damping_terms(weight, H)


@jit
def _damper_rows(fparams, form, dt, jw, support, point, normal, link, clearance, G, h):  # pragma: no cover
    """ObstacleDamper's rows ``G qdot <= h`` for the pairs inside its influence; their count."""
    influence, safety = fparams[6], fparams[5]
    count = 0
    for p in range(clearance.size):
        if clearance[p] < influence:
            count += 1
    index = np.empty(count, dtype=np.int64)
    k = 0
    for p in range(clearance.size):
        if clearance[p] < influence:
            index[k] = p
            k += 1
    rows_kernel(jw, point, normal, link, index, support, G[:count])
    damper_bounds(clearance[index], safety, influence, fparams[4], fparams[7], fparams[8], form == 1, dt, h[:count])
    return count


@jit
def _constraints(limit_kinds, fparams, form, lower, upper, max_speed, dt, jw, support, q, point, normal, link,
                 clearance, boxes, lb, ub, G, h):  # pragma: no cover - compiled
    """Every limit's box or rows, the boxes folded in list order (gather_constraints):
    ``(has a box, rows, plain)``; not ``plain`` when a bound is NaN or a row holds a value
    that is not finite or near the float range (gather_constraints' sums then decide)."""
    n = q.size
    has_box = False
    rows = 0
    for k in range(limit_kinds.size):
        kind = limit_kinds[k]
        if kind == DAMPER:
            if clearance.size:
                rows = _damper_rows(fparams, form, dt, jw, support, point, normal, link, clearance, G, h)
            continue
        box_lb, box_ub = boxes[k, 0], boxes[k, 1]
        if kind == POSITION:
            position_bounds(lower, upper, q, dt, box_lb, box_ub)
        else:
            for i in range(n):
                box_lb[i] = -max_speed[i]
                box_ub[i] = max_speed[i]
        if not has_box:
            lb[:] = box_lb
            ub[:] = box_ub
            has_box = True
        else:
            fold_box(lb, ub, box_lb, box_ub)
    plain = True
    if has_box:
        for i in range(n):
            plain = plain and lb[i] == lb[i] and ub[i] == ub[i]
    for r in range(rows):
        plain = plain and abs(h[r]) < 1e300
        for j in range(n):
            plain = plain and abs(G[r, j]) < 1e300
    return has_box, rows, plain


@jit
def buffer_offsets(n, limits, pairs):  # pragma: no cover - compiled
    """Where :func:`fused_qp_kernel`'s ``out`` holds each part: H (n x n) from 0, then c, the
    folded lb and ub, each limit's box (limits x 2 x n), G (pairs x n), h (pairs) and DAQP's
    work space; the last value is the size of ``out``."""
    c = n * n
    lb = c + n
    ub = lb + n
    boxes = ub + n
    G = boxes + 2 * n * limits
    h = G + pairs * n
    work = h + pairs
    m = (n if limits else 0) + pairs
    return c, lb, ub, boxes, G, h, work, work + n + 3 * m


_offsets = interpreted(buffer_offsets)   # the same function, for the Python side without a call into numba


@jit
def fused_qp_kernel(kinds, weights, fparams, form, axes, limit_kinds, arrays, tip_jac, jw, support, q, error,
                    point, normal, link, clearance, dt, out, x, sense, blocks,
                    settings, quadprog):  # pragma: no cover - compiled
    """Assemble Eq. (19) and solve it with DAQP: ``(exit flag, inequality rows)``.

    ``out`` holds, in order: H (n x n), c, the folded lb and ub, each limit's box (L x 2 x n),
    G (p x n, p = pairs), h (p), and DAQP's work space; ``x`` receives the answer. The exit flag
    is :data:`NON_FINITE` when a bound or row is not plain (nothing is solved then; the
    general path decides). ``arrays``: the joint-limit task's bounds, the position limit's
    bounds and the speed limit (the objects' own arrays, read each call).
    """
    jl_lower, jl_upper, lower, upper, max_speed = arrays
    n = q.size
    L = limit_kinds.size
    p = clearance.size
    at_c, at_lb, at_ub, at_boxes, at_G, at_h, at_work, _ = buffer_offsets(n, L, p)
    H = out[:at_c].reshape((n, n))
    c = out[at_c:at_lb]
    lb = out[at_lb:at_ub]
    ub = out[at_ub:at_boxes]
    boxes = out[at_boxes:at_G].reshape((L, 2, n))
    G = out[at_G:at_h].reshape((p, n))
    h = out[at_h:at_work]
    work = out[at_work:]
    _objective(kinds, weights, fparams, axes, jl_lower, jl_upper, tip_jac, jw, support, q, error,
               point, normal, link, clearance, H, c)
    has_box, rows, plain = _constraints(limit_kinds, fparams, form, lower, upper, max_speed, dt, jw, support, q,
                                        point, normal, link, clearance, boxes, lb, ub, G, h)
    if not plain:
        return NON_FINITE, rows
    ms = n if has_box else 0
    flag = daqp_kernel(quadprog, H, c, G[:rows], h[:rows], lb[:ms], ub[:ms], x, work, sense[:ms + rows],
                       blocks, blocks.view(np.int32), settings)
    return flag, rows


@jit
def fused_closed_form_kernel(kinds, weights, fparams, axes, arrays, tip_jac, jw, support, q, error,
                             point, normal, link, clearance, H, c, x, work, ints, uplo, potrf,
                             gesv):  # pragma: no cover - compiled
    """Assemble Eq. (19) and solve it in closed form, Eq. (22): :func:`closed_form_kernel`'s status."""
    _objective(kinds, weights, fparams, axes, arrays[0], arrays[1], tip_jac, jw, support, q, error,
               point, normal, link, clearance, H, c)
    return closed_form_kernel(H, c, x, work, ints, uplo, potrf, gesv)


@jit
def fused_qp_buffer_kernel(kinds, weights, fparams, form, axes, limit_kinds, arrays, support, q, error, link,
                           evaluation, dt, out, x, sense, blocks, settings, quadprog):  # pragma: no cover - compiled
    """:func:`fused_qp_kernel` on the state and pairs of a fast tick's ``evaluation`` buffer
    (:func:`~fps_qp.fast_tick.evaluation_views`)."""
    jw, _, _, _, tip_jac, point, normal, clearance = evaluation_views(evaluation, q.size, link.size)
    return fused_qp_kernel(kinds, weights, fparams, form, axes, limit_kinds, arrays, tip_jac, jw, support, q, error,
                           point, normal, link, clearance, dt, out, x, sense, blocks, settings, quadprog)


@jit
def fused_closed_form_buffer_kernel(kinds, weights, fparams, axes, arrays, support, q, error, link, evaluation, H, c,
                                    x, work, ints, uplo, potrf, gesv):  # pragma: no cover - compiled
    """:func:`fused_closed_form_kernel` on the state and pairs of a fast tick's ``evaluation`` buffer."""
    jw, _, _, _, tip_jac, point, normal, clearance = evaluation_views(evaluation, q.size, link.size)
    return fused_closed_form_kernel(kinds, weights, fparams, axes, arrays, tip_jac, jw, support, q, error, point,
                                    normal, link, clearance, H, c, x, work, ints, uplo, potrf, gesv)


def _plain_vector(array, n: int) -> bool:
    """A C-ordered float64 array of shape (n,): what the kernel indexes without checks."""
    return type(array) is np.ndarray and array.shape == (n,) and array.dtype == np.float64 and \
        array.flags.c_contiguous


class FusedConstraints:
    """The constraints of one fused solve, read as :class:`~fps_qp.limits.base.QpConstraints`
    is (``lb``, ``ub``, ``G``, ``h``, ``boxes``, ``row_owner``), built from the call's buffer
    on first read: most ticks never ask."""

    __slots__ = ("_out", "_n", "_kinds", "_pairs", "_rows", "_damper", "_built")

    def __init__(self, out: np.ndarray, n: int, limit_kinds: np.ndarray, pairs: int, rows: int,
                 damper: int) -> None:
        self._out, self._n, self._kinds, self._pairs, self._rows, self._damper = out, n, limit_kinds, pairs, rows, damper
        self._built: QpConstraints | None = None

    def constraints(self) -> QpConstraints:
        """The same :class:`QpConstraints` that ``gather_constraints`` returns."""
        if self._built is None:
            out, n, kinds, rows = self._out, self._n, self._kinds, self._rows
            _, at_lb, at_ub, at_boxes, at_G, at_h, _, _ = _offsets(n, kinds.size, self._pairs)
            boxes = [(k, Bounds(out[at_boxes + 2 * n * k:at_boxes + 2 * n * k + n],
                                out[at_boxes + 2 * n * k + n:at_boxes + 2 * n * (k + 1)]))
                     for k in range(kinds.size) if kinds[k] != DAMPER]
            lb, ub = (out[at_lb:at_ub], out[at_ub:at_boxes]) if boxes else (None, None)
            G = out[at_G:at_G + rows * n].reshape(rows, n) if rows else None
            h = out[at_h:at_h + rows] if rows else None
            self._built = QpConstraints(lb, ub, G, h, boxes, [self._damper] * rows)
        return self._built

    lb = property(lambda self: self.constraints().lb)
    ub = property(lambda self: self.constraints().ub)
    G = property(lambda self: self.constraints().G)
    h = property(lambda self: self.constraints().h)
    boxes = property(lambda self: self.constraints().boxes)
    row_owner = property(lambda self: self.constraints().row_owner)


class FusedQp:
    """:func:`fused_qp_kernel` (DAQP) or :func:`fused_closed_form_kernel` for one list of
    built-in tasks and limits (see the module).

    Build it with :meth:`of`, which says None for a list it cannot take. The tasks' and
    limits' scalar settings and the weights are read every tick, their arrays as they are
    then; :meth:`fits` says whether the lists, the arrays, the task's axes and space and the
    joint count are still those it was built for.
    """

    NON_FINITE = NON_FINITE

    def __init__(self, tasks, limits, direct, n: int) -> None:
        self.tasks, self.limits, self._direct, self.n = tuple(tasks), tuple(limits), direct, n
        self._lapack = lapack() if direct is None else None
        self.kinds = np.array([TASK_KINDS[type(t)] for t in tasks], dtype=np.int64)
        self.limit_kinds = np.array([LIMIT_KINDS[type(limit)] for limit in limits], dtype=np.int64)
        #: The end-effector task whose error the solve reads.
        self.primary = next(t for t in tasks if type(t) is EndEffectorTask)
        self._axes, self._space = self.primary.axes, self.primary.space
        self._obstacle = next((t for t in tasks if type(t) is ObstacleTask), None)
        self._joint_limit = next((t for t in tasks if type(t) is JointLimitTask), None)
        self._damper_index = next((k for k, limit in enumerate(limits) if type(limit) is ObstacleDamper), -1)
        self._damper = limits[self._damper_index] if self._damper_index >= 0 else None
        self._position = next((limit for limit in limits if type(limit) is JointPositionLimit), None)
        self._velocity = next((limit for limit in limits if type(limit) is JointVelocityLimit), None)
        self._sources = self._array_sources()
        unused = np.zeros(n)
        #: What the kernel reads of the tasks' and limits' arrays: the objects' own arrays (a
        #: change in place is seen at the next tick; a new array makes a new plan).
        self.arrays = tuple(unused if a is None else a for a in self._sources)
        self.weights = np.empty(len(tasks))
        self.fparams = np.zeros(_F_SIZE)
        self._sizes: dict[int, tuple[int, int]] = {}   # out's size and the rows per pair count

    @classmethod
    def of(cls, tasks, limits, direct, n: int, closed_form: bool = False) -> "FusedQp | None":
        """A fused solve of these tasks and limits, or None when one is not a built-in the
        kernel knows (a subclass, a pose task), or two share a kind; through ``direct``
        (DAQP's C solver), or in closed form (no limits then), or None when neither applies."""
        if not tasks or (closed_form and limits) or (not closed_form and direct is None) or not COMPILED:
            return None
        kinds = [TASK_KINDS.get(type(t)) for t in tasks]
        limit_kinds = [LIMIT_KINDS.get(type(limit)) for limit in limits]
        if None in kinds or None in limit_kinds or len(set(kinds)) < len(kinds) or \
                len(set(limit_kinds)) < len(limit_kinds) or PRIMARY not in kinds:
            return None
        primary = tasks[kinds.index(PRIMARY)]
        if primary.space.kind == "pose" or primary.axes.size != len(primary.space.rows):
            return None
        fused = cls(tasks, limits, None if closed_form else direct, n)
        if not all(_plain_vector(a, n) for a in fused.arrays) or not _plain_vector(primary.axes, primary.axes.size):
            return None     # limits to broadcast, another dtype: numpy's rules, the general path
        return fused

    def _array_sources(self) -> tuple:
        """The arrays the kernel reads: joint-limit task bounds, position limit bounds,
        speed limit (None where there is no such task or limit)."""
        jl, pos, vel = self._joint_limit, self._position, self._velocity
        return (None if jl is None else jl.lower, None if jl is None else jl.upper,
                None if pos is None else pos.lower, None if pos is None else pos.upper,
                None if vel is None else vel.max_speed)

    def fits(self, tasks, limits, n: int) -> bool:
        """Whether this is still the solve of ``tasks`` and ``limits`` for ``n`` joints (the
        same objects, the same arrays, the same task axes and space). A tuple compares its
        items by identity first, so the first two tests never call a task's ``==``; the arrays
        are compared by identity only."""
        primary = self.primary
        return (n == self.n and tuple(tasks) == self.tasks and tuple(limits) == self.limits
                and primary.axes is self._axes and primary.space is self._space
                and all(map(operator.is_, self._array_sources(), self._sources)))

    def _refresh(self, dt: float) -> int:
        """Read the tasks' weights and the scalar settings for a tick of ``dt`` [s]; the
        damper's form (1 for neo)."""
        weights, f = self.weights, self.fparams
        for k, task in enumerate(self.tasks):
            weights[k] = task.weight
        primary = self.primary
        f[0], f[1] = primary.gain_at(dt), primary.max_tip_speed
        if self._obstacle is not None:
            f[2] = self._obstacle.influence
        if self._joint_limit is not None:
            f[3] = self._joint_limit.margin
        damper = self._damper
        if damper is None:
            return 0
        f[4], f[5], f[6], f[7], f[8] = damper.gain, damper.safety_distance, damper.influence, damper.dt_ref, damper.speed
        return 1 if damper.form == "neo" else 0

    def _qp_buffers(self, pairs: int) -> tuple:
        """``(out, x, sense)`` of a DAQP solve with ``pairs`` link-obstacle pairs (new arrays:
        the constraints of a solve are read from ``out`` later, when someone asks)."""
        sizes = self._sizes.get(pairs)
        if sizes is None:
            n, L = self.n, self.limit_kinds.size
            sizes = self._sizes[pairs] = (int(_offsets(n, L, pairs)[-1]), (n if L else 0) + pairs)
        return np.empty(sizes[0]), np.empty(self.n), self._direct.sense(sizes[1])

    def solve(self, tick) -> tuple[np.ndarray, int, FusedConstraints | None]:
        """``(qdot, exit flag, constraints)`` of this tick (the flag is DAQP's, or
        :data:`NON_FINITE`)."""
        state, pairs = tick.state, tick.pairs
        form = self._refresh(tick.dt)
        primary = self.primary
        link = pairs.link if pairs.link.dtype == np.int64 else pairs.link.astype(np.int64)
        if self._direct is None:
            return self._solve_closed_form(state, pairs, link)
        p = len(pairs)
        out, x, sense = self._qp_buffers(p)
        direct = self._direct
        flag, rows = fused_qp_kernel(self.kinds, self.weights, self.fparams, form, primary.axes, self.limit_kinds,
                                     self.arrays, state.tip_jacobian, state.jacobian_world, state.support, state.q,
                                     primary.error(state), pairs.point, pairs.normal, link, pairs.clearance,
                                     float(tick.dt), out, x, sense, direct.blocks, direct.settings_address,
                                     direct.address)
        return x, int(flag), self._constraints_of(out, p, rows)

    def solve_buffer(self, q: np.ndarray, error: np.ndarray, evaluation: np.ndarray, link: np.ndarray,
                     support: np.ndarray, dt: float) -> tuple[np.ndarray, int, FusedConstraints | None]:
        """:meth:`solve` of the state and pairs in a fast tick's ``evaluation`` buffer
        (:func:`~fps_qp.fast_tick.evaluation_views`; ``link``: each pair's link, int64;
        ``support``: the robot's), with the task's ``error`` there: the same kernels, no
        state or pairs objects."""
        form = self._refresh(dt)
        primary = self.primary
        if self._direct is None:
            work = self._closed_form_work()
            status = fused_closed_form_buffer_kernel(self.kinds, self.weights, self.fparams, primary.axes, self.arrays,
                                                     support, q, error, link, evaluation, *work)
            return _closed_form_answer(status, work[2])
        p = link.size
        out, x, sense = self._qp_buffers(p)
        direct = self._direct
        flag, rows = fused_qp_buffer_kernel(self.kinds, self.weights, self.fparams, form, primary.axes,
                                            self.limit_kinds, self.arrays, support, q, error, link, evaluation,
                                            dt, out, x, sense, direct.blocks, direct.settings_address, direct.address)
        return x, int(flag), self._constraints_of(out, p, rows)

    def _constraints_of(self, out: np.ndarray, pairs: int, rows: int) -> FusedConstraints | None:
        return FusedConstraints(out, self.n, self.limit_kinds, pairs, rows, self._damper_index) \
            if self.limit_kinds.size else None

    def _solve_closed_form(self, state, pairs, link) -> tuple[np.ndarray, int, None]:
        """:meth:`solve` in closed form (no limits): ``(qdot, 1, None)``, or it raises."""
        work = self._closed_form_work()
        status = fused_closed_form_kernel(self.kinds, self.weights, self.fparams, self.primary.axes, self.arrays,
                                          state.tip_jacobian, state.jacobian_world, state.support, state.q,
                                          self.primary.error(state), pairs.point, pairs.normal, link,
                                          pairs.clearance, *work)
        return _closed_form_answer(status, work[2])

    def _closed_form_work(self) -> tuple:
        """The closed-form kernel's last arguments: new ``H``, ``c``, ``x`` and LAPACK's work
        arrays, then ``uplo`` and the ``dpotrf``/``dgesv`` addresses."""
        n = self.n
        potrf, gesv, uplo = self._lapack
        return (np.empty((n, n)), np.empty(n), np.empty(n), np.empty(2 * n * n), np.zeros(n + 5, dtype=np.int32),
                uplo, potrf, gesv)


def _closed_form_answer(status: int, x: np.ndarray) -> tuple[np.ndarray, int, None]:
    """``(qdot, 1, None)`` of a closed-form solve, or LAPACK's failure raised."""
    if status:
        raise_for(int(status))
    return x, 1, None
