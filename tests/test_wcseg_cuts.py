"""Where wcseg cuts multi-part objects (issue 11 item 2), on ray-cast Kinect frames.

Scenes with known part boundaries (the composite solids of `synth`: two touching boxes,
a cylinder leaning on a box, an L seen from its upright end) are ray-cast with Kinect
noise; each visible point's true part is the part whose surface is nearest. The cut
error is the 95th percentile distance of mislabelled points (after mapping each wcseg
part to the true part holding most of its points) from the other part's surface, the
definition of `evaluate.cut_error` applied to the visible points.
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from raycast_scenes import kinect_camera, render
from scipy.spatial import cKDTree

from kinect2hull.segment import SegmentConfig
from kinect2hull.solids import make_l, make_leaning_pair, make_touching_boxes, place
from kinect2hull.wcseg import free_space_image, wcseg


def _frame(obj, eye, target):
    parts = [p.mesh for p in obj.parts]
    fr = render([parts], camera=kinect_camera(eye, target), noise=True, erode_px=1)
    pts = fr.objects[0].points_world
    # true part of each point: the nearest of dense samples of each part's surface
    samp = [
        trimesh.sample.sample_surface(m, 40000, seed=k)[0] for k, m in enumerate(parts)
    ]
    d = np.stack([cKDTree(s).query(pts, workers=1)[0] for s in samp], axis=1)
    return fr, pts, np.argmin(d, axis=1), samp


def _cut(fr, pts, truth, samp, refine=True):
    free = free_space_image(fr.depth_m, SegmentConfig().free_space_erode_px)
    res = wcseg(pts, fr.camera, free, SegmentConfig().los_params(),
                np.random.default_rng(0), refine=refine)  # fmt: skip
    lab = res.labels
    to_part = {c: int(np.bincount(truth[lab == c], minlength=2).argmax())
               for c in np.unique(lab)}  # fmt: skip
    pred = np.array([to_part[c] for c in lab])
    wrong = pred != truth
    dist = np.zeros(len(pts))
    for k in (0, 1):
        sel = wrong & (truth == k)
        if sel.any():
            dist[sel] = cKDTree(samp[1 - k]).query(pts[sel], workers=1)[0]
    err = float(np.percentile(dist[wrong], 95)) if wrong.any() else 0.0
    return res, pred, wrong, dist, err


@pytest.fixture(scope="module")
def touching():
    pair = make_touching_boxes((0.10, 0.14, 0.12), (0.08, 0.10, 0.07), 0.02)
    return _frame(place(pair, "tb", (0.48, 0.02), 30.0), (1.30, 0.30, 0.70),
                  (0.50, 0.0, 0.05))  # fmt: skip


@pytest.fixture(scope="module")
def leaning():
    pair = make_leaning_pair(
        (0.10, 0.14, 0.08), "cylinder", {"radius_m": 0.035, "height_m": 0.18}, 0.0, 20.0
    )
    return _frame(place(pair, "lp", (0.50, 0.0), 200.0), (1.25, -0.55, 0.65),
                  (0.50, 0.0, 0.06))  # fmt: skip


@pytest.fixture(scope="module")
def l_endon():
    ell = make_l((0.20, 0.09, 0.05), (0.05, 0.09, 0.13))
    return _frame(place(ell, "L", (0.50, 0.0), 0.0), (1.42, 0.42, 0.62),
                  (0.50, 0.0, 0.06))  # fmt: skip


# measured p95 cut errors on these frames (refined / nearest-sample labels): leaning
# 0.0120 / 0.0178 m (17 / 102 points on the wrong side), touching 0.0153 / 0.0134 m
# (126 / 146: a 5 mm sliver along the crease, about the normal-test tolerance, plus a
# strip where the small box's side meets the large box's face)
CUT_BOUND_M = {"leaning": 0.013, "touching": 0.016}


@pytest.mark.parametrize("scene", ["touching", "leaning"])
def test_cut_near_the_boundary_and_both_parts_covered(scene, request):
    fr, pts, truth, samp = request.getfixturevalue(scene)
    res, pred, wrong, dist, err = _cut(fr, pts, truth, samp)
    assert res.n_parts >= 2
    # both true parts are covered: each is the majority part of some wcseg part, and
    # nearly all of its points carry it
    for k in (0, 1):
        assert np.mean(pred[truth == k] == k) > 0.95, (scene, k)
    assert err <= CUT_BOUND_M[scene], (scene, err)


@pytest.mark.parametrize("scene", ["touching", "leaning"])
def test_refinement_puts_fewer_points_on_the_wrong_side(scene, request):
    """Nearest-sample transfer leaves the cut on the samples' Voronoi bisector; the
    line-of-sight refinement moves it toward the crease."""
    fr, pts, truth, samp = request.getfixturevalue(scene)
    _, _, wrong0, _, err0 = _cut(fr, pts, truth, samp, refine=False)
    _, _, wrong1, _, err1 = _cut(fr, pts, truth, samp, refine=True)
    assert wrong1.sum() < wrong0.sum(), (scene, wrong0.sum(), wrong1.sum())
    if scene == "leaning":  # the bottle's side against the box top: a clear crease
        assert wrong1.sum() < 0.3 * wrong0.sum() and err1 < 0.75 * err0, (err0, err1)


def test_l_endon_cut_where_the_geometry_shows_it(l_endon):
    """L seen from its upright end: the upright's outer face is flush with the low box's
    end face (one flat rectangle across both parts) and their sides are flush too, so
    no line of sight tells where the parts meet on those planes: a vertical cut through
    the crease (upright + the end of the low box below it) is as convex as the true
    horizontal one, and wcseg makes it. Asserted: two parts; away from the flush planes
    each true part carries its own label; the mislabelled points farther than 1 cm
    from the true boundary lie on a flush plane (measured: p95 cut error 4.5 cm; 5 of
    about 1000 such points elsewhere)."""
    fr, pts, truth, samp = l_endon
    res, pred, wrong, dist, err = _cut(fr, pts, truth, samp)
    assert res.n_parts == 2
    # the flush planes: the upright's faces that continue a face of the low box (the
    # L stands axis-aligned, yaw 0)
    low, up = (np.asarray(s) for s in samp)
    flush = np.zeros(len(pts), dtype=bool)
    for axis in (0, 1):
        for side in (up[:, axis].min(), up[:, axis].max()):
            if np.isclose(side, low[:, axis].min(), atol=1e-3) or np.isclose(
                side, low[:, axis].max(), atol=1e-3
            ):
                flush |= np.abs(pts[:, axis] - side) < 0.01
    for k in (0, 1):
        sel = (truth == k) & ~flush
        assert sel.sum() > 200 and np.mean(pred[sel] == k) > 0.95, k
    far = wrong & (dist > 0.01)
    assert far.any()  # the ambiguity is real on this view
    assert np.mean(flush[far]) > 0.99, np.count_nonzero(far & ~flush)
