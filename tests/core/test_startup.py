"""Start-up stays light: ``import fps_qp`` and ``fps-qp --help`` load no QP backend,
Pinocchio, matplotlib or numba (issue 12). The checks read ``sys.modules`` of a fresh
interpreter; the time it takes belongs in benchmarks/, not here."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

#: Modules (and their submodules) that only the code that needs them may import.
HEAVY = ("qpsolvers", "daqp", "osqp", "proxsuite", "quadprog", "scipy.sparse", "pinocchio", "matplotlib", "numba")

_LOADED = """
import json, sys
{code}
heavy = {heavy!r}
print(json.dumps(sorted({{m for m in sys.modules for h in heavy if m == h or m.startswith(h + ".")}})))
"""


def _loaded_after(code: str) -> list[str]:
    """The heavy modules a fresh interpreter holds after running ``code``."""
    script = _LOADED.format(code=code, heavy=HEAVY)
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_import_fps_qp_loads_nothing_heavy() -> None:
    assert _loaded_after("import fps_qp") == []


def test_the_lazy_public_names_still_resolve() -> None:
    code = ("import fps_qp\n"
            "names = [getattr(fps_qp, n) for n in fps_qp.__all__]\n"
            "assert fps_qp.Controller.__name__ == 'Controller' and callable(fps_qp.run)\n"
            "assert set(fps_qp.__all__) <= set(dir(fps_qp))\n")
    assert "pinocchio" in _loaded_after(code)   # the names are real: Controller brought its robot in


def test_an_unknown_name_is_an_attribute_error() -> None:
    import fps_qp

    with pytest.raises(AttributeError, match="no attribute 'Nope'"):
        fps_qp.Nope  # noqa: B018
    assert not hasattr(fps_qp.config, "nope")     # a submodule read as an attribute still works


def test_a_submodule_reads_as_an_attribute_after_import_fps_qp() -> None:
    # The subprocess fails (check=True) if the assertion does.
    _loaded_after("import fps_qp\nassert fps_qp.config.load_config is fps_qp.load_config\n"
                  "assert fps_qp.results.read_run\n")


def test_the_robot_task_and_solver_modules_load_no_kernel() -> None:
    # What the config schema and the result reader import for types, names and paths.
    assert _loaded_after("import fps_qp.robot, fps_qp.tasks.base, fps_qp.methods.solvers, fps_qp.methods") == []


def test_help_loads_nothing_heavy() -> None:
    code = ("from fps_qp.cli import main\n"
            "import contextlib, io\n"
            "with contextlib.redirect_stdout(io.StringIO()):\n"
            "    try:\n"
            "        main(['--help'])\n"
            "    except SystemExit:\n"
            "        pass\n")
    assert _loaded_after(code) == []


def test_help_lists_every_subcommand_module() -> None:
    out = subprocess.run([sys.executable, "-m", "fps_qp.cli", "--help"], capture_output=True, text=True,
                         timeout=120, check=True).stdout
    for command in ("run", "urdf", "config-keys", "solvers", "compare", "plot"):
        assert command in out
