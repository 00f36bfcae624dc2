"""The vertex cap (`hull_cap`, `hullops.bounded_hull`): stable under tiny perturbations,
and still containing, bounded and deterministic."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from kinect2hull.hull_cap import (
    CAP_COS_TIE,
    corner_hull,
    hull_corners,
    merge_directions,
    select_normals,
)
from kinect2hull.hullops import bounded_hull


def _rotation(axis, angle):
    a = np.asarray(axis, dtype=np.float64)
    a = a / np.linalg.norm(a)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k


def completed_part(seed: int) -> np.ndarray:
    """A cloud shaped like a completed part (`completion`): the seen side of a noisy box
    or cylinder, extruded back along the view, grown +-g across and +g up (exact
    copies, the middle one between), half of them dropped to the support plane
    (1400-12000 points)."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(100, 500))
    size = rng.uniform(0.04, 0.3, 3)
    if rng.integers(0, 2) == 0:  # two faces of a box
        u = rng.random((n, 2))
        front = (rng.random(n) < 0.5)[:, None]
        zero = np.zeros(n)
        p = np.where(
            front,
            np.column_stack([u[:, 0] * size[0], zero, u[:, 1] * size[2]]),
            np.column_stack([zero, u[:, 0] * size[1], u[:, 1] * size[2]]),
        )
    else:  # the front half of a cylinder
        th = rng.uniform(-np.pi / 2, np.pi / 2, n)
        r = size[0] / 2
        p = np.column_stack([r * np.cos(th), r * np.sin(th), rng.random(n) * size[2]])
    p = p + rng.normal(scale=rng.uniform(0.0005, 0.003), size=p.shape)
    rot = _rotation(rng.normal(size=3) * [0.1, 0.1, 1.0], rng.uniform(0, 2 * np.pi))
    p = p @ rot.T + [rng.uniform(-1, 1), rng.uniform(1, 3), 0.75]
    view, up = np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, 1.0])
    across = np.cross(view, up)
    out = np.vstack([p, p + rng.uniform(0.02, 0.1) * view])
    g = rng.uniform(0.002, 0.01)
    out = np.vstack([out + g * across, out, out - g * across])
    out = np.vstack([out, out + g * up])
    if rng.random() < 0.5:
        low = out.copy()
        low[:, 2] = 0.75 - 0.001
        out = np.vstack([out, low])
    return out


def jitter(pts: np.ndarray, seed: int, eps: float) -> np.ndarray:
    """Each coordinate moved by eps (relative to the largest coordinate) x N(0, 1)."""
    rng = np.random.default_rng(seed)
    return pts + rng.normal(size=pts.shape) * eps * np.abs(pts).max()


def rigid(pts: np.ndarray, seed: int, eps: float) -> np.ndarray:
    """A rotation by eps rad about the centroid and a shift by ~eps m (a pose through
    a quaternion)."""
    rng = np.random.default_rng(seed)
    c = pts.mean(axis=0)
    return (pts - c) @ _rotation(rng.normal(size=3), eps).T + c + rng.normal(size=3) * eps


# seeds whose capped volume jumped by 0.5-18 % under these perturbations before the
# cap was made stable (rounded-plane merge, plain farthest-point order), and some
# that did not
JUMPED = [0, 1, 2, 7, 8, 10, 12, 14, 20, 21]
QUIET = [3, 9, 13]


@pytest.mark.parametrize("seed", JUMPED + QUIET)
def test_capped_volume_is_stable_under_tiny_perturbations(seed):
    pts = completed_part(seed)
    ref = bounded_hull(pts, "h", 0)
    assert ref.meta["vertex_capped"] is True
    for k, eps in enumerate([1e-13, 1e-12, 1e-11, 1e-10, 1e-9]):
        for move in (jitter, rigid):
            h = bounded_hull(move(pts, 100 * seed + k, eps), "h", 0)
            assert h.volume_m3 == pytest.approx(ref.volume_m3, rel=1e-3), (move, eps)


@pytest.mark.parametrize(("seed", "share"), [(0, 0.1), (17, 0.2), (26, 0.2), (41, 0.05)])
def test_exact_hull_does_not_jump_to_the_cap_when_jitter_adds_edge_vertices(seed, share):
    """Points on edges and flat sides (the middle grown copy, dropped points) become
    hull vertices once jittered and push the count over the cap of 64: the result stays
    the (scaled) hull of the corners, where the capped choice of planes was 3-9 %
    larger than the exact hull."""
    full = completed_part(seed)
    pts = full[np.random.default_rng(seed).random(len(full)) < share]
    ref = bounded_hull(pts, "h", 0)
    assert ref.meta["vertex_capped"] is False  # the exact hull fits the cap
    moved = jitter(pts, seed, 1e-10)
    assert len(ConvexHull(moved).vertices) > 64  # the jitter pushes it over
    h = bounded_hull(moved, "h", 0)
    assert len(h.vertices) <= 64
    assert h.contains(moved, tol_m=0.0).all()
    assert h.volume_m3 == pytest.approx(ref.volume_m3, rel=1e-6)


@pytest.mark.parametrize("seed", range(12))
def test_cap_contains_every_point_bounds_vertices_and_is_deterministic(seed):
    pts = completed_part(seed)
    cap = [16, 32, 64][seed % 3]
    margin = [0.0, 0.0, 0.005][seed % 3 if seed < 9 else 2]
    h = bounded_hull(pts, "h", 0, margin_m=margin, max_vertices=cap)
    assert len(h.vertices) <= cap
    # every point with the margin's clearance along every plane
    dist = pts @ h.planes[:, :3].T + h.planes[:, 3]
    assert dist.max() <= -margin + 1e-9
    again = bounded_hull(pts.copy(), "h", 0, margin_m=margin, max_vertices=cap)
    assert np.array_equal(h.vertices, again.vertices)
    exact = bounded_hull(pts, "h", 0, max_vertices=10**6)
    assert h.volume_m3 >= exact.volume_m3 * (1 - 1e-9)


def test_cap_stays_tight_on_completed_parts():
    """Capped over exact volume on 40 parts (cap 64): median 1.071, max 1.155, as with
    the plain farthest-point order (the window only decides ties; on 177 capped parts
    never looser). A choice by area alone would leave holes that bulge to several
    times the volume."""
    ratios = []
    for seed in range(40):
        pts = completed_part(seed)
        exact = bounded_hull(pts, "h", 0, max_vertices=10**6)
        ratios.append(bounded_hull(pts, "h", 0).volume_m3 / exact.volume_m3)
    assert np.median(ratios) < 1.1
    assert max(ratios) < 1.25


def test_merge_groups_nearly_coplanar_facets_wherever_they_fall():
    """Two facets 1e-12 rad apart straddling a 7-decimal rounding line are one group
    (rounding split them); facets 1e-2 rad apart stay two."""
    base = np.array([0.3, 0.4, np.sqrt(1 - 0.25)])
    base = base / np.linalg.norm(base)
    edge = np.round(base[0], 7) + 0.5e-7  # a rounding boundary of the first component
    a = np.array([edge - 1e-13, base[1], 0.0])
    b = np.array([edge + 1e-13, base[1], 0.0])
    a[2] = b[2] = np.sqrt(1 - edge**2 - base[1] ** 2)
    assert np.round(a, 7)[0] != np.round(b, 7)[0]
    far = _rotation([1.0, 0, 0], 1e-2) @ a
    normals = np.array([a, b, far])
    groups, areas = merge_directions(normals, np.array([1.0, 3.0, 2.0]))
    assert len(groups) == 2 and areas.tolist() == [4.0, 2.0]
    assert np.allclose(groups[0], (a + 3 * b) / np.linalg.norm(a + 3 * b))
    assert np.allclose(groups[1], far)


def test_select_breaks_exact_ties_by_area_then_a_fixed_direction():
    # the six axis directions: after +z (largest area) the farthest is -z; the four
    # sides tie exactly in angle, the larger area wins, then the tie direction
    normals = np.vstack([np.eye(3), -np.eye(3)])[[2, 5, 0, 1, 3, 4]]
    areas = np.array([5.0, 1.0, 2.0, 2.0, 2.0, 3.0])
    assert select_normals(normals, areas, 3).tolist() == [0, 1, 5]
    # equal areas: (0.5377, 0.2291, 0.8113) projects most on +x among the sides
    equal = np.array([5.0, 1, 2, 2, 2, 2])
    assert select_normals(normals, equal, 3).tolist() == [0, 1, 2]
    # a side within CAP_COS_TIE of the farthest but larger wins over the farthest
    tilt = _rotation([0, 1.0, 0], 0.5 * np.arccos(1 - CAP_COS_TIE)) @ [0, 0, -1.0]
    two = np.array([[0, 0, 1.0], [0, 0, -1.0], tilt])
    assert select_normals(two, np.array([3.0, 1.0, 2.0]), 2).tolist() == [0, 2]


def test_corners_skip_edge_and_face_points_and_scale_to_hold_them():
    """A box with points on its edges and faces, lifted 1e-9 m off them: only the 8
    corners are corners, and their hull, scaled, holds every point with a 1e-8 margin
    of volume."""
    rng = np.random.default_rng(0)
    box = np.array([[x, y, z] for x in (0, 0.2) for y in (0, 0.1) for z in (0, 0.3)])
    t = rng.random((60, 1))
    edges = box[[0] * 20 + [1] * 20 + [3] * 20] + t * np.repeat(
        [[0.2, 0, 0], [0, 0.1, 0], [0.2, 0, 0]], 20, axis=0
    )
    face = np.column_stack([rng.random(40) * 0.2, rng.random(40) * 0.1, np.full(40, 0.3)])
    pts = np.vstack([box, edges, face])
    pts = pts + rng.normal(size=pts.shape) * 1e-9
    ch = ConvexHull(pts)
    assert len(ch.vertices) > 8
    corners = hull_corners(ch)
    assert sorted(corners.tolist()) == list(range(8))
    verts, ch2 = corner_hull(pts[corners], pts[ch.vertices], 8)
    assert len(ch2.vertices) == 8
    assert ch2.volume == pytest.approx(0.2 * 0.1 * 0.3, rel=1e-6)
    inside = pts @ ch2.equations[:, :3].T + ch2.equations[:, 3]
    assert inside.max() <= 1e-15
