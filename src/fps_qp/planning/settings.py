"""Parameters of the end-effector path planner (Sec. 2).

The planner has its own field parameters: the scene's ``obstacle_influence`` belongs to the
obstacle-avoidance task of the IK (Sec. 3.3) and is swept in Tables 1-4 while the planned
path stays fixed. All lengths in metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["ALGORITHMS", "RESOLUTION_3D", "PlannerSettings"]

ALGORITHMS = ("astar", "descent", "none")
"""Valid values of :attr:`PlannerSettings.algorithm`."""
RESOLUTION_3D = 0.01
"""The cell size [m] a config takes when it gives no ``planner.resolution`` and its task is
3-D: the default crop around start and goal of a 1 m arm then holds ~10^5-10^6 cells, under
the 5,000,000 that ``fps_qp.run`` accepts (at the planar 2 mm it would hold ~10^8)."""


@dataclass(frozen=True)
class PlannerSettings:
    """How the grid, the potential field (Alg. 1) and the path search are set up.

    Attributes:
        algorithm: ``"astar"``: the complete grid planner (finds a path whenever one exists
            on the grid, keeping away from obstacles where it can); ``"descent"``: the paper's
            greedy descent of Alg. 2, which stalls in local minima of the field; ``"none"``:
            no planner, the straight line from start to goal (resampled at ``resolution``).
        resolution: Grid cell size ``h`` [m]. 2 mm puts about 340 x 340 cells over the
            reach of the paper's 335 mm arm. A config that does not set it gets 2 mm for a
            planar task and 1 cm (:data:`RESOLUTION_3D`) for a 3-D one, whose grid at 2 mm
            would exceed the cell cap of ``fps_qp.run``.
        attractive_gain: ``xi`` of Eq. (1) with ``k = 1`` (conic field) [1/m, so that U is
            dimensionless]: ``U_att = 0.5 * xi * ||s_goal - s||``.
        repulsive_gain: ``eta`` of Eq. (3) [m^2]. The default 1e-5 makes the repulsive
            slope equal the attractive slope ``0.5 * xi`` about 22 mm from the surface (with
            ``influence = 0.03``), so that descent is pushed off the obstacles from a
            little more than half the influence distance inward, and ``U_rep`` at the
            clearance boundary (0.044) is worth ~9 cm of attractive descent. Only the descent
            uses it; the A* cost uses the shape of the field, not its scale.
        influence: The planner's own ``d0`` of Eq. (3) [m], measured from the obstacle
            surface: the repulsive field is zero farther away.
        clearance: The tip keeps at least this distance [m] from every obstacle surface:
            cells closer are blocked (see :func:`fps_qp.planning.field.blocked_mask`).
            1 cm leaves room for the IK's 5 mm waypoint tolerance.
        potential_weight: ``w`` in the A* step cost ``L * (1 + w * rho)``, with ``L`` the
            step length [m] and ``rho = (d0/d - 1)^2`` the repulsive field normalised to 1
            at half the influence distance (and 4 at the default clearance boundary). 0
            gives the shortest grid path, hugging the clearance boundary; the default 1.0
            makes moving along the clearance boundary cost 5 times as much as in the open,
            so the path keeps away from obstacles where a short detour allows it.
        workspace: ``(xmin, xmax, ymin, ymax)`` [m] of a planar grid, with ``zmin, zmax``
            after them for a 3-D task (the count must match the task's dimension); ``None``
            takes the box ``base +/- (R + h)`` on every axis around the arm's base, with
            ``R`` the arm's reach (``max_reach``, or when that is ``None`` the larger
            distance of start and goal from the base) grown by one cell so that the tip of
            the stretched arm lies on the grid. In 3-D that cube would hold ~10^7 cells at
            1 cm, so it is cropped to the box around start and goal grown by
            ``max(0.25 R, 0.1 m)`` on every side; the planar square (~10^5 cells at 2 mm)
            is kept whole, and the field figure shows all of it.
        max_reach: Outer radius [m] of the arm's reachable annulus (shell in 3-D) around
            the base; cells beyond it are blocked. ``None``: no outer limit.
        min_reach: Inner radius [m] of the reachable annulus (shell); cells nearer the base
            are blocked. 0: no inner limit.
        smoothing: A* only: pull the grid path taut by line of sight, never closer to an
            obstacle than the grid path was, then resample it at ``resolution``, so that
            the path runs straight instead of in the grid's 8 (26 in 3-D) directions.
        waypoint_spacing: ``None`` keeps every grid cell of the path as waypoint, as the
            paper does; otherwise the path is resampled to this arc length [m], keeping the
            start and the goal exactly.
    """

    algorithm: str = "astar"
    resolution: float = 0.002
    attractive_gain: float = 1.0
    repulsive_gain: float = 1e-5
    influence: float = 0.03
    clearance: float = 0.01
    potential_weight: float = 1.0
    workspace: tuple[float, ...] | None = None
    max_reach: float | None = None
    min_reach: float = 0.0
    smoothing: bool = True
    waypoint_spacing: float | None = None

    def __post_init__(self) -> None:
        if self.algorithm not in ALGORITHMS:
            raise ValueError(
                f"unknown planner algorithm {self.algorithm!r}; valid: {', '.join(ALGORITHMS)}"
            )
        _positive("resolution", self.resolution)
        _positive("influence", self.influence)
        _non_negative("attractive_gain", self.attractive_gain)
        _non_negative("repulsive_gain", self.repulsive_gain)
        _non_negative("clearance", self.clearance)
        _non_negative("potential_weight", self.potential_weight)
        _non_negative("min_reach", self.min_reach)
        if self.max_reach is not None:
            _positive("max_reach", self.max_reach)
            if self.max_reach <= self.min_reach:
                raise ValueError(
                    f"max_reach ({self.max_reach} m) must exceed min_reach ({self.min_reach} m)"
                )
        if self.waypoint_spacing is not None:
            _positive("waypoint_spacing", self.waypoint_spacing)
        if self.workspace is not None:
            if len(self.workspace) not in (4, 6) or not all(math.isfinite(v) for v in self.workspace):
                raise ValueError(f"workspace must be 4 finite numbers (6 in 3-D), got {self.workspace!r}")
            spans = [self.workspace[i + 1] - self.workspace[i] for i in range(0, len(self.workspace), 2)]
            if min(spans) < self.resolution:
                raise ValueError(
                    f"workspace {self.workspace!r} must span at least one cell "
                    f"({self.resolution} m) along every axis"
                )


def _positive(name: str, value: float) -> None:
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")


def _non_negative(name: str, value: float) -> None:
    if not (math.isfinite(value) and value >= 0):
        raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
