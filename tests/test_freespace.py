"""Seen-free space and the carved (occlusion-aware) completion, on constructed frames.

A camera at 0.5 m above the world origin looks horizontally along world +x (optical
z -> world x, optical y (down) -> world -z): every case below has its free and hidden
space known exactly from the depth image; "depth" is the optical z = world x.
"""

from __future__ import annotations

import numpy as np

from kinect2hull.camera import Camera
from kinect2hull.completion import CompletionParams, complete_points
from kinect2hull.freespace import FreeSpace, free_depth_image, pixel_mask

W, H, F = 160, 120, 130.0


C2W = np.array(
    [[0.0, 0.0, 1.0, 0.0], [-1.0, 0.0, 0.0, 0.0], [0.0, -1.0, 0.0, 0.5], [0, 0, 0, 1.0]]
)


def _camera() -> Camera:
    return Camera(
        width=W,
        height=H,
        fx=F,
        fy=F,
        cx=(W - 1) / 2,
        cy=(H - 1) / 2,
        depth_scale=1000.0,
        depth_trunc_m=4.0,
        camera2world=C2W,
    )


def _space(depth: np.ndarray, owner=None) -> FreeSpace:
    return FreeSpace(
        free_depth_image(depth, 2),
        _camera(),
        0.006,
        3.0,
        raw=depth.astype(np.float32),
        owner=owner,
    )


def _at(u: float, v: float, z: float) -> np.ndarray:
    """World point of pixel (u, v) at depth z."""
    opt = np.array([(u - (W - 1) / 2) * z / F, (v - (H - 1) / 2) * z / F, z])
    return C2W[:3, :3] @ opt + C2W[:3, 3]


def test_free_in_front_of_a_wall_unknown_behind_and_in_holes():
    depth = np.full((H, W), 2.0)
    depth[:, :20] = 0.0  # no returns on the left
    fs = _space(depth)
    pts = np.array(
        [_at(80, 60, 1.0), _at(80, 60, 1.99), _at(80, 60, 2.5), _at(5, 60, 1.0)]
    )
    # in front (free); within the noise band (surface); behind (hidden); no depth
    assert fs.free(pts).tolist() == [True, False, False, False]
    # outside the image is unknown, and so is anything behind the camera
    assert not fs.free(np.array([[1.0, 10.0, 0.5], [-1.0, 0.0, 0.5]])).any()


def test_min_filter_keeps_points_beside_a_silhouette_unknown():
    depth = np.full((H, W), 2.0)
    depth[40:80, 60:100] = 1.0  # a near patch
    fs = _space(depth)
    # one pixel outside the patch at the patch's depth: not free (min filter);
    # five pixels outside: free
    near = _at(101, 60, 1.0 + 0.02)
    far = _at(105, 60, 1.0 + 0.02)
    assert fs.free(np.array([near, far])).tolist() == [False, True]


def test_clip_stops_before_free_space():
    depth = np.full((H, W), 2.0)
    fs = _space(depth)
    a = np.array([_at(80, 60, 2.1)])  # hidden behind the wall
    b = np.array([_at(80, 60, 1.8)])  # in front of it
    end = fs.clip(a, b, step_m=0.005)[0][0]  # world x = depth
    band = 0.006 + 3.0 * (0.0012 + 0.0019 * (2.0 - 0.4) ** 2)
    # the cut lies within one step of the wall's near noise band
    assert 2.0 - band - 0.006 <= end <= 2.0 - band + 0.006
    # a segment that stays hidden is not cut
    c = np.array([_at(80, 60, 3.0)])
    assert np.allclose(fs.clip(a, c, step_m=0.005), c)


def _patch(u0, u1, v0, v1, z):
    uu, vv = np.meshgrid(np.arange(u0, u1), np.arange(v0, v1))
    return np.stack([_at(u, v, z) for u, v in zip(uu.ravel(), vv.ravel(), strict=True)])


def test_sweep_goes_behind_an_occluder_not_over_seen_background():
    """A part whose left side is hidden behind a nearer occluder is completed behind
    it (as far as the occluder's shadow reaches), not past its seen right edge."""
    depth = np.full((H, W), 3.0)
    depth[30:90, 60:100] = 1.5  # the part, seen
    depth[30:90, 30:60] = 1.0  # an occluder in front of its left side
    owner = np.zeros((H, W), np.int32)
    owner[30:90, 60:100] = 1
    owner[30:90, 30:60] = 2
    fs = _space(depth, owner)
    pts = _patch(60, 100, 30, 90, 1.5)
    cam = _camera()
    u, v, _ = cam.project((pts - C2W[:3, 3]) @ C2W[:3, :3])
    pix = (np.rint(v) * W + np.rint(u)).astype(np.int64)
    own = pixel_mask(pix, W, H)
    left = C2W[:3, 0] * -1.0  # image left, world +y
    step = 1.5 / F  # one pixel at the part's depth, as the completion uses
    ends = fs.clip(pts, pts + 0.5 * left, step, owner_id=0, own_part=own)
    moved = np.linalg.norm(ends - pts, axis=1)
    # the occluder's shadow at z = 1.5 ends at u = 30 (x = -0.577 m): the sweep gets
    # there from the part's left edge (x = -0.23 m), minus the band, and no further
    y_left_shadow = _at(30, 60, 1.5) @ left
    reach = (ends @ left).max()
    assert y_left_shadow - 0.03 <= reach <= y_left_shadow + 0.01
    # seen background on the right: a rightward sweep never moves a point
    right = fs.clip(pts, pts - 0.5 * left, step, owner_id=0, own_part=own)
    assert np.allclose(right, pts)
    assert moved.max() > 0.25


def _carved(depth, pts, plane=None, owner=None, own=None, **kw):
    p = CompletionParams(
        method="extrude",
        depth_factor=1.05,
        min_thickness_m=0.01,
        max_thickness_m=0.3,
        ground_contact_m=0.02,
        ground_below_m=0.002,
        silhouette_px=1.25,
        **kw,
    )
    fs = _space(depth, owner)
    return complete_points(
        pts,
        C2W[:3, 3],
        plane,
        p,
        pixel_m=1.0 / F,
        free=fs,
        owner_id=0 if owner is not None else None,
        own_part=own,
    )


def test_hidden_bottom_reaches_the_support_only_when_hidden():
    """A part floats 20 cm above the support (z = 0, the camera 0.5 m above it, its
    bottom at v ~ 67): with an occluder in front of the space below it, its completion
    drops to the support; with that space seen empty (the support seen under it), it
    does not."""
    plane = np.array([0.0, 0.0, 1.0, 0.0])
    pts = _patch(70, 90, 40, 54, 1.0)  # z from about 0.65 to 0.54
    assert (pts[:, 2] > 0.2).all()
    depth = np.full((H, W), 1.2)
    depth[40:54, 70:90] = 1.0
    v_table = 59 + int(np.ceil(0.5 * F / 1.2))  # the support seen from there down
    depth[v_table:, :] = 1.2
    hidden = depth.copy()
    hidden[54:v_table, 60:100] = 0.8  # an occluder in front of the gap below
    seen, info_seen = _carved(depth, pts, plane)
    dropped, info_drop = _carved(hidden, pts, plane)
    assert info_drop["completion_dropped_to_plane"] and dropped[:, 2].min() <= 0.0
    assert not info_seen["completion_dropped_to_plane"] and seen[:, 2].min() > 0.2


def test_compiled_clip_equals_the_numpy_reference():
    """The compiled path walk (early exit per path) ends every path where the numpy
    version (all samples at once) does, in all three modes, on a random cluttered
    frame: holes, an occluder, another object's surface, paths leaving the image."""
    rng = np.random.default_rng(7)
    depth = np.full((H, W), 2.0) + rng.normal(0, 0.002, (H, W))
    depth[rng.random((H, W)) < 0.05] = 0.0  # isolated holes
    depth[40:80, 60:100] = 1.2  # an object
    depth[60:90, 50:75] = 0.9  # an occluder in front of part of it
    owner = np.zeros((H, W), np.int32)
    owner[40:80, 60:100] = 1
    owner[60:90, 50:75] = 2
    fs = _space(depth, owner=owner)
    own = np.zeros(H * W, bool)
    own[(owner == 1).reshape(-1)] = True
    u, v = rng.uniform(-10, W + 10, 400), rng.uniform(-10, H + 10, 400)
    z = rng.uniform(0.5, 2.5, 400)
    a = np.array([_at(*p) for p in zip(u, v, z, strict=True)])
    b = a + rng.normal(0, 0.15, a.shape)
    moved = 0
    for kw in ({}, {"owner_id": 0}, {"owner_id": 0, "own_part": own}):
        got = fs.clip(a, b, 0.004, **kw)
        ref = fs.clip_reference(a, b, 0.004, **kw)
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12)
        moved += int(np.count_nonzero(np.linalg.norm(got - a, axis=1) > 0))
        # paths that stop part-way are there too (not all-or-nothing)
        frac = np.linalg.norm(got - a, axis=1) / np.linalg.norm(b - a, axis=1)
        assert np.count_nonzero((frac > 0.01) & (frac < 0.99)) > 10
    assert moved > 100


def test_a_sweep_stops_at_the_image_border():
    """Behind a near occluder that fills the image, a sweep goes on through the hidden
    space, but not past the image border: outside the frame nothing is seen to hide
    anything (a box cut by the border is not grown out of the picture)."""
    depth = np.full((H, W), 0.5)  # an occluder in front of everything
    owner = np.zeros((H, W), np.int32)
    fs = _space(depth, owner)
    own = pixel_mask(np.array([60 * W + 150]), W, H)  # the part: near the right edge
    a = _at(150, 60, 1.5)[None, :]
    right = _at(W + 40, 60, 1.5)[None, :]  # 40 px beyond the right border
    left = _at(100, 60, 1.5)[None, :]
    step = 1.5 / F  # one pixel at the part's depth, as completion samples sweeps
    for clip in (fs.clip, fs.clip_reference):
        end_r = clip(a, right, step, owner_id=0, own_part=own)
        end_l = clip(a, left, step, owner_id=0, own_part=own)
        u_r = F * (-end_r[0, 1]) / end_r[0, 0] + (W - 1) / 2  # world -y = optical x
        assert W - 2 <= u_r < W  # up to the last column, not beyond
        assert np.allclose(end_l, left)  # inward the hidden space goes on


def test_a_part_mask_leaves_out_the_occluder_it_was_closed_over():
    """The closed mask of a part at 2 m reaches 2 px over the edge of an occluder at
    1 m: those pixels show the occluder, not the part, and are not the part's own;
    the part's own pixels and the holes beside it stay in the mask."""
    depth = np.full((H, W), 2.0)
    depth[:, 83:] = 1.0  # an occluder from column 83 on
    depth[:, 70:72] = 0.0  # two columns without depth inside the part
    fs = _space(depth)
    uu, vv = np.meshgrid(np.arange(60, 84, 2), np.arange(40, 80, 2))
    pix = (vv * W + uu).ravel()  # sparse, as downsampled points are
    closed = pixel_mask(pix, W, H).reshape(H, W)
    own = fs.part_mask(pix, np.full(len(pix), 2.0)).reshape(H, W)
    assert closed[50, 83] and closed[50, 84]  # closed over the occluder's edge
    assert not own[:, 83:].any()
    assert np.array_equal(own[:, :83], closed[:, :83])  # holes at 70-71 kept
    assert np.array_equal(fs.part_mask(pix).reshape(H, W), closed)  # depth_m=None


def test_hidden_by_other_needs_a_nearer_surface_of_another_object():
    depth = np.full((H, W), 2.0)
    depth[:, 80:] = 1.0  # object 1 (owner 2) in front on the right
    owner = np.zeros((H, W), np.int32)
    owner[:, 80:] = 2
    owner[:, 40:60] = 1  # object 0 on the left, at 2 m
    fs = _space(depth, owner)
    pts = np.array([_at(100, 60, 1.5), _at(100, 60, 0.9), _at(50, 60, 2.5),
                    _at(20, 60, 2.5)])  # fmt: skip
    # behind object 1: hidden by another; in front of it: not hidden; behind object
    # 0's own surface: its own, not another's; behind the background: another's
    assert fs.hidden_by_other(pts, 0).tolist() == [True, False, False, True]
    assert fs.hidden_by_other(pts, 1).tolist() == [False, False, True, True]


def test_compiled_ends_and_path_length_equal_numpy_bit_for_bit():
    """`clip` measures the longest path and forms the end points in the kernel: the
    same roundings as np.linalg.norm(b - a, axis=1).max() and a + keep * (b - a)."""
    from kinect2hull import _clip_kernel as ck
    from kinect2hull.freespace import _paths

    rng = np.random.default_rng(3)
    depth = np.full((H, W), 2.0) + rng.normal(0, 0.002, (H, W))
    depth[40:80, 60:100] = 1.2
    fs = _space(depth)
    a = np.array([_at(u, v, z) for u, v, z in rng.uniform(5, 100, (300, 3)) / [1, 1, 50]])
    b = a + rng.normal(0, 0.2, a.shape) * rng.random((300, 1))
    for _ in range(3):
        got = ck.longest_path(a, b)
        assert got == np.linalg.norm(b - a, axis=1).max()
        b = b * 1.0000001 + 1e-9
    a_, b_, n = _paths(a, b, 0.004, 96)
    k = fs._kernel_images
    keep = ck.clip_paths(
        a_, b_, n, k["rot"], k["trans"], k["intr"], k["shape"], k["depth"], k["raw"],
        k["none_f32"], k["owner"], k["none_bool"], -1, k["tol"], ck.MODE_FREE, 3,
    )  # fmt: skip
    assert 0 < np.count_nonzero((keep > 0) & (keep < 1))
    ref = a_ + keep[:, None] * (b_ - a_)
    assert fs.clip(a, b, 0.004).tobytes() == ref.tobytes()
    nan = b.copy()
    nan[7, 1] = np.nan
    assert np.isnan(ck.longest_path(a, nan))


def test_part_mask_equals_the_whole_image_pass():
    """`part_mask` clears the nearer-surface pixels within the mask's box only: the
    same mask as testing every pixel of the closed mask, on random parts over random
    depth (float32 comparisons as before)."""
    rng = np.random.default_rng(5)
    depth = rng.uniform(0.5, 3.0, (H, W))
    depth[rng.random((H, W)) < 0.1] = 0.0
    fs = _space(depth)
    changed = 0
    for _ in range(20):
        v0, u0 = rng.integers(0, H - 10), rng.integers(0, W - 10)
        vv = rng.integers(v0, min(v0 + 40, H), 200)
        uu = rng.integers(u0, min(u0 + 60, W), 200)
        pix = vv * W + uu
        z = rng.uniform(0.8, 2.5, len(pix))
        got = fs.part_mask(pix, z)
        ref = pixel_mask(pix, W, H)
        idx = np.flatnonzero(ref)
        d = fs.raw.reshape(-1).take(idx)
        band = float(fs.band(np.array([float(z.min())]))[0])
        ref[idx[(d > 0) & (d < float(z.min()) - band)]] = False
        np.testing.assert_array_equal(got, ref)
        changed += int(np.count_nonzero(pixel_mask(pix, W, H) & ~got))
    assert changed > 100


def test_compiled_free_unfiltered_equals_numpy():
    """The compiled seen-free test answers as `_project` and the band in numpy, for
    points in front of, at and behind the measured depth, behind the camera and
    outside the image; with and without the unfiltered depth."""
    rng = np.random.default_rng(9)
    depth = np.full((H, W), 1.5) + rng.normal(0, 0.003, (H, W))
    depth[rng.random((H, W)) < 0.05] = 0.0
    depth[30:70, 40:90] = 0.9
    fs = _space(depth)
    plain = FreeSpace(free_depth_image(depth, 2), _camera(), 0.006, 3.0)
    u, v = rng.uniform(-20, W + 20, 3000), rng.uniform(-20, H + 20, 3000)
    z = rng.uniform(-0.5, 2.5, 3000)
    x = np.array([_at(*p) for p in zip(u, v, np.abs(z), strict=True)])
    x[z < 0] = 2 * _at(W / 2, H / 2, 0.0) - x[z < 0]  # behind the camera
    for space in (fs, plain):
        got = space.free_unfiltered(x)
        np.testing.assert_array_equal(got, space.free_unfiltered_reference(x))
        assert 300 < np.count_nonzero(got) < 2700
