"""Eq. (22) in closed form, ``qdot = H^{-1} c``: a positive-definiteness check, then LU.

One kernel, :func:`closed_form_kernel`, calls scipy's LAPACK (``dpotrf``, then ``dgesv``)
by address (:mod:`fps_qp.native`) on Fortran-ordered copies of ``H``, as
``scipy.linalg.lapack``'s wrappers do: the same routines on the same values, so the same
bits, without two wrapper calls and their copies and checks per tick.
"""

from __future__ import annotations

import numpy as np

from ..compiled import jit
from ..errors import NoSolutionFound
from ..native import call5, call8, lapack_address
from .solvers import CLOSED_FORM

__all__ = ["NOT_POSITIVE_DEFINITE", "SINGULAR_RCOND", "closed_form_kernel", "lapack", "raise_for", "solve_closed_form"]

#: H counts as singular when its Cholesky factor's smallest pivot, squared, falls below
#: this fraction of its largest: past it the step is dominated by rounding.
SINGULAR_RCOND = 1e-13

#: :func:`closed_form_kernel`'s answer for an H that is not (numerically) positive definite
#: (LAPACK's own codes are small integers: > 0 a zero pivot, < 0 an illegal argument).
NOT_POSITIVE_DEFINITE = -1_000_000


@jit
def closed_form_kernel(H, c, x, work, ints, uplo, potrf, gesv):  # pragma: no cover - compiled
    """``x = H^{-1} c`` once H is known positive definite; 0, :data:`NOT_POSITIVE_DEFINITE`,
    or ``dgesv``'s zero pivot (> 0).

    LU solves a rank-deficient H (the primary task alone, ``weights.damping = 0``) without
    complaint and returns a step of rounding noise; Cholesky's pivots expose it.

    Args:
        H, c: Shapes (n, n) and (n,).
        x: Out, shape (n,).
        work: 2 n^2 values (two Fortran-ordered copies of H).
        ints: n + 5 int32 (n, lda, info, nrhs, ldb, then the pivots).
        uplo: ``b"L"`` as one uint8.
        potrf, gesv: Addresses of LAPACK's ``dpotrf`` and ``dgesv``.
    """
    n = c.size
    nn = n * n
    for j in range(n):
        for i in range(n):
            work[i + j * n] = H[i, j]
            work[nn + i + j * n] = H[i, j]
    for i in range(n):
        x[i] = c[i]
    ints[0], ints[1], ints[2] = n, n, 0
    base, data = ints.ctypes.data, work.ctypes.data
    call5(potrf, uplo.ctypes.data, base, data, base + 4, base + 8)
    if ints[2] != 0:
        return NOT_POSITIVE_DEFINITE
    low = high = abs(work[0])
    for i in range(1, n):            # np.min / np.max of |diag|: a NaN wins
        pivot = abs(work[i + i * n])
        low = pivot if pivot < low or pivot != pivot or low != low else low
        high = pivot if pivot > high or pivot != pivot or high != high else high
    if low != low or high != high or not low ** 2.0 > SINGULAR_RCOND * high ** 2.0:
        return NOT_POSITIVE_DEFINITE
    ints[2], ints[3], ints[4] = 0, 1, n
    call8(gesv, base, base + 12, data + 8 * nn, base + 4, base + 20, x.ctypes.data, base + 16, base + 8)
    return ints[2]


_LAPACK: list = []


def lapack() -> tuple[int, int, np.ndarray]:
    """``(dpotrf, dgesv, uplo)``: LAPACK's addresses and ``b"L"`` for the kernel (once per process)."""
    if not _LAPACK:
        _LAPACK.append((lapack_address("dpotrf", _POTRF), lapack_address("dgesv", _GESV),
                        np.frombuffer(b"L", dtype=np.uint8).copy()))
    return _LAPACK[0]


# The C signatures the kernel calls with (32-bit ints: scipy's LAPACK is not ILP64).
_D = "__pyx_t_5scipy_6linalg_13cython_lapack_d *"
_POTRF = f"void (char *, int *, {_D}, int *, int *)"
_GESV = f"void (int *, int *, {_D}, int *, int *, {_D}, int *, int *)"


def solve_closed_form(H: np.ndarray, c: np.ndarray) -> np.ndarray:
    """``H^{-1} c`` (Eq. 22) by LU with partial pivoting, once H is known positive definite.

    Raises:
        ValueError: ``H`` is not (n, n) or ``c`` not (n,).
        NoSolutionFound: ``H`` is singular or not positive definite.
    """
    H, c = np.asarray(H), np.asarray(c)
    n = c.size
    if c.shape != (n,) or H.shape != (n, n):
        raise ValueError(f"the closed form needs H of shape (n, n) and c of shape (n,), got {H.shape} and {c.shape}")
    potrf, gesv, uplo = lapack()
    x = np.empty(n)
    status = closed_form_kernel(np.ascontiguousarray(H, dtype=float), np.ascontiguousarray(c, dtype=float), x,
                                np.empty(2 * n * n), np.zeros(n + 5, dtype=np.int32), uplo, potrf, gesv)
    if status:
        raise_for(int(status))
    return x


def raise_for(status: int) -> None:
    """:class:`NoSolutionFound` for a :func:`closed_form_kernel` status other than 0."""
    if status == NOT_POSITIVE_DEFINITE:
        raise NoSolutionFound(CLOSED_FORM, "H is singular (not positive definite); raise weights.damping")
    if status > 0:
        raise NoSolutionFound(CLOSED_FORM, f"H is singular (zero pivot {status}); raise weights.damping")
    if status < 0:
        raise NoSolutionFound(CLOSED_FORM, f"LAPACK dgesv: illegal argument {-status}")
