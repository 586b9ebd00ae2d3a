"""Load numba's machinery and fps-qp's kernels into this process, once, before it forks.

``fps-qp compare`` forks every run from a forkserver. A fresh process that calls its first
compiled kernel pays for numba's registries and for loading each kernel from the disk cache
(about 0.7 s on the reference machine, against a 20-40 ms IK loop): most of a small run's
cost. The forkserver preloads this module, whose import runs one tiny experiment of every
built-in method (planning, the loop, obstacles of both shapes, the warm QP backends), so
that the runs fork with all of it in memory. Nothing is written, and a failure here only
means the runs load their kernels themselves.
"""

from __future__ import annotations

import gc

__all__ = ["warm_up"]

#: A 3-link arm with an obstacle in reach, a few planner cells: a run in ~0.1 s. (Spheres
#: and cylinders share one pairs kernel, and 3-D arms the planar arms' kernels.)
_CONFIG = {
    "robot": {"planar_chain": {"links": 3, "link_length": 0.1, "joint_limit_deg": 100},
              "initial_q_deg": [30, 20, 20]},
    "scene": {"goal": [0.05, 0.2], "obstacles": [{"center": [0.25, 0.12], "radius": 0.01}],
              "obstacle_influence": 0.2},
    "controller": {"method": "fps", "solver": "daqp", "gain": 10.0, "max_iterations": 60},
    "planner": {"resolution": 0.01},
}

#: ``--set``-style variations run after the base config: every method and the warm backends.
_VARIANTS = (
    {},
    {"controller": {"method": "wln", "solver": "closed-form", "hard_joint_limits": False}},
    {"controller": {"method": "wln", "obstacle_dampers": True, "damper_influence": 0.2}},
    {"controller": {"method": "wln", "solver": "osqp"}},
    {"controller": {"method": "ggpm", "solver": "closed-form", "hard_joint_limits": False}},
    {"controller": {"method": "clik", "solver": "closed-form", "hard_joint_limits": False}},
)


def _merged(base: dict, change: dict) -> dict:
    out = dict(base)
    for key, value in change.items():
        out[key] = _merged(base.get(key, {}), value) if isinstance(value, dict) else value
    return out


def warm_up() -> int:
    """Run the tiny experiments (no files); the number that ran."""
    from .config import config_from_dict
    from .runner import run

    ran = 0
    for change in _VARIANTS:
        try:
            run(config_from_dict(_merged(_CONFIG, change)))
        except Exception:  # noqa: BLE001 - a warm-up must never stop the sweep
            continue
        ran += 1
    return ran


warm_up()
# The forkserver's objects (numba's, LLVM's: hundreds of MB) out of the collector's reach: a
# forked run's garbage collection would otherwise walk them all, copying every page it touches.
gc.freeze()
