"""Time the planner (fps_qp.planning) in 3-D on a 1 m cube at 1 cm (~1e6 cells).

Not part of the test suite. From the repository root::

    PYTHONPATH=src python benchmarks/plan3d.py [--repeats 3] [--resolution 0.01]

Five spheres between a start and a goal at opposite corners of the cube. Times, as the
median of ``--repeats`` calls of :func:`~fps_qp.planning.plan_path` (each builds the grid and
the fields too): A* with the compiled (numba) kernel when numba is there, the same kernel
interpreted (the default without numba), scipy's ``csgraph.dijkstra`` on the same graph, and
the greedy descent (Alg. 2) with the big sphere on and off the start-goal diagonal (a stall
would be timed up to the stall). The first numba call, which compiles or loads the cached
kernel, is timed apart.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from fps_qp.compiled import COMPILED  # noqa: E402
from fps_qp.errors import PlanningError  # noqa: E402
from fps_qp.planning import PlannerSettings, grid_cell_count, path_length, plan_path  # noqa: E402
from fps_qp.scene import Obstacle  # noqa: E402

SPHERES = (
    ((0.5, 0.5, 0.5), 0.12),
    ((0.3, 0.7, 0.4), 0.08),
    ((0.7, 0.3, 0.6), 0.08),
    ((0.5, 0.2, 0.3), 0.06),
    ((0.4, 0.4, 0.75), 0.07),
)
"""Centres [m] and radii [m] of the five spheres in the unit cube; the first sits on the
start-goal diagonal."""

ASIDE = (((0.75, 0.25, 0.5), 0.12),) + SPHERES[1:]
"""The same with the big sphere moved off the diagonal."""


def _time(call, repeats: int) -> tuple[float, str]:  # type: ignore[no-untyped-def]
    times, outcome = [], ""
    for _ in range(repeats):
        t0 = time.perf_counter()
        try:
            path = call()
            outcome = f"{path.shape[0]} waypoints, {path_length(path):.4f} m"
        except PlanningError as error:
            outcome = f"{type(error).__name__}"
        times.append(time.perf_counter() - t0)
    return statistics.median(times), outcome


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--resolution", type=float, default=0.01, help="cell size h [m]")
    args = parser.parse_args()

    obstacles = [Obstacle(c, r, "sphere") for c, r in SPHERES]
    base = PlannerSettings(resolution=args.resolution, workspace=(0.0, 1.0, 0.0, 1.0, 0.0, 1.0))
    start, goal = np.array([0.1, 0.1, 0.1]), np.array([0.9, 0.9, 0.9])
    print(f"grid: {grid_cell_count(base, start, goal):,.0f} cells of {args.resolution} m, "
          f"{len(obstacles)} spheres; median of {args.repeats}; numba: {COMPILED}")

    def astar(backend: str | None, settings: PlannerSettings = base):  # type: ignore[no-untyped-def]
        return lambda: plan_path(start, goal, obstacles, settings, backend=backend)

    def descent(scene):  # type: ignore[no-untyped-def]
        settings = dataclasses.replace(base, algorithm="descent")
        spheres = [Obstacle(c, r, "sphere") for c, r in scene]
        return lambda: plan_path(start, goal, spheres, settings)

    rows = []
    if COMPILED:
        t0 = time.perf_counter()
        astar("compiled")()
        rows.append(("astar compiled, first call (compile or cache load)", time.perf_counter() - t0, ""))
        rows.append(("astar compiled (numba)", *_time(astar("compiled"), args.repeats)))
    rows.append(("astar interpreted (no numba)", *_time(astar("interpreted"), args.repeats)))
    rows.append(("astar scipy dijkstra", *_time(astar("scipy"), args.repeats)))
    rough = dataclasses.replace(base, smoothing=False)
    rows.append(("astar, no smoothing", *_time(astar(None, rough), args.repeats)))
    rows.append(("descent, spheres off the diagonal", *_time(descent(ASIDE), args.repeats)))
    rows.append(("descent, big sphere on the diagonal", *_time(descent(SPHERES), args.repeats)))
    width = max(len(name) for name, *_ in rows)
    for name, seconds, outcome in rows:
        print(f"{name:<{width}}  {seconds:8.3f} s  {outcome}")


if __name__ == "__main__":
    main()
