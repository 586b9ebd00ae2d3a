"""Differential IK methods: WLN (Eq. 22 closed form, Eq. 19 as a QP), GGPM (Eq. 23), CLIK (Eq. 28).

``fps`` is not a method of its own: it is WLN with the FPS weight scheduler
(:mod:`fps_qp.scheduling`) running alongside the loop.
"""

from .base import Method
from .gradient_projection import GradientProjection, damped_pseudo_inverse
from .potential import SecondaryPotential
from .solvers import CLOSED_FORM, SolverProfile, available_solvers, load_profile, solve_qp
from .wln import WeightedLeastNorm, total_objective

__all__ = [
    "CLOSED_FORM",
    "GradientProjection",
    "Method",
    "SecondaryPotential",
    "SolverProfile",
    "WeightedLeastNorm",
    "available_solvers",
    "damped_pseudo_inverse",
    "load_profile",
    "solve_qp",
    "total_objective",
]
