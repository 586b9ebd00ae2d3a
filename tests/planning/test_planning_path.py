"""Resampling and thinning of planned paths."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fps_qp.planning import path_length, resample_path, simplify_collinear

L_PATH = np.array([[0.0, 0.0], [0.01, 0.0], [0.02, 0.0], [0.03, 0.0], [0.03, 0.01], [0.03, 0.02]])


def distance_to_polyline(points: np.ndarray, polyline: np.ndarray) -> np.ndarray:
    a, b = polyline[:-1][None], polyline[1:][None]
    p = points[:, None]
    ab = b - a
    length2 = np.maximum(np.sum(ab * ab, -1), 1e-300)
    t = np.clip(np.sum((p - a) * ab, -1) / length2, 0, 1)
    return np.min(np.linalg.norm(a + t[..., None] * ab - p, axis=-1), axis=1)


def test_resample_keeps_the_ends_and_the_spacing() -> None:
    out = resample_path(L_PATH, 0.004)
    np.testing.assert_array_equal(out[0], L_PATH[0])
    np.testing.assert_array_equal(out[-1], L_PATH[-1])
    # 0.05 m in ceil(0.05 / 0.004) = 13 equal pieces of 3.85 mm
    assert out.shape == (14, 2)
    arc_position = np.where(out[:, 1] == 0, out[:, 0], 0.03 + out[:, 1])  # along the L
    np.testing.assert_allclose(np.diff(arc_position), 0.05 / 13, rtol=1e-12)
    assert np.all(np.linalg.norm(np.diff(out, axis=0), axis=1) <= 0.004)
    np.testing.assert_allclose(distance_to_polyline(out, L_PATH), 0, atol=1e-15)


@settings(max_examples=50, deadline=None)
@given(
    raw=st.lists(st.tuples(st.floats(-1, 1), st.floats(-1, 1)), min_size=2, max_size=12),
    spacing=st.floats(0.01, 0.5),
)
def test_resample_is_equally_spaced_along_the_arc(raw, spacing) -> None:
    path = np.array(raw)
    total = path_length(path)
    out = resample_path(path, spacing)
    np.testing.assert_array_equal(out[0], path[0])
    np.testing.assert_array_equal(out[-1], path[-1])
    if total == 0:
        assert out.shape == (1, 2)
        return
    pieces = out.shape[0] - 1
    assert pieces == int(np.ceil(total / spacing))
    assert total / pieces <= spacing * (1 + 1e-12)
    assert np.all(np.linalg.norm(np.diff(out, axis=0), axis=1) <= spacing * (1 + 1e-9))
    np.testing.assert_allclose(distance_to_polyline(out, path), 0, atol=1e-9)


def test_resample_rejects_bad_input() -> None:
    with pytest.raises(ValueError, match="spacing"):
        resample_path(L_PATH, 0.0)
    with pytest.raises(ValueError, match=r"shape \(r, 2\)"):
        resample_path(np.zeros((3, 3)), 0.01)
    np.testing.assert_array_equal(
        resample_path(np.array([[1.0, 2.0], [1.0, 2.0]]), 0.1), [[1.0, 2.0]]
    )


def test_simplify_collinear_keeps_the_corners_only() -> None:
    np.testing.assert_array_equal(simplify_collinear(L_PATH), L_PATH[[0, 3, 5]])
    diagonal = np.array([[0, 0], [1, 1], [2, 2], [2, 2], [3, 3], [3, 4]], dtype=float)
    np.testing.assert_array_equal(simplify_collinear(diagonal), [[0, 0], [3, 3], [3, 4]])
    back_and_forth = np.array([[0, 0], [1, 0], [0.5, 0]])
    np.testing.assert_array_equal(simplify_collinear(back_and_forth), back_and_forth)
    assert path_length(simplify_collinear(L_PATH)) == pytest.approx(path_length(L_PATH))
