"""Bounded-vertex hulls, exact plane offsets, union volume."""

from __future__ import annotations

import numpy as np
import pytest

from kinect2hull.errors import DataError
from kinect2hull.hullops import bounded_hull, inflate_hull, inside_any, union_volume_mc


def _cube(s=0.1, o=(0.0, 0.0, 0.0)):
    return np.array([[x, y, z] for x in (0, s) for y in (0, s) for z in (0, s)]) + o


def _sphere(n=2000, r=0.05, seed=0):
    p = np.random.default_rng(seed).normal(size=(n, 3))
    return r * p / np.linalg.norm(p, axis=1, keepdims=True)


def test_exact_hull_when_under_cap():
    h = bounded_hull(_cube(), "c", 0)
    assert len(h.vertices) == 8 and len(h.planes) == 6
    assert h.volume_m3 == pytest.approx(1e-3, rel=1e-12)
    assert h.meta["vertex_capped"] is False


@pytest.mark.parametrize("cap", [8, 16, 64])
def test_vertex_cap_keeps_every_point_inside(cap):
    pts = _sphere()
    h = bounded_hull(pts, "s", 0, max_vertices=cap)
    assert len(h.vertices) <= cap
    assert h.contains(pts, tol_m=1e-9).all()
    exact = 4 / 3 * np.pi * 0.05**3
    assert h.volume_m3 >= 0.9 * exact  # contains the (inscribed) point set's hull
    assert h.meta["vertex_capped"] is True


def test_margin_offsets_planes_exactly():
    m = 0.01
    h = bounded_hull(_cube(), "c", 0, margin_m=m)
    assert h.volume_m3 == pytest.approx((0.1 + 2 * m) ** 3, rel=1e-9)
    # every point within the margin of the original cube is inside (conservative offset)
    rng = np.random.default_rng(1)
    x = rng.uniform(-m, 0.1 + m, size=(5000, 3))
    assert h.contains(x, tol_m=1e-9).all()


def test_margin_on_curved_hull_contains_minkowski_sum():
    pts = _sphere(500)
    m = 0.005
    h = bounded_hull(pts, "s", 0, margin_m=m, max_vertices=64)
    assert len(h.vertices) <= 64
    # p + m u for every input point p and unit u is in the Minkowski sum: inside
    u = _sphere(len(pts), r=1.0, seed=3)
    assert h.contains(pts + m * u, tol_m=1e-9).all()
    assert h.contains(pts + m * 0.999 * pts / 0.05, tol_m=1e-9).all()
    g = inflate_hull(bounded_hull(pts, "s", 0, max_vertices=512), m)
    assert g.contains(pts + m * u, tol_m=1e-9).all()


def test_degenerate_input_raises():
    flat = np.random.default_rng(0).random((50, 3)) * [1, 1, 0]
    with pytest.raises(DataError, match="degenerate"):
        bounded_hull(flat, "f", 0)
    with pytest.raises(DataError, match="at least 4"):
        bounded_hull(_cube()[:3], "f", 0)


def test_union_volume_of_overlapping_cubes():
    a = bounded_hull(_cube(0.1), "a", 0)
    b = bounded_hull(_cube(0.1, (0.05, 0.0, 0.0)), "b", 0)
    vol, se = union_volume_mc([a, b], np.random.default_rng(0), 200_000)
    assert abs(vol - 1.5e-3) < 4 * se + 1e-12
    assert inside_any(
        [a, b], np.array([[0.12, 0.05, 0.05], [0.2, 0.05, 0.05]])
    ).tolist() == [
        True,
        False,
    ]
