"""Single-view completion: the completed hull covers the hidden side of known shapes."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import trimesh
from raycast_scenes import box_mesh, render

from kinect2hull.errors import ConfigError
from kinect2hull.evaluate import sample_surface
from kinect2hull.hullops import inside_any
from kinect2hull.segment import SegmentConfig, decompose_objects

CYL = trimesh.creation.cylinder(radius=0.04, height=0.15, sections=64)
CYL.apply_translation([0.5, 0.0, 0.075])


def _coverage(mesh, hulls, seed=0):
    s = sample_surface(mesh.vertices, mesh.faces, 20000, np.random.default_rng(seed))
    return inside_any(hulls, s).mean()


@pytest.fixture(scope="module")
def frames():
    box = box_mesh((0.12, 0.18, 0.10), (0.45, 0.0), 0.45)
    return {
        "cyl": (CYL, render([CYL], noise=True, erode_px=1, seed=1)),
        "box": (box, render([box], noise=True, erode_px=1, seed=2)),
    }


@pytest.mark.parametrize("name", ["cyl", "box"])
def test_extrude_covers_hidden_side(frames, name):
    mesh, fr = frames[name]
    hulls = decompose_objects(
        fr.objects,
        fr.camera,
        fr.depth_m,
        fr.support_plane,
        SegmentConfig(),
        np.random.default_rng(0),
    )
    assert _coverage(mesh, hulls) >= 0.995
    vol = sum(h.volume_m3 for h in hulls)
    assert vol <= 1.7 * mesh.volume  # conservative, not wild
    assert all(h.meta["completion_dropped_to_plane"] for h in hulls)


def test_visible_patch_alone_under_covers(frames):
    mesh, fr = frames["cyl"]
    cfg = SegmentConfig(completion="none", silhouette_px=0.0, denoise_k=1)
    hulls = decompose_objects(
        fr.objects, fr.camera, fr.depth_m, fr.support_plane, cfg, np.random.default_rng(0)
    )
    assert _coverage(mesh, hulls) < 0.8  # the back half is missing: unsafe
    assert hulls[0].meta["completion"] == "none"


def test_plane_completion_and_no_support_plane(frames):
    mesh, fr = frames["cyl"]
    plane = decompose_objects(
        fr.objects,
        fr.camera,
        fr.depth_m,
        fr.support_plane,
        SegmentConfig(completion="plane"),
        np.random.default_rng(0),
    )
    assert plane[0].meta["completion"] == "plane"
    assert _coverage(mesh, plane) >= 0.99  # the shadow volume holds the cylinder
    free = decompose_objects(
        fr.objects,
        fr.camera,
        fr.depth_m,
        None,
        SegmentConfig(completion="plane"),
        np.random.default_rng(0),
    )
    assert free[0].meta["completion"] == "extrude"  # says what was really done
    assert free[0].meta["completion_dropped_to_plane"] is False


def test_margin_inflates_and_keeps_cap(frames):
    # one hull per part on both sides: thin-piece splitting answers the inflated
    # hull's larger seen-free share with other pieces (tested in test_thin_split.py)
    mesh, fr = frames["box"]
    plain = SegmentConfig(thin_split=False)
    base = decompose_objects(
        fr.objects,
        fr.camera,
        fr.depth_m,
        fr.support_plane,
        plain,
        np.random.default_rng(0),
    )
    cfg = dataclasses.replace(plain, margin_m=0.02, max_vertices=32)
    big = decompose_objects(
        fr.objects, fr.camera, fr.depth_m, fr.support_plane, cfg, np.random.default_rng(0)
    )
    assert big[0].meta["margin_m"] == 0.02 and len(big[0].vertices) <= 32
    assert big[0].contains(base[0].vertices, tol_m=1e-9).all()
    s = sample_surface(mesh.vertices, mesh.faces, 5000, np.random.default_rng(0))
    assert np.max(base[0].signed_distance_bound(s)) <= 0.02
    assert big[0].contains(s).all()


def test_bad_completion_method():
    with pytest.raises(ConfigError, match="completion method"):
        SegmentConfig(completion="mirror")


def test_dropped_completion_equals_the_full_sweep():
    # the completion keeps only the raised copies (plus any below the drop level) of a
    # dropped part; its hull must equal the hull of every copy: V, V + t m, +-g across,
    # +g up, each dropped to the plane
    from scipy.spatial import ConvexHull

    from kinect2hull.completion import CompletionParams, complete_points

    rng = np.random.default_rng(4)
    pts = rng.normal(size=(300, 3)) * [0.03, 0.02, 0.04] + [0.6, 0.05, 0.06]
    pts[:5, 2] = -0.004  # a few points below the drop level (noise under the table)
    plane = np.array([0.0, 0.0, 1.0, 0.0])
    eye = np.array([0.0, 0.0, 0.5])
    p = CompletionParams("extrude", 1.05, 0.01, 0.3, 0.02, 0.002, 1.25)
    out, info = complete_points(pts, eye, plane, p, pixel_m=0.002, base_height_m=0.0)
    assert info["completion_dropped_to_plane"]
    t, g = info["completion_thickness_m"], info["silhouette_growth_m"]
    ray = pts - eye
    m = (ray / np.linalg.norm(ray, axis=1, keepdims=True)).mean(axis=0)
    m[2] = 0.0
    m /= np.linalg.norm(m)
    a = np.cross([0.0, 0.0, 1.0], m)
    a /= np.linalg.norm(a)
    full = np.vstack([pts, pts + t * m])
    full = np.vstack([full + g * a, full - g * a])
    full = np.vstack([full, full + [0.0, 0.0, g]])
    full = np.vstack([full, full * [1, 1, 0] - [0.0, 0.0, 0.002]])
    assert len(out) < len(full) / 2
    ref, got = ConvexHull(full), ConvexHull(out)
    assert got.volume == pytest.approx(ref.volume, rel=1e-9)
    assert np.all(full @ got.equations[:, :3].T + got.equations[:, 3] <= 1e-9)


def _visible_cylinder(tilt_deg: float) -> np.ndarray:
    """Points of a 3 cm radius, 15 cm tall cylinder standing on z = 0, its axis tilted
    by `tilt_deg` toward +y (away from a camera at y = -1, z = 1), that face that camera:
    its top and its front side, as a depth camera sees them."""
    rng = np.random.default_rng(0)
    t = np.radians(tilt_deg)
    axis = np.array([0.0, np.sin(t), np.cos(t)])
    e1 = np.array([1.0, 0.0, 0.0])
    e2 = np.cross(axis, e1)
    phi = rng.uniform(0, 2 * np.pi, 4000)
    h = rng.uniform(0, 0.15, 4000)
    radial = np.cos(phi)[:, None] * e1 + np.sin(phi)[:, None] * e2
    side = h[:, None] * axis + 0.03 * radial
    r = 0.03 * np.sqrt(rng.uniform(0, 1, 1500))
    a = rng.uniform(0, 2 * np.pi, 1500)
    top = 0.15 * axis + (r * np.cos(a))[:, None] * e1 + (r * np.sin(a))[:, None] * e2
    pts = np.vstack([side, top])
    normals = np.vstack([radial, np.broadcast_to(axis, top.shape)])
    eye = np.array([0.0, -1.0, 1.0])
    return pts[np.einsum("ij,ij->i", normals, eye - pts) > 0]


@pytest.mark.parametrize("tilt, upright", [(0.0, True), (20.0, False)])
def test_flat_top_rule_needs_an_upright_part(tilt, upright):
    """The flat-top rule (thickness only `min_thickness_m`) holds for prisms whose top
    outlines the footprint; a leaning can shows an equally flat top, but its lower
    side lies outside that outline (by 15 cm * sin 20 deg = 5 cm at the foot)."""
    from kinect2hull.flat_top import top_outlines_footprint

    pts = _visible_cylinder(tilt)
    up = np.array([0.0, 0.0, 1.0])
    h = pts @ up
    top = h >= h.max() - 0.01
    view, across = np.array([0.0, 1.0, 0.0]), np.array([-1.0, 0.0, 0.0])
    assert top_outlines_footprint(pts, top, view, across, 0.008) is upright


def test_compiled_mean_ray_and_slab_thickness_equal_numpy_bit_for_bit():
    """`_view_frame`'s compiled mean ray is numpy's _unit(pts - eye).mean(axis=0) to
    the bit (also with rays of length 0), and `_slice_thickness` (slabs by a stable
    sort) the per-slab loop over pts[k == s] it replaced."""
    from kinect2hull._view_kernel import mean_unit_ray
    from kinect2hull.completion import CompletionParams, _slice_thickness, _unit

    p = CompletionParams("extrude", 1.0, 0.01, 0.3, 0.02, 0.005, 1.0)
    for seed in range(40):
        g = np.random.default_rng(seed)
        n = int(g.integers(1, 4000))
        pts = g.normal(size=(n, 3)) * g.uniform(0.01, 0.5) + [0.0, 1.0, 0.5]
        eye = g.normal(size=3)
        if seed % 5 == 0:
            pts[: n // 4] = eye  # zero-length rays
        ref = _unit(pts - eye).mean(axis=0)
        assert mean_unit_ray(pts, eye).tobytes() == ref.tobytes()
        up, view = np.array([0.0, 0.0, 1.0]), np.array([0.0, 1.0, 0.0])
        across = np.array([1.0, 0.0, 0.0])
        h = pts @ up
        k = np.floor((h - h.min()) / 0.02).astype(np.int64)
        whole = p.depth_factor * (float(np.ptp(pts @ across)) + 0.004) - float(
            np.ptp(pts @ view)
        )
        per = [
            p.depth_factor * (float(np.ptp(pts[k == s] @ across)) + 0.004)
            - float(np.ptp(pts[k == s] @ view))
            for s in np.unique(k)
            if np.count_nonzero(k == s) >= 8
        ]
        want = max(whole, float(np.median(per))) if per else whole
        assert _slice_thickness(pts, up, view, across, 0.002, p) == want
