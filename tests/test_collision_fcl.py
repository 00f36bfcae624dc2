"""Own GJK/EPA against python-fcl (and exact Minkowski references) on random pairs.

12,000 seeded pairs: 10,000 capsule/sphere/point-vs-hull pairs in one batched query
per backend, 1,000 touching pairs built exactly, 1,000 polytope/box pairs one by one.
Separated pairs must agree with FCL to 1e-6 m; overlapping pairs are checked against
the exact depth from the Minkowski difference hull (scipy ConvexHull of all vertex
differences: depth = min over its facets of -offset), and FCL's depth against the same
reference within FCL_DEPTH_TOL_M.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from kinect2hull.collision import Box, HullSet, Polytope, query, signed_distance

#: Agreement required for separated pairs (the issue's figure).
SEPARATED_TOL_M = 1e-6
#: FCL's penetration depth is an EPA with its own tolerance (1e-6 relative in FCL 0.7);
#: on these decimetre shapes that is a few micrometres at most. Measured here on the
#: cores (zero-radius sphere/capsule, polytopes) it agrees to ~1e-12; 1e-6 m leaves room
#: for other FCL builds while still catching a wrong sign, facet or radius.
FCL_DEPTH_TOL_M = 1e-6
#: Our own depth against the exact reference: float64 rounding of decimetre shapes.
EXACT_TOL_M = 1e-12


def _scene(rng, n_hulls=100, n_caps=60, n_pts=40):
    hulls = []
    for _ in range(n_hulls):
        k = int(rng.integers(6, 49))
        v = rng.normal(size=(k, 3)) * rng.uniform(0.03, 0.15, 3)
        hulls.append(v @ _rot(rng).T + rng.uniform(-0.5, 0.5, 3))
    mid = rng.uniform(-0.5, 0.5, (n_caps, 3))
    half = rng.normal(size=(n_caps, 3)) * rng.uniform(0.0, 0.15, (n_caps, 1))
    caps = np.stack([mid - half, mid + half], axis=1)
    cap_r = rng.uniform(0.0, 0.06, n_caps)
    pts = rng.uniform(-0.5, 0.5, (n_pts, 3))
    pt_r = np.where(rng.random(n_pts) < 0.5, 0.0, rng.uniform(0.0, 0.05, n_pts))
    return hulls, caps, cap_r, pts, pt_r


def _rot(rng):
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return q * np.sign(np.linalg.det(q))


def _seg_dist(p, a, b):
    t = b - a
    tt = float(t @ t)
    u = 0.0 if tt == 0 else float(np.clip((p - a) @ t / tt, 0.0, 1.0))
    return float(np.linalg.norm(a + u * t - p))


def _exact_core_depth(core: np.ndarray, verts: np.ndarray) -> float:
    """Max facet offset of the Minkowski hull of core - verts: when <= 0 the cores
    overlap and it is their exact signed distance (minus the penetration depth)."""
    md = (core[:, None, :] - verts[None, :, :]).reshape(-1, 3)
    off = ConvexHull(md).equations[:, 3]
    return float(np.max(off))


def test_batched_primitives_vs_hulls_agree_with_fcl():
    rng = np.random.default_rng(2024)
    hulls, caps, cap_r, pts, pt_r = _scene(rng)
    hs = HullSet.from_vertices(hulls)
    ours = query(hs, caps, cap_r, pts, pt_r, activation_m=np.inf)
    ref = query(hs, caps, cap_r, pts, pt_r, activation_m=np.inf, backend="fcl")
    assert ours.distance.size == 10_000 and ours.evaluated.all() and ref.evaluated.all()
    cores = [c for c in caps] + [np.stack([p, p]) for p in pts]
    radii = np.concatenate([cap_r, pt_r])

    sep = ours.distance > 1e-9
    over = ours.distance < -1e-9
    assert sep.sum() > 5000 and over.sum() > 200  # both regimes are represented
    # separated: distance agreement
    assert np.max(np.abs(ours.distance - ref.distance)[sep]) <= SEPARATED_TOL_M
    # witness points consistent with the distance, on the surfaces
    gap = np.linalg.norm(ours.point_robot - ours.point_hull, axis=2)
    np.testing.assert_allclose(gap, np.abs(ours.distance), atol=1e-12)
    planes = [ConvexHull(v).equations for v in hulls]
    for p, h in zip(*np.nonzero(sep), strict=True):
        on_hull = planes[h][:, :3] @ ours.point_hull[p, h] + planes[h][:, 3]
        assert abs(on_hull.max()) <= 1e-12
        core = cores[p]
        surf = _seg_dist(ours.point_robot[p, h], core[0], core[1])
        assert surf == pytest.approx(radii[p], abs=1e-12)
    # overlapping: exact depth from the Minkowski hull when the cores overlap, for ours
    # and for FCL; when only the radius makes them overlap, d = d_core - r (GJK part)
    n_core = 0
    for p, h in zip(*np.nonzero(over), strict=True):
        core = cores[p][:1] if p >= len(caps) else cores[p]
        md_offset = _exact_core_depth(core, hulls[h])
        if md_offset <= 0:
            n_core += 1
            exact = md_offset - radii[p]
            assert ours.distance[p, h] == pytest.approx(exact, abs=EXACT_TOL_M)
            assert ref.distance[p, h] == pytest.approx(exact, abs=FCL_DEPTH_TOL_M)
        else:
            assert abs(ours.distance[p, h] - ref.distance[p, h]) <= SEPARATED_TOL_M
        np.testing.assert_allclose(
            ours.point_robot[p, h] - ours.point_hull[p, h],
            ours.distance[p, h] * ours.normal[p, h],
            atol=1e-12,
        )
    assert n_core > 100


def test_touching_pairs():
    rng = np.random.default_rng(7)
    hulls, *_ = _scene(rng, n_hulls=50)
    hs = HullSet.from_vertices(hulls)
    # spheres and outward capsules resting on a random facet of each hull
    pts, caps, r_pts = [], [], []
    for v in hulls:
        ch = ConvexHull(v)
        for f in rng.integers(0, len(ch.simplices), 10):
            n = ch.equations[f, :3]
            foot = v[ch.simplices[f]].mean(axis=0)
            r = rng.uniform(0.0, 0.05)
            pts.append(foot + r * n)
            r_pts.append(r)
            caps.append([foot + r * n, foot + (r + 0.1) * n])
    pts, caps, r_pts = np.array(pts), np.array(caps), np.array(r_pts)
    for backend, tol in (("gjk", 1e-12), ("fcl", 1e-9)):
        res = query(hs, caps, r_pts, pts, r_pts, activation_m=1e-6, backend=backend)
        k = len(caps)
        own = np.arange(k) // 10  # primitive i touches hull i // 10
        d_caps = res.distance[np.arange(k), own]
        d_pts = res.distance[k + np.arange(k), own]
        assert np.max(np.abs(d_caps)) <= tol
        assert np.max(np.abs(d_pts)) <= tol
    assert len(caps) + len(pts) == 1000


def test_polytope_and_box_pairs_agree_with_fcl():
    rng = np.random.default_rng(99)
    n_sep = n_over = 0
    for i in range(1000):
        a = rng.normal(size=(int(rng.integers(4, 30)), 3)) * rng.uniform(0.05, 0.3)
        if i % 4 == 0:
            m = np.eye(4)
            m[:3, :3] = _rot(rng)
            m[:3, 3] = rng.normal(scale=0.3, size=3)
            b = Box(m, rng.uniform(0.02, 0.3, 3))
            bv = b.core
        else:
            bv = rng.normal(size=(int(rng.integers(4, 30)), 3)) * rng.uniform(0.05, 0.3)
            bv = bv + rng.normal(scale=0.4, size=3)
            b = Polytope(bv)
        ours = signed_distance(Polytope(a), b)
        ref = signed_distance(Polytope(a), b, backend="fcl")
        assert np.linalg.norm(ours.point_a - ours.point_b) == pytest.approx(
            abs(ours.distance), abs=1e-12
        )
        if ours.distance > 1e-9:
            n_sep += 1
            assert abs(ours.distance - ref.distance) <= SEPARATED_TOL_M
        elif ours.distance < -1e-9:
            n_over += 1
            exact = _exact_core_depth(a, bv)
            assert ours.distance == pytest.approx(exact, abs=EXACT_TOL_M)
            assert ref.distance == pytest.approx(exact, abs=FCL_DEPTH_TOL_M)
    assert n_sep > 300 and n_over > 200
