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


def test_unique_rows_matches_numpy_unique():
    from kinect2hull.hullops import _unique_rows

    rng = np.random.default_rng(0)
    for _ in range(50):
        key = rng.integers(0, 3, size=(int(rng.integers(1, 40)), 4)).astype(float)
        _, first, inv = np.unique(key, axis=0, return_index=True, return_inverse=True)
        order = np.argsort(first)
        f2, g2 = _unique_rows(key)
        assert np.array_equal(first[order], f2)
        assert np.array_equal(np.argsort(order)[inv.reshape(-1)], g2)


@pytest.mark.parametrize("seed", range(5))
def test_hull_of_qhull_matches_hull_from_points(seed):
    from scipy.spatial import ConvexHull

    from kinect2hull.hullops import hull_of_qhull
    from kinect2hull.hulls import hull_from_points

    rng = np.random.default_rng(seed)
    pts = np.vstack([rng.normal(size=(80, 3)) * [0.05, 0.02, 0.1], _cube(0.2) - 0.1])
    ch = ConvexHull(pts)
    a = hull_of_qhull(pts, ch, "h", 0, len(pts), {"k": 1})
    b = hull_from_points(pts[ch.vertices], "h", 0, n_points=len(pts))
    assert np.array_equal(a.vertices, b.vertices)
    assert a.volume_m3 == pytest.approx(b.volume_m3, rel=1e-12)
    assert np.allclose(a.centroid, b.centroid, atol=1e-12)
    assert len(a.planes) == len(b.planes) and a.meta == {"k": 1}
    v = a.vertices
    n = np.cross(v[a.faces[:, 1]] - v[a.faces[:, 0]], v[a.faces[:, 2]] - v[a.faces[:, 0]])
    assert np.all(np.einsum("ij,ij->i", n, v[a.faces[:, 0]] - a.centroid) > 0)
    assert a.contains(pts, tol_m=1e-9).all()


def test_cross_helpers_give_numpy_cross_bit_for_bit():
    """`cross3` (two vectors) and `_cross` (rows) round as np.cross does: the callers
    (sample weights, cut axes, silhouette frames) keep their results to the bit."""
    from kinect2hull.hullops import _cross, cross3

    rng = np.random.default_rng(3)
    a = rng.normal(size=(2000, 3)) * 10.0 ** rng.uniform(-6, 3, size=(2000, 1))
    b = rng.normal(size=(2000, 3))
    assert np.array_equal(_cross(a, b), np.cross(a, b))
    for u, v in zip(a[:500], b[:500], strict=True):
        assert np.array_equal(cross3(u, v), np.cross(u, v))
    assert np.array_equal(cross3([0.0, 0.0, 1.0], [1.0, 0.0, 0.0]), [0.0, 1.0, 0.0])
