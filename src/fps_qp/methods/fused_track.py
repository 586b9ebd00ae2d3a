"""WLN's fused solve (:mod:`fps_qp.methods.fused`) and the controller's integration after
it, one compiled call per tick, for :meth:`Controller.track <fps_qp.controller.Controller.track>`.

Between two ticks of one ``track`` call nothing changes but the tasks' weights (the method's
hooks say so: :attr:`~fps_qp.methods.base.Method.hooks_change_only_weights`), so
:class:`FusedTrack` reads the scalar settings once per call and keeps the solve's buffers
from tick to tick. The kernels call :func:`~fps_qp.methods.fused.fused_qp_buffer_kernel`
(or the closed form's) and :func:`~fps_qp.fast_tick.advance_kernel`: the same operations
as ``Controller.step``'s tick, bit for bit (``tests/core/test_tracking.py``).
"""

from __future__ import annotations

import numpy as np

from ..compiled import jit
from ..fast_tick import advance_kernel, evaluation_views
from .fused import FusedQp, fused_closed_form_buffer_kernel, fused_qp_buffer_kernel

__all__ = ["FusedTrack", "fused_closed_form_advance_kernel", "fused_qp_advance_kernel"]


@jit
def fused_qp_advance_kernel(kinds, weights, fparams, form, axes, limit_kinds, arrays, support, q, error, link,
                            evaluation, dt, out, x, sense, blocks, settings, quadprog):  # pragma: no cover - compiled
    """:func:`fused_qp_buffer_kernel`, then on a solution :func:`~fps_qp.fast_tick.advance_kernel`
    with the singular check (the target not within tolerance): ``(exit flag, rows, done, q_next)``."""
    flag, rows = fused_qp_buffer_kernel(kinds, weights, fparams, form, axes, limit_kinds, arrays, support, q, error,
                                        link, evaluation, dt, out, x, sense, blocks, settings, quadprog)
    if flag <= 0:
        return flag, rows, False, q
    tip_jac = evaluation_views(evaluation, q.size, link.size)[4]
    done, q_next = advance_kernel(q, x, dt, tip_jac, axes.size, axes, error, True)
    return flag, rows, done, q_next


@jit
def fused_closed_form_advance_kernel(kinds, weights, fparams, axes, arrays, support, q, error, link, evaluation, dt,
                                     H, c, x, work, ints, uplo, potrf, gesv):  # pragma: no cover - compiled
    """:func:`fused_closed_form_buffer_kernel`, then on a solution :func:`~fps_qp.fast_tick.advance_kernel`
    with the singular check: ``(status, done, q_next)``."""
    status = fused_closed_form_buffer_kernel(kinds, weights, fparams, axes, arrays, support, q, error, link,
                                             evaluation, H, c, x, work, ints, uplo, potrf, gesv)
    if status != 0:
        return status, False, q
    tip_jac = evaluation_views(evaluation, q.size, link.size)[4]
    done, q_next = advance_kernel(q, x, dt, tip_jac, axes.size, axes, error, True)
    return status, done, q_next


class FusedTrack:
    """:meth:`FusedQp.solve_buffer` and the controller's integration after it in one compiled
    call per tick (:func:`fused_qp_advance_kernel`, :func:`fused_closed_form_advance_kernel`),
    for a run of ticks over one ``dt`` in which nothing changes but the tasks' weights
    (:meth:`Controller.track <fps_qp.controller.Controller.track>`): the scalar settings are
    read at :meth:`restart`, the weights every tick when ``reweigh``, and the solve's buffers
    are kept from tick to tick (the last solve's constraints are handed over at :meth:`finish`).

    Args:
        keep: Called by :meth:`finish` with the last solve's constraints (a QP's method
            keeps them as ``last_constraints``); None for the closed form.
        reweigh: Whether the method's hooks may change the tasks' weights between ticks.
    """

    __slots__ = ("fused", "dt", "link", "support", "keep", "reweigh", "step", "_form", "_work", "_out", "_x",
                 "_sense", "_rows", "_solved")

    def __init__(self, fused: FusedQp, dt: float, link: np.ndarray, support: np.ndarray, keep=None,
                 reweigh: bool = True) -> None:
        self.fused, self.dt, self.link, self.support, self.keep = fused, float(dt), link, support, keep
        self.reweigh = reweigh
        self._work = self._out = None
        self.restart()

    def fits(self, fused: FusedQp, dt: float, link: np.ndarray, support: np.ndarray) -> bool:
        """Whether this is the track of ``fused`` over ``dt`` with these pairs."""
        return fused is self.fused and dt == self.dt and support is self.support and \
            (link is self.link or np.array_equal(link, self.link))

    def restart(self) -> None:
        """Before a run of ticks: read the settings (they may have changed since the last run),
        and take new buffers where the last run's were handed over."""
        fused = self.fused
        self._form = fused._refresh(self.dt)
        if fused._direct is None:
            if self._work is None:
                self._work = fused._closed_form_work()
        elif self._out is None:
            self._out, self._x, self._sense = fused._qp_buffers(self.link.size)
        self._rows = 0
        self._solved = False
        #: ``step(q, error, evaluation)``: ``q_next`` of this tick, or None when the controller
        #: must take it (no solution, a bound that is not finite, a singular error, a value
        #: not surely finite); the solve is then made again on the general path, which names
        #: what went wrong. Its arguments but those three are bound here, once per run.
        self.step = self._closed_form_step() if fused._direct is None else self._qp_step()

    def _qp_step(self):
        fused, direct, state = self.fused, self.fused._direct, self
        kinds, weights, fparams, form, axes, limit_kinds, arrays = (fused.kinds, fused.weights, fused.fparams,
                                                                    self._form, fused.primary.axes, fused.limit_kinds,
                                                                    fused.arrays)
        support, link, dt, out, x, sense = self.support, self.link, self.dt, self._out, self._x, self._sense
        blocks, settings, address = direct.blocks, direct.settings_address, direct.address
        tasks = tuple(enumerate(fused.tasks)) if self.reweigh else ()

        def step(q: np.ndarray, error: np.ndarray, evaluation: np.ndarray) -> np.ndarray | None:
            for k, task in tasks:
                weights[k] = task.weight
            flag, state._rows, done, q_next = fused_qp_advance_kernel(
                kinds, weights, fparams, form, axes, limit_kinds, arrays, support, q, error, link, evaluation, dt,
                out, x, sense, blocks, settings, address)
            state._solved = flag > 0
            return q_next if done else None

        return step

    def _closed_form_step(self):
        fused = self.fused
        kinds, weights, fparams, axes, arrays = fused.kinds, fused.weights, fused.fparams, fused.primary.axes, \
            fused.arrays
        support, link, dt = self.support, self.link, self.dt
        H, c, x, work, ints, uplo, potrf, gesv = self._work
        tasks = tuple(enumerate(fused.tasks)) if self.reweigh else ()

        def step(q: np.ndarray, error: np.ndarray, evaluation: np.ndarray) -> np.ndarray | None:
            for k, task in tasks:
                weights[k] = task.weight
            _, done, q_next = fused_closed_form_advance_kernel(kinds, weights, fparams, axes, arrays, support, q,
                                                               error, link, evaluation, dt, H, c, x, work, ints, uplo,
                                                               potrf, gesv)
            return q_next if done else None

        return step

    def finish(self) -> None:
        """Hand the last solve's constraints to the method (before the controller solves on
        its own, and at the end); their buffers are then the method's, not reused."""
        if self.keep is not None and self._solved:
            self.keep(self.fused._constraints_of(self._out, self.link.size, self._rows))
            self._out = None
            self.restart()
