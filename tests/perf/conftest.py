"""Fixtures shared by the fast-path tests."""

from __future__ import annotations

import pytest


def interpret_kernels(monkeypatch, *modules) -> None:
    """Replace every compiled kernel of ``modules`` by its own Python source (``py_func``).

    A kernel that calls another one looks it up in its module, so the interpreted kernels
    call interpreted kernels too: the whole path runs as it does without numba.
    """
    for module in modules:
        for name, value in list(vars(module).items()):
            if hasattr(value, "py_func"):
                monkeypatch.setattr(module, name, value.py_func)


@pytest.fixture(params=["interpreted", "compiled"])
def kernel_path(request, monkeypatch) -> str:
    """Run a test once on the compiled (numba) kernels of the kinematics and geometry and
    once on the same kernels interpreted (the path without numba)."""
    from fps_qp import compiled, geometry, kinematics

    if request.param == "compiled" and not compiled.COMPILED:
        pytest.skip("numba not installed (or FPS_QP_NUMBA=0): no compiled kernels")
    if request.param == "interpreted":
        interpret_kernels(monkeypatch, geometry, kinematics)
    return request.param
