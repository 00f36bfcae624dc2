"""Own GJK/EPA on analytic cases, invariances and degenerate inputs."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from kinect2hull.collision import (
    STATUS_MAX_ITERATIONS,
    STATUS_OVERLAP,
    STATUS_SEPARATED,
    Box,
    Capsule,
    Point,
    Polytope,
    Sphere,
    signed_distance,
    support,
)
from kinect2hull.errors import ConfigError
from kinect2hull.hulls import hull_from_points
from kinect2hull.transforms import rotation_about_axis

CUBE = np.array(
    [[x, y, z] for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)]
)
S2 = np.sqrt(2.0)
S3 = np.sqrt(3.0)


def pose(rot=None, t=(0.0, 0.0, 0.0)) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = np.eye(3) if rot is None else rot
    m[:3, 3] = t
    return m


def random_pose(rng) -> np.ndarray:
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    w, x, y, z = q
    rot = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )
    return pose(rot, rng.uniform(-2, 2, 3))


def assert_consistent(c, tol=1e-9):
    """point_a - point_b == distance * normal, unit normal."""
    assert np.linalg.norm(c.normal) == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(c.point_a - c.point_b, c.distance * c.normal, atol=tol)


def exact_polytope_depth(a: np.ndarray, b: np.ndarray) -> float:
    """Signed distance of overlapping polytopes from the Minkowski difference hull."""
    md = (a[:, None, :] - b[None, :, :]).reshape(-1, 3)
    off = ConvexHull(md).equations[:, 3]
    assert np.all(off <= 1e-12), "origin must be inside the difference"
    return float(np.max(off))


# --- analytic cases ---------------------------------------------------------------


@pytest.mark.parametrize(
    "d, r1, r2", [(3.0, 1.0, 0.5), (1.2, 1.0, 0.5), (0.0, 0.3, 0.2), (1.5, 1.0, 0.5)]
)
def test_sphere_sphere(d, r1, r2):
    u = np.array([1.0, 2.0, -2.0]) / 3.0
    a = Sphere(u * d + [0.1, 0.2, 0.3], r1)
    b = Sphere([0.1, 0.2, 0.3], r2)
    c = signed_distance(a, b)
    assert c.distance == pytest.approx(d - r1 - r2, abs=1e-14)
    assert_consistent(c)
    assert np.linalg.norm(c.point_a - a.center) == pytest.approx(r1, abs=1e-14)
    assert np.linalg.norm(c.point_b - b.center) == pytest.approx(r2, abs=1e-14)
    if d > 0:
        np.testing.assert_allclose(c.normal, u, atol=1e-14)


@pytest.mark.parametrize("gap", [0.25, 1e-6, -0.1])
def test_box_box_face(gap):
    a = Box(np.eye(4), [0.5, 0.5, 0.5])
    b = Box(pose(t=(1.0 + gap, 0.2, -0.1)), [0.5, 0.5, 0.5])
    c = signed_distance(b, a)
    assert c.distance == pytest.approx(gap, abs=1e-14)
    np.testing.assert_allclose(c.normal, [1, 0, 0], atol=1e-14)
    assert_consistent(c)


@pytest.mark.parametrize("gap", [0.3, 1e-7])
def test_box_box_edge_face(gap):
    # B turned 45 deg about z presents its vertical edge to A's +x face
    a = Box(np.eye(4), [0.5, 0.5, 0.5])
    rz = rotation_about_axis([0, 0, 1], np.pi / 4)
    b = Box(pose(rz, (0.5 + 0.5 * S2 + gap, 0.0, 0.0)), [0.5, 0.5, 0.5])
    c = signed_distance(b, a)
    assert c.distance == pytest.approx(gap, abs=1e-14)
    assert c.point_a[0] == pytest.approx(0.5 + gap, abs=1e-14)
    assert_consistent(c)


@pytest.mark.parametrize("gap", [0.3, 1e-7, -0.05])
def test_box_box_edge_edge(gap):
    # A: vertical edge at x = +sqrt(2)/2; B: horizontal edge along y at its -x side
    ra = rotation_about_axis([0, 0, 1], np.pi / 4)
    rb = rotation_about_axis([0, 1, 0], np.pi / 4)
    a = Box(pose(ra), [0.5, 0.5, 0.5])
    b = Box(pose(rb, (S2 + gap, 0.0, 0.0)), [0.5, 0.5, 0.5])
    c = signed_distance(b, a)
    assert c.distance == pytest.approx(gap, abs=1e-13)
    np.testing.assert_allclose(np.abs(c.normal), [1, 0, 0], atol=1e-12)
    assert_consistent(c)


@pytest.mark.parametrize("gap", [0.4, 1e-8])
def test_box_box_vertex_face(gap):
    # B's body diagonal along -x: its vertex at distance sqrt(3)/2 from its centre
    axis = np.cross([1.0, 1.0, 1.0], [1.0, 0.0, 0.0])
    rb = rotation_about_axis(axis, np.arccos(1 / S3))  # (1,1,1)/sqrt3 -> +x
    corner = rb @ np.array([-0.5, -0.5, -0.5])
    np.testing.assert_allclose(corner, [-0.5 * S3, 0, 0], atol=1e-14)
    a = Box(np.eye(4), [0.5, 0.5, 0.5])
    b = Box(pose(rb, (0.5 + 0.5 * S3 + gap, 0.1, 0.2)), [0.5, 0.5, 0.5])
    c = signed_distance(b, a)
    assert c.distance == pytest.approx(gap, abs=1e-14)
    np.testing.assert_allclose(c.point_a, [0.5 + gap, 0.1, 0.2], atol=1e-13)


def test_box_box_overlap_depth():
    a = Box(np.eye(4), [0.5, 0.5, 0.5])
    b = Box(pose(t=(0.3, 0.85, 0.0)), [0.5, 0.5, 0.5])  # overlaps 0.7 in x, 0.15 in y
    c = signed_distance(b, a)
    assert c.status == STATUS_OVERLAP
    assert c.distance == pytest.approx(-0.15, abs=1e-14)
    np.testing.assert_allclose(c.normal, [0, 1, 0], atol=1e-14)
    assert_consistent(c)


@pytest.mark.parametrize("h, r", [(0.3, 0.1), (0.05, 0.1), (0.1, 0.1)])
def test_capsule_over_box_face(h, r):
    box = Polytope(CUBE)
    cap = Capsule([-0.2, 0.1, 0.5 + h], [0.3, -0.2, 0.5 + h], r)
    c = signed_distance(cap, box)
    assert c.distance == pytest.approx(h - r, abs=1e-14)
    np.testing.assert_allclose(c.normal, [0, 0, 1], atol=1e-14)
    assert_consistent(c)


def test_capsule_toward_vertex():
    box = Polytope(CUBE)
    u = np.ones(3) / S3
    tip = 0.5 * np.ones(3) + 0.7 * u
    cap = Capsule(tip, tip + 0.5 * u, 0.2)
    c = signed_distance(cap, box)
    assert c.distance == pytest.approx(0.5, abs=1e-14)
    np.testing.assert_allclose(c.point_b, [0.5, 0.5, 0.5], atol=1e-14)


def test_capsule_through_box_depth():
    box = Polytope(CUBE)
    # segment piercing the box along x at y = 0.3: best escape is +y by 0.2 (+ r)
    cap = Capsule([-1.0, 0.3, 0.0], [1.0, 0.3, 0.0], 0.05)
    c = signed_distance(cap, box)
    assert c.status == STATUS_OVERLAP
    assert c.distance == pytest.approx(-(0.2 + 0.05), abs=1e-14)
    np.testing.assert_allclose(c.normal, [0, 1, 0], atol=1e-14)


def test_point_inside_hull_exact_depth():
    rng = np.random.default_rng(3)
    hull = hull_from_points(rng.normal(size=(60, 3)), "h", 0)
    poly = Polytope.from_hull(hull)
    for p in rng.normal(scale=0.3, size=(30, 3)):
        if not hull.contains(p[None])[0]:
            continue
        c = signed_distance(Point(p), poly)
        # exact depth inside a convex polytope: the nearest facet plane
        assert c.distance == pytest.approx(
            hull.signed_distance_bound(p[None])[0], abs=1e-12
        )
        assert_consistent(c)
        assert hull.contains(c.point_b[None], tol_m=1e-12)[0]


def test_point_in_unit_cube():
    c = signed_distance(Point([0.3, 0.1, 0.0]), Box(np.eye(4), [0.5, 0.5, 0.5]))
    assert c.distance == pytest.approx(-0.2, abs=1e-15)
    np.testing.assert_allclose(c.point_b, [0.5, 0.1, 0.0], atol=1e-15)
    np.testing.assert_allclose(c.normal, [1, 0, 0], atol=1e-15)  # way out: +x


def test_polytope_overlap_matches_minkowski_reference():
    rng = np.random.default_rng(11)
    n = 0
    for _ in range(200):
        a = rng.normal(size=(rng.integers(4, 25), 3)) * rng.uniform(0.1, 1.0)
        b = rng.normal(size=(rng.integers(4, 25), 3)) * rng.uniform(0.1, 1.0)
        b += rng.normal(scale=0.3, size=3)
        c = signed_distance(Polytope(a), Polytope(b))
        if c.distance >= 0:
            continue
        n += 1
        assert c.status == STATUS_OVERLAP
        assert c.distance == pytest.approx(exact_polytope_depth(a, b), abs=1e-12)
        assert_consistent(c)
    assert n > 50


# --- invariances --------------------------------------------------------------------


def _random_shapes(rng):
    return [
        Polytope(rng.normal(size=(12, 3)) * 0.4),
        Sphere(rng.normal(size=3), 0.3),
        Capsule(rng.normal(size=3), rng.normal(size=3), 0.2),
        Box(random_pose(rng), [0.3, 0.2, 0.5]),
        Point(rng.normal(size=3)),
    ]


def test_rigid_transform_invariance_and_symmetry():
    rng = np.random.default_rng(5)
    for _ in range(40):
        shapes = _random_shapes(rng)
        t = random_pose(rng)
        for i, a in enumerate(shapes):
            for b in shapes[i + 1 :]:
                ab = signed_distance(a, b)
                ba = signed_distance(b, a)
                moved = signed_distance(a.transformed(t), b.transformed(t))
                assert ba.distance == pytest.approx(ab.distance, abs=1e-12)
                assert moved.distance == pytest.approx(ab.distance, abs=1e-12)
                if abs(ab.distance) > 1e-9:
                    np.testing.assert_allclose(ba.normal, -ab.normal, atol=1e-8)
                    np.testing.assert_allclose(
                        moved.normal, t[:3, :3] @ ab.normal, atol=1e-8
                    )


def test_support_functions():
    rng = np.random.default_rng(2)
    box = Box(random_pose(rng), [0.1, 0.2, 0.3])
    for d in rng.normal(size=(20, 3)):
        # analytic box support equals the corner support
        np.testing.assert_allclose(
            box.support(d), support(Polytope(box.core), d), atol=1e-15
        )
    s = Sphere([1.0, 2.0, 3.0], 0.5)
    np.testing.assert_allclose(s.support([0, 0, 2.0]), [1.0, 2.0, 3.5])


# --- degenerate inputs ----------------------------------------------------------------


def test_duplicate_and_coplanar_vertices():
    rng = np.random.default_rng(8)
    base = rng.normal(size=(10, 3))
    dup = np.concatenate([base, base, base[:3]])
    # extra points on the faces of the hull (convex combinations of a facet)
    ch = ConvexHull(base)
    w = rng.dirichlet(np.ones(3), size=len(ch.simplices))
    on_faces = np.einsum("fk,fkj->fj", w, base[ch.simplices])
    noisy = np.concatenate([base, on_faces, base.mean(axis=0, keepdims=True)])
    for q in rng.normal(scale=3.0, size=(20, 3)):
        ref = signed_distance(Point(q), Polytope(base)).distance
        for verts in (dup, noisy):
            assert signed_distance(Point(q), Polytope(verts)).distance == pytest.approx(
                ref, abs=1e-12
            )
    # overlapping (EPA) with duplicated and face-interior Minkowski points
    other = rng.normal(size=(8, 3)) * 0.5 + [0.3, 0.0, 0.0]
    ref = signed_distance(Polytope(other), Polytope(base))
    assert ref.distance < 0
    assert ref.distance == pytest.approx(exact_polytope_depth(other, base), abs=1e-12)
    for verts in (dup, noisy):
        c = signed_distance(Polytope(np.concatenate([other, other])), Polytope(verts))
        assert c.distance == pytest.approx(ref.distance, abs=1e-12)


def test_flat_polygon_and_segment_cores():
    square = np.array(
        [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0.5, 0.5, 0.0]], float
    )
    c = signed_distance(Point([0.3, 0.4, 0.25]), Polytope(square))
    assert c.distance == pytest.approx(0.25, abs=1e-15)
    # point exactly in the flat square: zero depth, normal off the plane
    c = signed_distance(Point([0.3, 0.4, 0.0]), Polytope(square))
    assert c.distance == pytest.approx(0.0, abs=1e-15)
    assert abs(c.normal[2]) == pytest.approx(1.0, abs=1e-12)
    # crossing capsules: cores intersect, depth is the radius sum along the common normal
    c = signed_distance(
        Capsule([-1, 0, 0], [1, 0, 0], 0.1), Capsule([0, -1, 0], [0, 1, 0], 0.2)
    )
    assert c.distance == pytest.approx(-0.3, abs=1e-15)
    np.testing.assert_allclose(np.abs(c.normal), [0, 0, 1], atol=1e-12)
    # concentric spheres
    c = signed_distance(Sphere([1, 1, 1], 0.2), Sphere([1, 1, 1], 0.3))
    assert c.distance == pytest.approx(-0.5, abs=1e-15)
    assert_consistent(c)


@pytest.mark.parametrize(
    "offset", [(1.0, 0, 0), (1.0, 0.3, 0.2), (1.0, 1.0, 0), (1.0, 1.0, 1.0)]
)
def test_touching_cubes(offset):
    # face, edge and vertex contact at distance exactly 0
    a = Polytope(CUBE)
    b = Polytope(CUBE + offset)
    for x, y in ((a, b), (b, a)):
        c = signed_distance(x, y)
        assert abs(c.distance) <= 1e-15
        assert np.linalg.norm(c.point_a - c.point_b) <= 1e-15


@pytest.mark.parametrize("scale", [1e-4, 1e3])
def test_tiny_and_huge_scales(scale):
    rng = np.random.default_rng(4)
    verts = rng.normal(size=(30, 3))
    far = np.array([3.0, -1.0, 2.0])
    for q in (far, 0.1 * far):
        ref = signed_distance(Point(q), Polytope(verts))
        c = signed_distance(Point(scale * q), Polytope(scale * verts))
        assert c.distance == pytest.approx(scale * ref.distance, rel=1e-12)
        np.testing.assert_allclose(c.normal, ref.normal, atol=1e-10)
    # overlapping polytopes: the depth scales exactly too (EPA tolerances are relative)
    a = rng.normal(size=(20, 3))
    b = rng.normal(size=(20, 3)) + [0.5, 0.2, 0.0]
    ref = signed_distance(Polytope(a), Polytope(b))
    assert ref.distance < 0
    c = signed_distance(Polytope(scale * a), Polytope(scale * b))
    assert c.distance == pytest.approx(scale * ref.distance, rel=1e-12)
    assert c.distance == pytest.approx(scale * exact_polytope_depth(a, b), rel=1e-12)
    # small shapes far from the origin (1 km away, 0.1 mm apart)
    shift = np.array([1e3, -2e3, 5e2])
    c = signed_distance(
        Box(pose(t=shift), [1e-4] * 3), Box(pose(t=shift + [3e-4, 0, 0]), [1e-4] * 3)
    )
    assert c.distance == pytest.approx(1e-4, abs=1e-12)


def test_iteration_bound_reports_status():
    rng = np.random.default_rng(1)
    a = Polytope(rng.normal(size=(200, 3)))
    b = Polytope(rng.normal(size=(200, 3)) + [12.0, 0, 0])
    full = signed_distance(a, b)
    assert full.status == STATUS_SEPARATED
    cut = signed_distance(a, b, max_iterations=1)
    assert cut.status == STATUS_MAX_ITERATIONS
    assert cut.distance >= full.distance - 1e-12  # an upper bound on the distance


def test_errors():
    with pytest.raises(ValueError, match="radius"):
        Sphere([0, 0, 0], -1.0)
    with pytest.raises(ValueError, match="center"):
        Sphere([0, 0], 1.0)
    with pytest.raises(ValueError, match="vertices"):
        Polytope(np.array([[0.0, np.nan, 0.0]]))
    with pytest.raises(ValueError, match="half_extents_m"):
        Box(np.eye(4), [1.0, -1.0, 1.0])
    with pytest.raises(ConfigError, match="backend"):
        signed_distance(Point([0, 0, 0]), Point([1, 0, 0]), backend="bullet")
    with pytest.raises(ValueError, match="expected one of"):
        signed_distance(Point([0, 0, 0]), "cube")
    with pytest.raises(ValueError, match="max_iterations"):
        signed_distance(Point([0, 0, 0]), Point([1, 0, 0]), max_iterations=0)
