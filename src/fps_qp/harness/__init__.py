"""The comparison harness: sweep configs over axes, run each cell in its own process, tabulate.

``fps-qp compare SPEC.yaml --out DIR`` is the command line; in Python::

    from fps_qp.harness import compare, load_spec
    outcome = compare(load_spec("experiments/paper_tables.yaml"), jobs=1, progress=True)

* :mod:`.spec`: the spec format (axes, named override bundles, exclusions, controls, tables)
  and its validation (:mod:`.spec_values`: the checks of single values);
* :mod:`.plan`: cells, their resolved configs and run keys;
* :mod:`.executors`: a local process pool with per-run deadlines, or a Dask cluster;
* :mod:`.worker`: one run, as its process executes it;
* :mod:`.records`: ``runs.csv``, ``row.json``, ``sessions.json``;
* :mod:`.summary`: ``summary.md``;
* :mod:`.machine`: CPU, cores, versions.
"""

from .compare import CompareOutcome, compare
from .plan import Cell, RunTask, build_cells, run_key
from .spec import CompareSpec, load_spec, spec_from_dict

__all__ = ["CompareOutcome", "CompareSpec", "Cell", "RunTask", "build_cells", "compare", "load_spec",
           "run_key", "spec_from_dict"]
