"""The segment-segment distance of the self-collision check against an independent search,
degenerate segments (a point at either end) included."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from fps_qp.geometry import _segment_distance

_segment_distance = getattr(_segment_distance, "py_func", _segment_distance)


def _point_segment(p: np.ndarray, b0: np.ndarray, b1: np.ndarray) -> float:
    d = b1 - b0
    t = 0.0 if d @ d == 0 else min(max((p - b0) @ d / (d @ d), 0.0), 1.0)
    return float(np.linalg.norm(p - (b0 + t * d)))


def _reference(a0, a1, b0, b1) -> float:
    """Golden-section search over the point on a (the distance to b is convex along it)."""
    lo, hi = 0.0, 1.0
    f = lambda s: _point_segment(a0 + s * (a1 - a0), b0, b1)  # noqa: E731
    for _ in range(200):
        m1, m2 = lo + (hi - lo) * 0.382, hi - (hi - lo) * 0.382
        lo, hi = (lo, m2) if f(m1) <= f(m2) else (m1, hi)
    return min(f(lo), f(0.0), f(1.0))


coordinate = st.floats(-1, 1, allow_nan=False)
point = st.lists(coordinate, min_size=3, max_size=3).map(np.array)


@settings(max_examples=300, deadline=None)
@given(point, point, point, point, st.sampled_from(["both", "a point", "b point", "both points"]))
def test_segment_distance_equals_a_search(a0, a1, b0, b1, kind):
    if kind in ("a point", "both points"):
        a1 = a0.copy()
    if kind in ("b point", "both points"):
        b1 = b0.copy()
    # A segment of length <= 1e-9 m (squared length <= 1e-18) counts as its start point, so
    # the kernel may be off by that length (hypothesis found a0 = (0, 0, 1e-9), a1 = b0 = b1 = 0).
    assert abs(_segment_distance(a0, a1, b0, b1) - _reference(a0, a1, b0, b1)) <= 1e-9 + 1e-12


def test_a_segment_against_a_point_at_its_end():
    # The case that was wrong: the second segment has zero length (1.0 instead of 0).
    a0, a1, b = np.array([0.0, 0, 1]), np.zeros(3), np.zeros(3)
    assert _segment_distance(a0, a1, b, b) == 0.0
    assert _segment_distance(b, b, a0, a1) == 0.0
