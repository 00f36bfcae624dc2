"""wcseg's crease snap (`wcseg_refine.snap_to_creases`): a cut near a concave crease
moves onto it, a cut across a flat face stays where it was.

Known answers: constructed surfaces (a floor meeting a wall, one flat plane) and a
ray-cast Kinect frame of a cylinder leaning on a box whose true part labels are pushed
1.5 cm (about one sample spacing, how far nearest-sample transfer can put the cut)
across the crease before the snap. The snapped cut lies within the band where the
smoothed normals turn (about one normal-fit neighbourhood, ~1 cm), not on the exact
crease line.
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from raycast_scenes import kinect_camera, render
from scipy.spatial import cKDTree

from kinect2hull.segment import SegmentConfig
from kinect2hull.solids import make_leaning_pair, place
from kinect2hull.wcseg import free_space_image, smooth_and_normals, wcseg
from kinect2hull.wcseg_refine import CREASE_ZONE, snap_to_creases

SPACING_M = 0.015  # about wcseg's sample spacing on a 20 cm object


def _snap(pts, labels, eye, surface_k=12):
    surface, normals, tree = smooth_and_normals(pts, eye, surface_k)
    return snap_to_creases(
        pts, labels, surface, normals, np.arange(len(pts)), tree, SPACING_M
    )


def _floor_and_wall(rng, noise_m=0.001):
    """Floor z=0 (x in [0, 0.2]) meeting a wall x=0.2 (z in [0, 0.15]) at a concave
    crease along y, seen from the floor's side: part 0 the floor, part 1 the wall."""
    n = 3000
    fl = np.c_[rng.uniform(0, 0.2, n), rng.uniform(0, 0.1, n), np.zeros(n)]
    wl = np.c_[np.full(n, 0.2), rng.uniform(0, 0.1, n), rng.uniform(0, 0.15, n)]
    pts = np.vstack([fl, wl])
    pts[:n, 2] += rng.normal(0, noise_m, n)
    pts[n:, 0] += rng.normal(0, noise_m, n)
    truth = np.r_[np.zeros(n, np.int64), np.ones(n, np.int64)]
    return pts, truth, np.array([-0.6, 0.05, 0.8])


def test_cut_moves_onto_a_concave_crease():
    rng = np.random.default_rng(3)
    pts, truth, eye = _floor_and_wall(rng)
    # the cut 1.5 cm from the crease, on either side
    for shift in (0.015, -0.015):
        lab = truth.copy()
        if shift > 0:  # the floor's last 2 cm go to the wall
            lab[(truth == 0) & (pts[:, 0] > 0.2 - shift)] = 1
        else:  # the wall's lowest 2 cm go to the floor
            lab[(truth == 1) & (pts[:, 2] < -shift)] = 0
        wrong0 = np.count_nonzero(lab != truth)
        out = _snap(pts, lab, eye)
        wrong = out != truth
        # distance of a mislabelled point from the crease line (x = 0.2, z = 0)
        d = np.hypot(pts[wrong, 0] - 0.2, pts[wrong, 2])
        assert wrong0 > 200
        assert np.count_nonzero(wrong) < 0.5 * wrong0, (shift, wrong.sum(), wrong0)
        assert (np.percentile(d, 95) if len(d) else 0.0) < 0.01, (shift, d.max())


def test_cut_across_a_flat_face_stays():
    """No crease: the boundary stays about in the middle of the zone, where it was."""
    rng = np.random.default_rng(4)
    n = 4000
    pts = np.c_[rng.uniform(0, 0.2, n), rng.uniform(0, 0.1, n), rng.normal(0, 1e-3, n)]
    lab = (pts[:, 0] > 0.1).astype(np.int64)
    out = _snap(pts, lab, np.array([0.1, 0.05, 1.0]))
    moved = out != lab
    assert np.mean(moved) < 0.03
    if moved.any():
        assert np.abs(pts[moved, 0] - 0.1).max() < SPACING_M
    # only points in the zone may change at all
    assert np.all(np.abs(pts[moved, 0] - 0.1) <= CREASE_ZONE * SPACING_M)


def test_one_part_and_vanishing_part_keep_their_labels():
    rng = np.random.default_rng(5)
    pts, truth, eye = _floor_and_wall(rng)
    one = np.zeros(len(pts), np.int64)
    assert np.array_equal(_snap(pts, one, eye), one)
    # a part of a few points inside the zone of the other: it would vanish, so the
    # labels are returned unchanged
    tiny = np.zeros(len(pts), np.int64)
    tiny[np.flatnonzero((truth == 0) & (pts[:, 0] < 0.01))[:5]] = 1
    assert np.array_equal(_snap(pts, tiny, eye), tiny)


@pytest.fixture(scope="module")
def leaning():
    pair = make_leaning_pair(
        (0.10, 0.14, 0.08), "cylinder", {"radius_m": 0.035, "height_m": 0.18}, 0.0, 20.0
    )
    obj = place(pair, "lp", (0.50, 0.0), 200.0)
    parts = [p.mesh for p in obj.parts]
    eye = np.array([1.25, -0.55, 0.65])
    fr = render([parts], camera=kinect_camera(eye, (0.50, 0.0, 0.06)), noise=True,
                erode_px=1)  # fmt: skip
    pts = fr.objects[0].points_world
    samp = [
        trimesh.sample.sample_surface(m, 40000, seed=k)[0] for k, m in enumerate(parts)
    ]
    d = np.stack([cKDTree(s).query(pts, workers=1)[0] for s in samp], axis=1)
    return pts, np.argmin(d, axis=1), d, eye, fr


@pytest.mark.parametrize("into", [0, 1])
def test_noisy_kinect_cut_pushed_off_the_crease_comes_back(leaning, into):
    """Kinect noise (ray-cast frame): labels pushed 1.5 cm into part `into` across the
    cylinder-box crease come back to within about 1 cm of the true boundary (measured:
    82 -> 20 and 102 -> 24 mislabelled points, p95 1.5 -> 0.75 cm)."""
    pts, truth, d, eye, _ = leaning
    other = 1 - into
    lab = truth.copy()
    # points of part `into` within 1.5 cm of the other part's surface take its label
    lab[(truth == into) & (d[:, other] < 0.015)] = other
    out = _snap(pts, lab, eye)
    for name, lb in (("pushed", lab), ("snapped", out)):
        w = lb != truth
        err = np.percentile(np.where(w, d[np.arange(len(pts)), 1 - truth], 0)[w], 95)
        if name == "pushed":
            w0, err0 = w.sum(), err
    assert w0 > 60 and err0 > 0.012
    assert w.sum() < 0.4 * w0, (w0, w.sum())
    assert err < 0.01, (err0, err)


def test_wcseg_with_the_snap_cuts_closer_to_the_crease(leaning):
    """The whole segmentation on the leaning pair: with the snap
    (SegmentConfig.snap_creases) fewer points lie far on the wrong side than with the
    line-of-sight refinement alone (measured p95 1.20 -> 0.81 cm)."""
    pts, truth, d, _, fr = leaning
    errs = []
    for snap in (False, True):
        cfg = SegmentConfig(snap_creases=snap)
        free = free_space_image(fr.depth_m, cfg.free_space_erode_px)
        res = wcseg(pts, fr.camera, free, cfg.los_params(), np.random.default_rng(0))
        assert res.n_parts == 2
        lab = res.labels
        to = {c: int(np.bincount(truth[lab == c], minlength=2).argmax())
              for c in np.unique(lab)}  # fmt: skip
        w = np.array([to[c] for c in lab]) != truth
        errs.append(np.percentile(d[np.arange(len(pts)), 1 - truth][w], 95))
    assert errs[1] < 0.8 * errs[0] and errs[1] < 0.01, errs
