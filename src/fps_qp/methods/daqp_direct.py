"""DAQP's C solver called from a compiled kernel: the ``daqp_quadprog`` that ``daqp.solve``
calls, with the same problem and settings, without the Python wrapper around it.

``daqp.solve`` spends most of its ~4 us on Python: it checks and converts its arguments,
allocates the bound, sense and multiplier arrays, builds three C structs and a result
dict; the solve itself of a 7-joint box QP is ~1.2 us. Here the structs live in numpy
buffers built once, and one kernel fills the bounds, the problem's pointers and calls
``daqp_quadprog`` by its address (:mod:`fps_qp.native`). The answer is
``daqp.solve``'s bit for bit (``tests/core/test_daqp_direct.py``, random problems). Only
compiled: interpreted, ``daqp.solve`` itself is faster than this kernel through ctypes.

The struct layouts are those of DAQP's ``types.h`` and ``api.h`` in the versions of
:data:`LAYOUTS`; for any other version :func:`load_direct_daqp` returns None and the warm
backend calls ``daqp.solve`` (a wrong layout would not fail cleanly, so none is guessed).
"""

from __future__ import annotations

import ctypes

import numpy as np

from ..compiled import COMPILED, jit
from ..native import call3

__all__ = ["LAYOUTS", "DirectDaqp", "load_direct_daqp"]

#: DAQP versions whose ``DAQPProblem``, ``DAQPSettings`` and ``DAQPResult`` are laid out as
#: below (read from their ``csrc/include/types.h`` and ``api.h``).
LAYOUTS = ("0.11.0",)

#: DAQP's infinity (``DAQP_INF``): a row without a lower bound.
DAQP_INF = 1e30

# DAQPProblem: int n, m, ms; double *H, *f, *A, *bupper, *blower; int *sense, *break_points;
# int nh, problem_type -- 80 bytes. Word k of the int64 view is at byte 8k; the ints at the
# int32 indices below.
_N, _M, _MS = 0, 1, 2                                        # int32 indices
_H, _F, _A, _BUPPER, _BLOWER, _SENSE, _BREAK = 2, 3, 4, 5, 6, 7, 8   # int64 indices
_PROBLEM_WORDS = 10
# DAQPResult: double *x, *lam; double fval, soft_slack; int exitflag, iter, nodes;
# double solve_time, setup_time -- 64 bytes.
_X, _LAM = 0, 1                                              # int64 indices
_EXITFLAG = 8                                                # int32 index
_RESULT_WORDS = 8


class _Settings(ctypes.Structure):
    """``DAQPSettings`` (DAQP 0.11)."""

    _fields_ = [("primal_tol", ctypes.c_double), ("dual_tol", ctypes.c_double), ("zero_tol", ctypes.c_double),
                ("pivot_tol", ctypes.c_double), ("progress_tol", ctypes.c_double),
                ("cycle_tol", ctypes.c_int), ("iter_limit", ctypes.c_int), ("fval_bound", ctypes.c_double),
                ("eps_prox", ctypes.c_double), ("eta_prox", ctypes.c_double), ("rho_soft", ctypes.c_double),
                ("rel_subopt", ctypes.c_double), ("abs_subopt", ctypes.c_double), ("sing_tol", ctypes.c_double),
                ("refactor_tol", ctypes.c_double), ("time_limit", ctypes.c_double), ("w_soft", ctypes.c_double),
                ("eq_reduction", ctypes.c_int), ("presolve", ctypes.c_int)]


@jit
def daqp_kernel(quadprog, H, c, G, h, lb, ub, x, work, sense, blocks, blocks32,
                settings):  # pragma: no cover - compiled
    """Solve ``min 1/2 x^T H x - c^T x`` s.t. ``lb <= x <= ub`` (when ``lb`` has n values),
    ``G x <= h``, as ``daqp.solve(H, -c, G, [ub; h], [lb; -inf], 0)`` does; project a finite
    answer onto the box (its tolerance must not let a hard bound slip). Returns DAQP's exit flag.

    Args:
        quadprog: Address of ``daqp_quadprog``.
        H, c: The objective, shapes (n, n) (C order) and (n,).
        G, h: Inequality rows, shapes (k, n) (C order) and (k,); k may be 0.
        lb, ub: The box, shape (n,), or both empty for none.
        x: Out: the solution, shape (n,).
        work: ``f, bupper, blower, lam``: n + 3 m values (m = box + rows).
        sense: m zeros (every constraint an inequality; DAQP copies it, never writes it).
        blocks, blocks32: One ``DAQPProblem`` then one ``DAQPResult``, as int64 and int32 views.
        settings: Address of a ``DAQPSettings``.
    """
    n = c.size
    ms = lb.size
    k = h.size
    m = ms + k
    for i in range(n):
        work[i] = -c[i]
    upper, lower = n, n + m
    for i in range(ms):
        work[upper + i] = ub[i]
        work[lower + i] = lb[i]
    for r in range(k):
        work[upper + ms + r] = h[r]
        work[lower + ms + r] = -DAQP_INF
    base = work.ctypes.data
    blocks32[_N] = n
    blocks32[_M] = m
    blocks32[_MS] = ms
    blocks[_H] = H.ctypes.data
    blocks[_F] = base
    blocks[_A] = G.ctypes.data if k else 0
    blocks[_BUPPER] = base + 8 * upper if m else 0
    blocks[_BLOWER] = base + 8 * lower if m else 0
    blocks[_SENSE] = sense.ctypes.data if m else 0
    blocks[_BREAK] = 0
    blocks[9] = 0                            # nh = 0, problem_type = 0 (a QP)
    for w in range(_RESULT_WORDS):
        blocks[_PROBLEM_WORDS + w] = 0
    blocks[_PROBLEM_WORDS + _X] = x.ctypes.data
    blocks[_PROBLEM_WORDS + _LAM] = base + 8 * (n + 2 * m) if m else 0
    call3(quadprog, blocks.ctypes.data + 8 * _PROBLEM_WORDS, blocks.ctypes.data, settings)
    flag = blocks32[2 * _PROBLEM_WORDS + _EXITFLAG]
    if flag > 0 and ms:
        finite = True
        for i in range(n):
            finite = finite and np.isfinite(x[i])
        if finite:
            for i in range(n):   # np.minimum(np.maximum(x, lb), ub): a tie takes the bound (signed zeros)
                v = x[i] if x[i] > lb[i] else lb[i]
                x[i] = v if v < ub[i] else ub[i]
    return flag


class DirectDaqp:
    """``daqp.solve`` for the QPs of a control loop, through :func:`daqp_kernel`.

    Args:
        library: The loaded DAQP shared library (the ``daqp`` extension module's).
        settings: DAQP settings by name (``primal_tol``...), over DAQP's defaults.

    Raises:
        ValueError: A setting DAQP does not have, or of the wrong kind.
    """

    def __init__(self, library: ctypes.CDLL, settings: dict) -> None:
        quadprog = library.daqp_quadprog
        quadprog.argtypes = [ctypes.c_int64] * 3
        quadprog.restype = None
        defaults = library.daqp_default_settings
        defaults.argtypes = [ctypes.c_void_p]
        defaults.restype = None
        self._quadprog = quadprog
        self._settings = _Settings()
        defaults(ctypes.byref(self._settings))
        known = [name for name, _ in _Settings._fields_]
        for name, value in settings.items():
            if name not in known:
                raise ValueError(f"DAQP has no setting {name!r}; its settings: {', '.join(known)}")
            try:
                setattr(self._settings, name, value)
            except TypeError:
                raise ValueError(f"DAQP setting {name}: {value!r} is not a number") from None
        #: Addresses of the settings struct and of ``daqp_quadprog``, and the problem and
        #: result structs' buffer: what :func:`daqp_kernel` takes.
        self.settings_address = ctypes.addressof(self._settings)
        self.address = ctypes.cast(quadprog, ctypes.c_void_p).value
        self.blocks = np.zeros(_PROBLEM_WORDS + _RESULT_WORDS, dtype=np.int64)
        self._blocks32 = self.blocks.view(np.int32)
        self._sizes: tuple[int, int] | None = None
        self._empty = np.zeros(0)
        self._zeros = np.zeros(0, dtype=np.intc)

    def sense(self, m: int) -> np.ndarray:
        """``m`` zeros for DAQP's constraint senses (every row an inequality), reused."""
        if self._zeros.size < m:
            self._zeros = np.zeros(max(m, 2 * self._zeros.size), dtype=np.intc)
        return self._zeros

    @staticmethod
    def fits(H, c, G, h, lb, ub) -> bool:
        """Whether the arrays have the shapes the kernel reads (it checks no bounds: a
        misshapen input goes to ``daqp.solve``, which reports it)."""
        if type(c) is not np.ndarray or c.ndim != 1:
            return False
        n = c.size
        if type(H) is not np.ndarray or H.shape != (n, n):
            return False
        for bound in (lb, ub):
            if bound is not None and (type(bound) is not np.ndarray or bound.shape != (n,)):
                return False
        if G is None:
            return h is None or np.size(h) == 0
        return type(G) is np.ndarray and type(h) is np.ndarray and G.ndim == 2 and G.shape[1] == n \
            and h.shape == (G.shape[0],)

    def solve(self, H: np.ndarray, c: np.ndarray, G: np.ndarray | None, h: np.ndarray | None,
              lb: np.ndarray | None, ub: np.ndarray | None) -> tuple[np.ndarray, int]:
        """``(x, exit flag)``: x projected onto the box when the flag is > 0 and x finite.
        The shapes must be those :meth:`fits` accepts."""
        n = c.size
        if lb is None and ub is None:
            lb = ub = self._empty
        elif lb is None or ub is None:       # one side only: DAQP's infinity on the other
            lb = np.full(n, -DAQP_INF) if lb is None else lb
            ub = np.full(n, DAQP_INF) if ub is None else ub
        k = 0 if G is None else G.shape[0]
        m = lb.size + k
        if self._sizes != (n, m):
            self._work, self._no_rows = np.empty(n + 3 * m), np.zeros((0, n))
            self._sizes = (n, m)
        if k:
            G = np.ascontiguousarray(G, dtype=float)
        else:
            G, h = self._no_rows, self._empty
        x = np.empty(n)
        flag = daqp_kernel(self.address, np.ascontiguousarray(H, dtype=float), c, G, h, lb, ub, x, self._work,
                           self.sense(m), self.blocks, self._blocks32, self.settings_address)
        return x, int(flag)


_library: list = []   # the loaded library (or None), once per process


def _load_library() -> ctypes.CDLL | None:
    try:
        from importlib.metadata import version

        import daqp
        if version("daqp") not in LAYOUTS:
            return None
        library = ctypes.CDLL(daqp.__file__)
        library.daqp_quadprog, library.daqp_default_settings
    except (ImportError, OSError, AttributeError, ValueError):
        return None
    return library


def load_direct_daqp(settings: dict) -> DirectDaqp | None:
    """A :class:`DirectDaqp` for the installed DAQP, or None when its version's struct
    layout is not one of :data:`LAYOUTS` (or its library does not export the solver), and
    None when the kernels run interpreted (``daqp.solve`` is faster than ctypes from Python).

    Raises:
        ValueError: A setting DAQP does not have.
    """
    if not COMPILED:
        return None
    if not _library:
        _library.append(_load_library())
    return None if _library[0] is None else DirectDaqp(_library[0], settings)
