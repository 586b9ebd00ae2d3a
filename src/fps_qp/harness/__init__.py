"""The comparison harness: sweep configs over axes, run each cell in its own process, tabulate.

``fps-qp compare SPEC.yaml --out DIR`` is the command line; in Python::

    from fps_qp.harness import compare, load_spec
    outcome = compare(load_spec("experiments/paper_tables.yaml"), jobs=1, progress=True)

* :mod:`.comparison`: :func:`compare`, the sweep itself (its lock, resume, tables, charts);
* :mod:`.spec`: the spec format (axes, named override bundles, exclusions, controls, tables)
  and its validation (:mod:`.spec_values`: the checks of single values);
* :mod:`.plan`: cells, their resolved configs and run keys;
* :mod:`.executors`: a local process pool with per-run deadlines, or a Dask cluster;
* :mod:`.worker`: one run, as its process executes it;
* :mod:`.records`: ``runs.csv``, ``row.json``, ``sessions.json``;
* :mod:`.summary`: ``summary.md``;
* :mod:`.machine`: CPU, cores, versions.
"""

from ..lazy import lazy_names

# The submodules load on first use (PEP 562): ``fps-qp --help`` imports .cli, and with it
# this package, without the configs, the planner and the solvers.
_LAZY = {"CompareOutcome": "comparison", "compare": "comparison", "Cell": "plan", "RunTask": "plan",
         "build_cells": "plan", "run_key": "plan", "CompareSpec": "spec", "load_spec": "spec",
         "spec_from_dict": "spec"}
__getattr__, __dir__ = lazy_names(__name__, _LAZY, globals())

__all__ = ["CompareOutcome", "CompareSpec", "Cell", "RunTask", "build_cells", "compare", "load_spec",
           "run_key", "spec_from_dict"]
