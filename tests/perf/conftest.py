"""Fixtures shared by the fast-path tests."""

from __future__ import annotations

import pytest


@pytest.fixture(params=["numpy", "compiled"])
def kernel_path(request, monkeypatch) -> str:
    """Run a test once on the numpy fast path and once on the compiled (numba) kernels."""
    from fps_qp import geometry, robot

    if request.param == "compiled" and not geometry.COMPILED:
        pytest.skip("numba not installed (or FPS_QP_NUMBA=0): no compiled kernels")
    if request.param == "numpy":
        monkeypatch.setattr(geometry, "COMPILED", False)
        monkeypatch.setattr(robot, "COMPILED", False)
    return request.param
