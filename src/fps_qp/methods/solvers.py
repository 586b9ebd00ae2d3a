"""QP backends through qpsolvers, with per-backend settings profiles from ``solvers/``.

qpsolvers (and through it scipy.sparse and every backend) is imported by the functions that
use it, not with this module: the config schema reads :data:`CLOSED_FORM` from here, and
``import fps_qp`` must not load a QP backend.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import ConfigError, NoSolutionFound

__all__ = ["CLOSED_FORM", "SolverProfile", "available_solvers", "load_profile", "solve_qp"]

CLOSED_FORM = "closed-form"
_PROFILES = Path(__file__).resolve().parent.parent / "data" / "solvers"


def available_solvers() -> list[str]:
    """The qpsolvers backends installed here, sorted."""
    import qpsolvers

    return sorted(qpsolvers.available_solvers)


@dataclass(frozen=True)
class SolverProfile:
    """Settings of one QP backend.

    Attributes:
        name: The qpsolvers backend name.
        kind: ``active-set``, ``interior-point`` or ``first-order``.
        settings: Keyword arguments passed to the backend.
        agreement_rtol: Relative agreement with the closed form this profile achieves on an
            unconstrained problem (what the tests hold the backend to).
        warm: Keep one backend workspace alive across steps (:mod:`~fps_qp.methods.warm`)
            instead of calling ``qpsolvers.solve_qp`` afresh; only for the backends in
            ``WARM_BACKENDS`` (``warm: true`` in the profile YAML).
    """

    name: str
    kind: str = "active-set"
    settings: dict = field(default_factory=dict)
    agreement_rtol: float = 1e-8
    warm: bool = False


def load_profile(name: str) -> SolverProfile:
    """The settings profile of backend ``name`` (``solvers/<name>.yaml``, defaults if absent).

    Raises:
        ConfigError: The backend is not installed.
    """
    installed = available_solvers()
    if name not in installed:
        raise ConfigError("controller.solver",
                          f"unknown or uninstalled QP solver {name!r}; use {CLOSED_FORM!r} or one of: "
                          + ", ".join(installed))
    path = _PROFILES / f"{name}.yaml"
    if not path.is_file():
        return SolverProfile(name)
    import yaml

    data = yaml.safe_load(path.read_text()) or {}
    warm = data.get("warm", False)
    if not isinstance(warm, bool):
        raise ConfigError("warm", f"must be true or false, got {warm!r}", str(path))
    if warm:
        from .warm import WARM_BACKENDS
        if name not in WARM_BACKENDS:
            raise ConfigError("warm", f"no warm path for {name!r}; warm backends: "
                              + ", ".join(sorted(WARM_BACKENDS)), str(path))
    return SolverProfile(name=name, kind=data.get("kind", "active-set"),
                         settings=dict(data.get("settings") or {}),
                         agreement_rtol=float(data.get("agreement_rtol", 1e-8)), warm=warm)


def solve_qp(profile: SolverProfile, H: np.ndarray, c: np.ndarray,
             G: np.ndarray | None = None, h: np.ndarray | None = None,
             lb: np.ndarray | None = None, ub: np.ndarray | None = None) -> np.ndarray:
    """Minimise ``1/2 x^T H x - c^T x`` s.t. ``G x <= h``, ``lb <= x <= ub``.

    Raises:
        NoSolutionFound: The backend raised or returned no solution.
    """
    import qpsolvers
    import scipy.sparse

    if G is not None and G.shape[0] == 0:
        G = h = None
    if profile.name not in qpsolvers.dense_solvers:
        # A sparse-only backend (osqp): hand it CSC matrices rather than have qpsolvers
        # convert them, and warn, on every step.
        H = scipy.sparse.csc_matrix(H)
        G = None if G is None else scipy.sparse.csc_matrix(G)
    try:
        x = qpsolvers.solve_qp(H, -c, G, h, lb=lb, ub=ub, solver=profile.name, **profile.settings)
    except Exception as err:  # backends raise anything from ValueError to their own types
        raise NoSolutionFound(profile.name, f"{type(err).__name__}: {err}") from err
    if x is None:
        raise NoSolutionFound(profile.name, "the backend returned no solution (infeasible or not converged)")
    return np.asarray(x, dtype=float)
