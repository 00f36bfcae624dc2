"""qhull_direct: the same answers as scipy's ConvexHull, bit for bit."""

import numpy as np
import pytest
from scipy.spatial import ConvexHull, QhullError

from kinect2hull.qhull_direct import (
    hull_equations,
    hull_equations_volume_area,
    hull_vertex_index,
)


def _point_sets():
    """Random clouds, box faces with duplicate and coplanar points (the prisms the
    completion builds), 2-D sets."""
    for seed in range(8):
        g = np.random.default_rng(seed)
        yield g.normal(size=(int(g.integers(5, 400)), 3))
    g = np.random.default_rng(42)
    face = np.c_[g.random((60, 2)), np.zeros(60)]
    prism = np.vstack([face, face + [0, 0, 0.3], face[:10]])  # duplicates
    yield prism
    yield np.vstack([prism + [0.01, 0, 0], prism - [0.01, 0, 0]])
    grid = np.stack(np.meshgrid(*[np.linspace(0, 1, 4)] * 3), -1).reshape(-1, 3)
    yield grid  # many coplanar points on every facet
    for seed in range(3):
        yield np.random.default_rng(seed).random((int(30 + 40 * seed), 2))


def test_vertices_equal_convexhull_bit_for_bit():
    for pts in _point_sets():
        if pts.shape[1] != 3:
            continue
        got = hull_vertex_index(pts)
        ref = ConvexHull(pts).vertices
        assert got.dtype == ref.dtype
        np.testing.assert_array_equal(got, ref)
        assert np.all(np.diff(got) > 0)


@pytest.mark.parametrize("opts", [None, "QJ"])
def test_equations_volume_area_equal_convexhull_bit_for_bit(opts):
    for pts in _point_sets():
        ch = ConvexHull(pts, qhull_options=opts)
        b = b"" if opts is None else opts.encode()
        eq, vol, area = hull_equations_volume_area(pts, b)
        assert eq.tobytes() == ch.equations.tobytes()
        assert (vol, area) == (ch.volume, ch.area)
        assert hull_equations(pts, b).tobytes() == ch.equations.tobytes()


def test_unit_cube_known_answer():
    cube = np.stack(np.meshgrid(*[[0.0, 1.0]] * 3), -1).reshape(-1, 3)
    pts = np.vstack([cube, [[0.5, 0.5, 0.5], [0.2, 0.7, 0.4]]])  # two inside
    np.testing.assert_array_equal(hull_vertex_index(pts), np.arange(8))
    eq, vol, area = hull_equations_volume_area(pts)
    assert vol == pytest.approx(1.0) and area == pytest.approx(6.0)
    assert np.all(pts @ eq[:, :3].T + eq[:, 3] <= 1e-12)


def test_flat_and_too_few_points_raise_as_convexhull_does():
    flat = np.c_[np.random.default_rng(0).random((20, 2)), np.zeros(20)]
    for pts in (flat, flat[:3]):
        with pytest.raises(QhullError):
            ConvexHull(pts)
        with pytest.raises(QhullError):
            hull_vertex_index(pts)
        with pytest.raises(QhullError):
            hull_equations_volume_area(pts)
    with pytest.raises(ValueError, match="shape"):
        hull_vertex_index(np.zeros(6))


def test_repeated_sets_are_answered_by_value():
    """A repeated large set gets the same answer from the cache; a set with one
    coordinate changed (same shape) is hulled anew; answers are copies."""
    import kinect2hull.qhull_direct as qd

    g = np.random.default_rng(11)
    pts = g.normal(size=(qd._CACHE_MIN_POINTS + 50, 3))
    first = hull_vertex_index(pts)
    first[:] = -1  # the caller's copy
    again = hull_vertex_index(pts.copy())
    np.testing.assert_array_equal(again, ConvexHull(pts).vertices)
    moved = pts.copy()
    far = int(np.argmax(np.linalg.norm(moved, axis=1)))
    moved[far] *= 0.01  # a vertex pulled inside
    got = hull_vertex_index(moved)
    np.testing.assert_array_equal(got, ConvexHull(moved).vertices)
    assert far in again and far not in got
    for seed in range(qd._CACHE_SIZE + 5):  # more sets than are kept
        hull_vertex_index(np.random.default_rng(seed).normal(size=(150, 3)))
    assert len(qd._cache) == qd._CACHE_SIZE
    np.testing.assert_array_equal(hull_vertex_index(pts), ConvexHull(pts).vertices)


def test_without_the_private_class_convexhull_gives_the_same_answers(monkeypatch):
    """A scipy release without `_Qhull` as used here (`_probe` fails) falls back to
    ConvexHull: the same vertex indices, planes, volume and area (and `QhullError`)."""
    import kinect2hull.qhull_direct as qd

    sets = [p for p in _point_sets() if p.shape[1] == 3]
    direct = [
        (qd.hull_vertex_index(p, b"QJ"), *qd.hull_equations_volume_area(p)) for p in sets
    ]
    assert qd._DIRECT  # this scipy has it
    monkeypatch.setattr(qd, "_DIRECT", False)
    monkeypatch.setattr(qd, "_cache", type(qd._cache)())  # no cached answers
    for p, (idx, eq, vol, area) in zip(sets, direct, strict=True):
        np.testing.assert_array_equal(qd.hull_vertex_index(p, b"QJ"), idx)
        eq2, vol2, area2 = qd.hull_equations_volume_area(p)
        np.testing.assert_array_equal(eq2, eq)
        assert (vol2, area2) == (vol, area)
        np.testing.assert_array_equal(qd.hull_equations(p), eq)
    with pytest.raises(QhullError):
        qd.hull_equations(np.c_[np.random.default_rng(0).random((20, 2)), np.zeros(20)])
