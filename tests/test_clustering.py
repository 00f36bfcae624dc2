"""clustering.attach_small_clusters against the member-by-member loop it replaced."""

import numpy as np
from scipy.spatial import cKDTree

from kinect2hull.clustering import attach_small_clusters


def _loop_reference(points, clusters, small, tolerance_m):
    """The per-member loop (the first strictly nearest other point wins)."""
    if len(clusters) < 2 or not any(len(c) < small for c in clusters):
        return clusters
    tol = np.broadcast_to(np.asarray(tolerance_m, dtype=np.float64), (len(points),))
    owner = -np.ones(len(points), dtype=np.int64)
    for k, c in enumerate(clusters):
        owner[c] = k
    members = [np.asarray(c) for c in clusters]
    inside = np.flatnonzero(owner >= 0)
    tree = cKDTree(points[inside])
    r_max = float(tol[inside].max())
    for k in sorted(range(len(clusters)), key=lambda k: len(clusters[k])):
        c = members[k]
        if len(c) == 0 or len(c) >= small:
            continue
        best, to = np.inf, -1
        for a, near in zip(c, tree.query_ball_point(points[c], r_max), strict=True):
            nb = inside[np.asarray(near, dtype=np.int64)]
            nb = nb[owner[nb] != k]
            if len(nb) == 0:
                continue
            d = np.linalg.norm(points[nb] - points[a], axis=1)
            ok = d <= np.maximum(tol[a], tol[nb])
            if ok.any() and d[ok].min() < best:
                best, to = float(d[ok].min()), int(owner[nb[ok][np.argmin(d[ok])]])
        if to < 0:
            continue
        members[to] = np.sort(np.concatenate([members[to], c]))
        owner[c] = to
        members[k] = c[:0]
    out = [c for c in members if len(c)]
    return sorted(out, key=lambda c: (-len(c), int(c[0])))


def _random_clusters(rng, grid: bool):
    n = int(rng.integers(60, 400))
    pts = rng.integers(0, 12, (n, 3)) * 0.01 if grid else rng.random((n, 3)) * 0.15
    lab = rng.integers(0, int(rng.integers(2, 9)), n)
    lab[rng.random(n) < 0.5] = -1  # points in no cluster
    clusters = [np.flatnonzero(lab == k) for k in range(lab.max() + 1)]
    return pts, [c for c in clusters if len(c)]


def test_equals_the_member_loop_also_on_ties():
    """Grid points (many equal distances: the tie-breaking decides) and random
    ones, scalar and per-point tolerances."""
    joined = 0
    for seed in range(60):
        rng = np.random.default_rng(seed)
        pts, cl = _random_clusters(rng, grid=seed % 2 == 0)
        small = int(max(len(c) for c in cl)) + 1 if seed % 3 == 0 else 30
        tol = 0.012 if seed % 4 < 2 else rng.uniform(0.005, 0.02, len(pts))
        got = attach_small_clusters(pts, cl, small, tol)
        ref = _loop_reference(pts, cl, small, tol)
        assert [c.tolist() for c in got] == [c.tolist() for c in ref]
        joined += len(cl) - len(got)
    assert joined > 20  # the cases do join clusters


def test_two_touching_and_one_far_cluster():
    big = np.c_[np.linspace(0, 0.5, 60), np.zeros(60), np.zeros(60)]
    touch = np.array([[0.51, 0.0, 0.0], [0.52, 0.0, 0.0]])  # 1 cm past its end
    far = np.array([[2.0, 0.0, 0.0], [2.01, 0.0, 0.0]])
    pts = np.vstack([big, touch, far])
    cl = [np.arange(60), np.array([60, 61]), np.array([62, 63])]
    out = attach_small_clusters(pts, cl, small=5, tolerance_m=0.015)
    assert [c.tolist() for c in out] == [list(range(62)), [62, 63]]


def test_compiled_organised_clusters_equal_numpy():
    """The compiled edge search links the same grid neighbours as the numpy passes:
    the same components, with a scalar and with per-node tolerances (some exactly
    at the tolerance, where the rounding of the squared distance decides)."""
    from kinect2hull.clustering import organised_clusters

    h, w = 30, 40
    split = 0
    for seed in range(30):
        g = np.random.default_rng(seed)
        uu, vv = np.meshgrid(np.arange(w), np.arange(h))
        z = 1.0 + 0.3 * (uu > 20) + g.normal(0, 0.004, (h, w))
        pts = np.stack([uu * 0.002 * z, vv * 0.002 * z, z], -1).reshape(-1, 3)
        idx = np.flatnonzero(g.random(h * w) < 0.8)
        tol = g.uniform(0.003, 0.02, len(idx))
        d = np.linalg.norm(pts[idx[1:]] - pts[idx[:-1]], axis=1)
        tol[:-1:3] = d[::3]  # exactly the distance to the next node
        for kw in ({"node_tolerance_m": tol}, {}):
            for r in (1, 2):
                got = organised_clusters(pts, (h, w), idx, 0.01, r, **kw)
                ref = organised_clusters(pts, (h, w), idx, 0.01, r, **kw, compiled=False)
                np.testing.assert_array_equal(got, ref)
                split += int(got.max()) > 0
    assert split > 20  # the depth step splits the frames into several components
