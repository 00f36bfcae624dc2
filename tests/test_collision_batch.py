"""Batched robot-vs-hulls queries: broadphase soundness, agreement with single pairs."""

from __future__ import annotations

import numpy as np
import pytest

from kinect2hull.collision import (
    STATUS_SKIPPED,
    Capsule,
    HullSet,
    Point,
    Polytope,
    Sphere,
    lower_bounds,
    query,
    signed_distance,
)
from kinect2hull.errors import ConfigError
from kinect2hull.hulls import hull_from_points


def _scene(seed=0, n_hulls=24):
    rng = np.random.default_rng(seed)
    hulls = [
        hull_from_points(
            rng.normal(size=(int(rng.integers(10, 60)), 3)) * 0.08
            + rng.uniform(-0.6, 0.6, 3),
            f"h{j}",
            j,
        )
        for j in range(n_hulls)
    ]
    mid = rng.uniform(-0.7, 0.7, (9, 3))
    half = rng.normal(size=(9, 3)) * 0.1
    caps = np.stack([mid - half, mid + half], axis=1)
    cap_r = rng.uniform(0.01, 0.06, 9)
    pts = rng.uniform(-0.7, 0.7, (15, 3))
    return hulls, caps, cap_r, pts


def test_broadphase_never_skips_a_closer_pair():
    for seed in range(5):
        hulls, caps, cap_r, pts = _scene(seed)
        hs = HullSet.from_hulls(hulls)
        full = query(hs, caps, cap_r, pts, activation_m=np.inf)
        assert full.evaluated.all()
        prims = np.concatenate([caps, np.repeat(pts[:, None], 2, axis=1)])
        radii = np.concatenate([cap_r, np.zeros(len(pts))])
        # the bounds the broadphase uses are lower bounds (of the distance clamped at
        # 0: the AABB gap is never negative)
        lb = lower_bounds(hs, prims, radii)
        assert np.all(lb <= np.maximum(full.distance, 0.0) + 1e-12)
        for act in (0.0, 0.02, 0.1, 0.3):
            res = query(hs, caps, cap_r, pts, activation_m=act)
            skipped = res.status == STATUS_SKIPPED
            assert np.all(full.distance[skipped] > act)
            assert np.all(np.isinf(res.distance[skipped]))
            assert np.all(np.isnan(res.normal[skipped]))
            ev = ~skipped
            np.testing.assert_array_equal(res.distance[ev], full.distance[ev])
            # every pair within activation was evaluated
            assert np.all(ev[full.distance <= act])
            if act == 0.1:
                assert 0 < skipped.sum() < skipped.size  # the broadphase did prune


def test_query_matches_single_pairs_and_nearest():
    hulls, caps, cap_r, pts = _scene(3)
    hs = HullSet.from_hulls(hulls)
    pt_r = np.full(len(pts), 0.02)
    res = query(hs, caps, cap_r, pts, pt_r, activation_m=np.inf)
    assert res.distance.shape == (len(caps) + len(pts), len(hulls))
    assert (res.n_capsules, res.n_points) == (len(caps), len(pts))
    shapes = [Capsule(c[0], c[1], r) for c, r in zip(caps, cap_r, strict=True)]
    shapes += [Sphere(p, 0.02) for p in pts]
    for i, s in enumerate(shapes):
        for j, h in enumerate(hulls):
            c = signed_distance(s, Polytope.from_hull(h))
            assert res.distance[i, j] == pytest.approx(c.distance, abs=1e-12)
            np.testing.assert_allclose(res.point_robot[i, j], c.point_a, atol=1e-9)
            np.testing.assert_allclose(res.point_hull[i, j], c.point_b, atol=1e-9)
        assert res.nearest_hull[i] == int(np.argmin(res.distance[i]))
        assert res.nearest_distance[i] == res.distance[i].min()
    # normals point from the hull toward the primitive and are unit
    np.testing.assert_allclose(np.linalg.norm(res.normal, axis=2), 1.0, atol=1e-12)
    np.testing.assert_allclose(
        res.point_robot - res.point_hull, res.distance[..., None] * res.normal, atol=1e-12
    )
    assert res.colliding.any() and not res.colliding.all()
    assert res.any_collision


def test_point_inside_hull_uses_exact_depth():
    h = hull_from_points(np.random.default_rng(1).normal(size=(40, 3)), "h", 0)
    hs = HullSet.from_hulls([h])
    p = h.centroid + 0.05
    res = query(hs, points=p[None], activation_m=0.0)
    assert res.distance[0, 0] == pytest.approx(
        h.signed_distance_bound(p[None])[0], abs=1e-12
    )
    n = res.normal[0, 0]
    # moving the point along the normal by the depth brings it to the surface
    moved = p - res.distance[0, 0] * n
    assert abs(h.signed_distance_bound(moved[None])[0]) <= 1e-12
    assert signed_distance(Point(p), Polytope.from_hull(h)).distance == pytest.approx(
        res.distance[0, 0], abs=1e-12
    )


def test_fcl_backend_same_interface():
    hulls, caps, cap_r, pts = _scene(4)
    hs = HullSet.from_hulls(hulls)
    ours = query(hs, caps, cap_r, pts, activation_m=0.15)
    ref = query(hs, caps, cap_r, pts, activation_m=0.15, backend="fcl")
    within = np.isfinite(ref.distance) & (ref.distance <= 0.15)
    assert within.sum() > 10
    assert np.all(ours.evaluated[within])
    assert np.max(np.abs(ours.distance[within] - ref.distance[within])) <= 1e-9
    np.testing.assert_array_equal(ours.nearest_hull, ref.nearest_hull)


def test_empty_inputs_and_errors():
    hulls, caps, cap_r, pts = _scene(0, n_hulls=3)
    hs = HullSet.from_hulls(hulls)
    res = query(hs, points=pts)
    assert res.distance.shape == (len(pts), 3)
    res = query(hs)
    assert res.distance.shape == (0, 3)
    res = query(HullSet.from_vertices([]), caps, cap_r)
    assert res.distance.shape == (len(caps), 0)
    assert np.all(res.nearest_hull == -1)
    with pytest.raises(ValueError, match="capsules: expected shape"):
        query(hs, caps[:, 0], cap_r)
    with pytest.raises(ValueError, match="capsule_radii"):
        query(hs, caps, cap_r[:2])
    with pytest.raises(ValueError, match="radii: must be >= 0"):
        query(hs, caps, -cap_r)
    with pytest.raises(ValueError, match="NaN"):
        query(hs, points=np.full((1, 3), np.nan))
    with pytest.raises(ValueError, match="activation_m"):
        query(hs, points=pts, activation_m=float("nan"))
    with pytest.raises(ConfigError, match="backend"):
        query(hs, points=pts, backend="ode")
    with pytest.raises(ValueError, match="ids"):
        HullSet.from_vertices([hulls[0].vertices], ids=["a", "b"])
    # result arrays are read-only snapshots
    with pytest.raises(ValueError):
        query(hs, points=pts).distance[0, 0] = 1.0


def test_warm_up_runs():
    from kinect2hull.collision import warm_up

    warm_up()
