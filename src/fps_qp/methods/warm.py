"""Warm QP backends: one solver workspace kept alive across the loop's iterations.

``qpsolvers.solve_qp`` builds a new backend object, converts the matrices and checks them
on every call; in a loop that solves a problem of the same shape ten thousand times that
overhead is most of the solve. A warm backend keeps what it can across steps: OSQP
is set up once and then only updated with the new ``H``, ``c`` and bounds (its
``update``, warm-started from the last solution), and set up again when the problem's
shape changes (an obstacle damper row appearing, say); DAQP is called directly through
its own API, which is cheaper than its ``Model.update`` when ``H`` changes every step.

Selected with ``warm: true`` in a backend's profile (``solvers/<name>.yaml``); the tests
hold every warm backend to the step ``qpsolvers.solve_qp`` gives on the same problem.
"""

from __future__ import annotations

import numpy as np

from ..errors import NoSolutionFound
from ..limits.base import project_onto_box

__all__ = ["WARM_BACKENDS", "WarmBackend", "daqp_failure", "make_warm_backend"]


def daqp_failure(exitflag: int) -> NoSolutionFound:
    """The error of a DAQP solve that ended with ``exitflag`` <= 0."""
    return NoSolutionFound("daqp", f"DAQP exit flag {exitflag} (infeasible or not converged)")


class WarmBackend:
    """Minimise ``1/2 x^T H x - c^T x`` s.t. ``G x <= h``, ``lb <= x <= ub``, reusing a workspace."""

    name = "?"
    #: Whether :meth:`solve` returns its answer already projected onto ``[lb, ub]``.
    projects = False

    def __init__(self, settings: dict) -> None:
        self.settings = dict(settings)

    def solve(self, H: np.ndarray, c: np.ndarray, G: np.ndarray | None, h: np.ndarray | None,
              lb: np.ndarray | None, ub: np.ndarray | None) -> np.ndarray:
        raise NotImplementedError


class DaqpWarm(WarmBackend):
    """DAQP's C solver called from a compiled kernel (:mod:`~fps_qp.methods.daqp_direct`),
    else through its own ``daqp.solve`` with the bound and sense arrays built once per
    problem shape.

    DAQP's ``Model.update`` re-factorises ``H`` and, with a new ``H`` every step, costs
    more than a fresh solve (measured: about 6 us against 4.7 us at 20 joints); what the
    direct call saves is qpsolvers' problem object, conversions and checks, and (through
    the kernel) ``daqp.solve``'s own wrapper. The arguments are those qpsolvers passes, so
    the step is the same bit for bit. The solution comes back projected onto the box
    (:attr:`projects`), as the method would project it.
    """

    name = "daqp"

    def __init__(self, settings: dict) -> None:
        super().__init__(settings)
        import daqp  # at construction: an ImportError here, not in the loop

        from .daqp_direct import load_direct_daqp

        self._daqp_solve = daqp.solve
        #: DAQP's C solver (:class:`~fps_qp.methods.daqp_direct.DirectDaqp`), or None.
        self.direct = load_direct_daqp(self.settings)
        self.projects = self.direct is not None
        self._shape: tuple[int, int, int] | None = None
        self._sense = np.zeros(0, dtype=np.intc)
        self._no_rows = np.zeros((0, 0))

    def solve(self, H, c, G, h, lb, ub):
        if self.direct is not None and self.direct.fits(H, c, G, h, lb, ub):
            x, exitflag = self.direct.solve(H, c, G, h, lb, ub)
            if exitflag <= 0:
                raise daqp_failure(exitflag)
            return x
        n = c.size
        mineq = 0 if G is None else G.shape[0]
        ms = 0 if lb is None and ub is None else n
        m = ms + mineq
        shape = (n, ms, mineq)
        if shape != self._shape:
            self._sense = np.zeros(m, dtype=np.intc)
            self._no_rows = np.zeros((0, n))
            self._shape = shape
        if mineq == 0 and lb is not None and ub is not None:
            bupper, blower = np.ascontiguousarray(ub, dtype=float), np.ascontiguousarray(lb, dtype=float)
        else:
            bupper = np.empty(m)
            blower = np.full(m, -1e30)
            if ms:
                bupper[:ms] = ub if ub is not None else 1e30
                if lb is not None:
                    blower[:ms] = lb
            if mineq:
                bupper[ms:] = h
        A = np.ascontiguousarray(G, dtype=float) if mineq else self._no_rows
        x, _, exitflag, _ = self._daqp_solve(np.ascontiguousarray(H, dtype=float), np.negative(c), A, bupper, blower,
                                             self._sense, **self.settings)
        if exitflag <= 0:
            raise daqp_failure(exitflag)
        x = np.asarray(x, dtype=float)
        return project_onto_box(x, lb, ub) if self.projects else x   # as the direct path does


class OsqpWarm(WarmBackend):
    """OSQP set up once per problem shape, then ``update`` (values only) + ``solve``.

    ``P`` is kept with a full upper-triangular pattern and ``A = [I; G]`` with a dense
    ``G`` block, so the sparsity pattern never changes between steps and only the values
    are updated; OSQP warm-starts from the previous solution by default.
    """

    name = "osqp"

    def __init__(self, settings: dict) -> None:
        super().__init__(settings)
        import osqp  # noqa: F401

        self._solver = None
        self._shape: tuple[int, int, int] | None = None

    def solve(self, H, c, G, h, lb, ub):
        import osqp
        import scipy.sparse as spa

        n = c.size
        mineq = 0 if G is None else G.shape[0]
        ms = 0 if lb is None and ub is None else n
        iu = np.triu_indices(n)
        # Column-major order of the upper triangle (the CSC data order).
        order = np.lexsort((iu[0], iu[1]))
        rows, cols = iu[0][order], iu[1][order]
        Px = np.ascontiguousarray(H[rows, cols], dtype=float)
        blocks_l, blocks_u = [], []
        if ms:
            blocks_l.append(lb if lb is not None else np.full(n, -np.inf))
            blocks_u.append(ub if ub is not None else np.full(n, np.inf))
        if mineq:
            blocks_l.append(np.full(mineq, -np.inf))
            blocks_u.append(h)
        lo = np.concatenate(blocks_l) if blocks_l else np.zeros(0)
        up = np.concatenate(blocks_u) if blocks_u else np.zeros(0)
        A_dense = np.zeros((ms + mineq, n))
        if ms:
            A_dense[:ms] = np.eye(n)
        if mineq:
            A_dense[ms:] = G
        shape = (n, ms, mineq)
        q = np.negative(c)
        if self._solver is None or shape != self._shape:
            # Every entry of P's upper triangle and of A stored (explicit zeros too), so that
            # an update never changes the sparsity pattern.
            P = spa.csc_matrix(np.triu(np.ones((n, n))))
            P.data[:] = Px
            A = spa.csc_matrix(np.ones_like(A_dense))
            A.data[:] = A_dense.T.reshape(-1)
            solver = osqp.OSQP()
            settings = {"verbose": False, **self.settings}
            settings.pop("raise_error", None)   # a solve() argument, not a setting
            solver.setup(P=P, q=q, A=A, l=lo, u=up, **settings)
            self._solver, self._shape = solver, shape
        else:
            self._solver.update(q=q, l=lo, u=up, Px=Px, Ax=A_dense.T.reshape(-1).copy())
        res = self._solver.solve(raise_error=False)
        if res.info.status_val != osqp.SolverStatus.OSQP_SOLVED or res.x is None or not np.all(np.isfinite(res.x)):
            self._solver = None
            raise NoSolutionFound("osqp", f"OSQP status {getattr(res.info, 'status', '?')}")
        return np.array(res.x, dtype=float)


WARM_BACKENDS: dict[str, type[WarmBackend]] = {"daqp": DaqpWarm, "osqp": OsqpWarm}


def make_warm_backend(name: str, settings: dict) -> WarmBackend:
    """A warm backend for ``name``.

    Raises:
        KeyError: No warm path for this backend (the names in :data:`WARM_BACKENDS` have one).
    """
    try:
        cls = WARM_BACKENDS[name]
    except KeyError:
        raise KeyError(f"no warm path for QP backend {name!r}; warm backends: "
                       + ", ".join(sorted(WARM_BACKENDS))) from None
    return cls(settings)
