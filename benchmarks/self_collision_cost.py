"""What self-collision avoidance costs per iteration when no link pair is near.

Runs ``experiments/panda_spheres.yaml`` in-process without and with
``controller.self_collision_avoidance`` (the Panda's SRDF pairs), alternating, and prints the
median time per iteration of each and their ratio::

    .venv/bin/python benchmarks/self_collision_cost.py [--repeats 5]
"""

from __future__ import annotations

import argparse
import statistics
from pathlib import Path

import fps_qp

CONFIG = Path(__file__).resolve().parents[1] / "experiments" / "panda_spheres.yaml"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5, help="runs of each setting, alternating")
    repeats = parser.parse_args().repeats
    base = fps_qp.load_config(CONFIG)
    per_iteration: dict[bool, list[float]] = {False: [], True: []}
    for _ in range(repeats):
        for avoid in (False, True):
            result = fps_qp.run(base.replace({"controller.self_collision_avoidance": avoid}))
            per_iteration[avoid].append(result.wall_time_s / result.iterations)
    off, on = (statistics.median(per_iteration[avoid]) * 1e6 for avoid in (False, True))
    print(f"panda_spheres, median of {repeats}: {off:.1f} us/iteration without self-collision avoidance, "
          f"{on:.1f} us with (ratio {on / off:.2f})")


if __name__ == "__main__":
    main()
