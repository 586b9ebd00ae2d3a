"""How every peer follows a planned path, as fps-qp's loop does (numpy only, so that PlaCo's
worker, in its own environment without fps_qp, runs the very same loop)."""

from __future__ import annotations

import time
from typing import Callable

import numpy as np

#: ``step(q, waypoint, tolerance) -> (q_next, error)`` of one peer.
Step = Callable[[np.ndarray, np.ndarray, float], tuple[np.ndarray, float]]


def follow_path(step: Step, q0: np.ndarray, path: np.ndarray, tolerance: float,
                cap: int) -> tuple[float, float, int, int, np.ndarray]:
    """Track each waypoint until within ``tolerance`` (at most ``cap // 4`` iterations on one,
    ``cap`` in all): ``(seconds, cpu seconds, iterations, waypoints reached, trajectory)``."""
    q, iterations, reached, trajectory = np.array(q0), 0, 0, [np.array(q0)]
    t0, c0 = time.perf_counter(), time.process_time()
    for waypoint in path:
        on = 0
        while iterations < cap and on < cap // 4:
            q_next, error = step(q, waypoint, tolerance)
            if error <= tolerance:
                break
            q, iterations, on = q_next, iterations + 1, on + 1
            trajectory.append(q)
        else:
            break
        reached += 1
    return time.perf_counter() - t0, time.process_time() - c0, iterations, reached, np.array(trajectory)
