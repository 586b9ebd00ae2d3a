"""The forkserver's warm-up (fps_qp.warmup) keeps running every one of its experiments: a
variant the config schema came to reject would silently leave each compare run to load its
kernels itself (~0.7 s a run). Run in a fresh interpreter, as the forkserver imports it (the
import also freezes the collector's view of that process)."""

from __future__ import annotations

import subprocess
import sys

from fps_qp.methods.solvers import available_solvers


def test_every_warm_up_experiment_runs() -> None:
    code = ("import gc, fps_qp.warmup as w\n"
            "print(w.warm_up(), len(w._VARIANTS), gc.get_freeze_count() > 0)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, check=True)
    ran, variants, frozen = out.stdout.split()
    assert int(ran) == int(variants) - ("osqp" not in available_solvers()) and frozen == "True"
