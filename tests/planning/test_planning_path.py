"""The taut-path step, resampling and thinning of planned paths, in 2-D and 3-D."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fps_qp.planning import path_length, pull_taut, resample_path, simplify_collinear
from fps_qp.scene import Obstacle
from tests.planning.conftest import DIMENSIONS, pair_clearance, sphere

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
    ndim=st.sampled_from(DIMENSIONS),
    raw=st.lists(st.tuples(*[st.floats(-1, 1)] * 3), min_size=2, max_size=12),
    spacing=st.floats(0.01, 0.5),
)
def test_resample_is_equally_spaced_along_the_arc(ndim, raw, spacing) -> None:  # type: ignore[no-untyped-def]
    path = np.array(raw)[:, :ndim]
    total = path_length(path)
    out = resample_path(path, spacing)
    np.testing.assert_array_equal(out[0], path[0])
    np.testing.assert_array_equal(out[-1], path[-1])
    if total == 0:
        assert out.shape == (1, ndim)
        return
    pieces = out.shape[0] - 1
    assert pieces == int(np.ceil(total / spacing))
    assert total / pieces <= spacing * (1 + 1e-12)
    assert np.all(np.linalg.norm(np.diff(out, axis=0), axis=1) <= spacing * (1 + 1e-9))
    np.testing.assert_allclose(distance_to_polyline(out, path), 0, atol=1e-9)


def test_resampled_chords_cut_the_corners_of_a_3d_path() -> None:
    path = np.array([[0, 0, 0], [0.1, 0, 0], [0.1, 0.05, 0.02]], dtype=float)
    out = resample_path(path, 0.01)
    np.testing.assert_array_equal(out[0], path[0])
    np.testing.assert_array_equal(out[-1], path[-1])
    steps = np.linalg.norm(np.diff(out, axis=0), axis=1)
    assert steps.max() <= 0.01 + 1e-12
    assert path_length(path) - 0.01 < steps.sum() < path_length(path)


def test_resample_rejects_bad_input() -> None:
    with pytest.raises(ValueError, match="spacing"):
        resample_path(L_PATH, 0.0)
    with pytest.raises(ValueError, match=r"shape \(r, d\) with d = 2 or 3"):
        resample_path(np.zeros((3, 4)), 0.01)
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
    spatial = np.array([[0, 0, 0], [1, 1, 1], [2, 2, 2], [2, 2, 3], [2, 2, 4]], dtype=float)
    np.testing.assert_array_equal(simplify_collinear(spatial), spatial[[0, 2, 4]])


@settings(max_examples=40, deadline=None)
@given(
    ndim=st.sampled_from(DIMENSIONS),
    walk=st.lists(st.tuples(*[st.integers(-1, 1)] * 3), min_size=2, max_size=40),
    centres=st.lists(st.tuples(*[st.floats(-0.1, 0.1)] * 3), min_size=0, max_size=4),
    spheres=st.booleans(),
)
def test_pull_taut_never_comes_closer_than_the_stretch_it_replaces(ndim, walk, centres, spheres) -> None:  # type: ignore[no-untyped-def]
    """Each shortcut keeps at least the least clearance of the waypoints it skips (from the
    one after its start on), checked by an independent segment clearance."""
    steps = np.array(walk, dtype=float)[:, :ndim]
    steps[:, 0] = 1.0  # monotone in x: every waypoint is found again by its position
    path = 0.01 * np.cumsum(steps, axis=0) - 0.1
    obstacles = [sphere(*c, 0.005) if spheres else Obstacle(c[:2], 0.005) for c in centres]
    taut = pull_taut(path, obstacles)
    kept = [int(np.flatnonzero(np.all(path == p, axis=1))[0]) for p in taut]
    assert kept[0] == 0 and kept[-1] == len(path) - 1 and kept == sorted(kept)
    if not obstacles:
        return
    point = pair_clearance(path, path, obstacles).min(axis=1)
    for a, b in zip(kept[:-1], kept[1:]):
        if b == a + 1:
            continue  # grid steps are kept as they are
        shortcut = pair_clearance(path[a][None], path[b][None], obstacles).min()
        assert shortcut >= point[a + 1:b + 1].min() - 1e-12
    assert path_length(taut) <= path_length(path) + 1e-12
