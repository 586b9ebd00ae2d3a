"""End-effector path planning on a potential-field grid (Sec. 2, Alg. 1-2), in 2-D or 3-D.

:func:`plan_path` is the entry point: it builds the grid (2 axes for a planar task, 3 for a
3-D one, centred on the arm's base) and the field of Alg. 1, then searches it with the
planner that ``settings.algorithm`` names, ``"descent"`` (the paper's Alg. 2, which stalls
in local minima) or ``"astar"`` (complete); ``"none"`` takes the straight line.
:func:`plan_field` gives the grid and the arrays for a heat map; :func:`grid_cell_count`
sizes the grid before it is built. The path is for the tip only; the IK's
obstacle-avoidance task keeps the links off the obstacles. All lengths in metres.

Modules: :mod:`~fps_qp.planning.settings` (the parameters), :mod:`~fps_qp.planning.grid`
(the grid and its neighbours), :mod:`~fps_qp.planning.field` (Eq. 1-5),
:mod:`~fps_qp.planning.budget` (the deadline planning runs under),
:mod:`~fps_qp.planning.descent` (Alg. 2), :mod:`~fps_qp.planning.astar` (the complete
planner), :mod:`~fps_qp.planning.path` (the taut-path step, resampling),
:mod:`~fps_qp.planning.planner` (the entry points, the endpoint checks) and
:mod:`~fps_qp.planning.carried` (a pose path checked for the volume the hand carries, and
planned again with more clearance where it does not fit). Every obstacle shape of
:mod:`fps_qp.scene` is measured by its own distance function (the paper's spheres and
vertical cylinders by their centre or axis, the others by :mod:`fps_qp.shapes`).
"""

from __future__ import annotations

from fps_qp.planning.astar import astar_path, step_penalty
from fps_qp.planning.budget import Deadline, PlanningTimeout
from fps_qp.planning.descent import greedy_descent
from fps_qp.planning.field import (
    attractive_field,
    blocked_mask,
    clearance_field,
    potential_field,
    repulsive_field,
)
from fps_qp.planning.grid import Grid, grid_cell_count, make_grid, neighbour_offsets
from fps_qp.planning.path import path_length, pull_taut, resample_path, simplify_collinear
from fps_qp.planning.planner import PlannedField, plan_field, plan_path
from fps_qp.planning.settings import ALGORITHMS, PlannerSettings

__all__ = [
    "ALGORITHMS",
    "Deadline",
    "Grid",
    "PlannedField",
    "PlannerSettings",
    "PlanningTimeout",
    "astar_path",
    "attractive_field",
    "blocked_mask",
    "clearance_field",
    "grid_cell_count",
    "greedy_descent",
    "make_grid",
    "neighbour_offsets",
    "path_length",
    "plan_field",
    "plan_path",
    "potential_field",
    "pull_taut",
    "repulsive_field",
    "resample_path",
    "simplify_collinear",
    "step_penalty",
]
