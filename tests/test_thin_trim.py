"""Trimming hulls back from seen-free space (`kinect2hull.thin_trim`): cuts keep every
visible point, remove seen-free volume, and give up hidden volume only where it is a
small share of what they remove."""

from __future__ import annotations

import numpy as np
import pytest

from kinect2hull.errors import ConfigError
from kinect2hull.hull_cuts import cut_hull, lda_cut
from kinect2hull.hull_samples import sample_hull
from kinect2hull.hullops import bounded_hull
from kinect2hull.thin_trim import TrimParams, best_plane, trim_hull

BOX = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float)


def _setup(seed: int = 0, n: int = 2000):
    """A unit-cube hull, its visible points (a slab x < 0.1) and uniform samples."""
    rng = np.random.default_rng(seed)
    h = bounded_hull(BOX, "obj0-p0", 0, meta={"part": 0})
    vis = rng.random((400, 3)) * [0.1, 1.0, 1.0]
    x = rng.random((n, 3))
    return h, vis, x, rng


def test_best_plane_cuts_off_the_free_half():
    h, vis, x, _ = _setup()
    free = x[:, 0] > 0.5
    n, c, nf, nh = best_plane(vis, h.planes[:, :3], x, free, 0.0, 4.0)
    assert np.allclose(n, [1.0, 0.0, 0.0])
    assert 0.45 < c <= 0.5 + 1e-9  # between the last hidden and first free sample
    assert nf == int(free.sum()) and nh == 0


def test_best_plane_keeps_the_visible_points_with_room():
    # free samples right up to the visible slab: the cut stops keep_m beyond it
    h, vis, x, _ = _setup()
    free = x[:, 0] > 0.05
    n, c, _, _ = best_plane(vis, h.planes[:, :3], x, free, 0.02, 4.0)
    assert np.allclose(n, [1.0, 0.0, 0.0])
    assert c >= (vis @ n).max() + 0.02 - 1e-12


def test_best_plane_refuses_a_mostly_hidden_region():
    # beyond x = 0.5 only 60 % of the samples are free: each hidden one costs 4
    h, vis, x, rng = _setup()
    free = (x[:, 0] > 0.5) & (rng.random(len(x)) < 0.6)
    out, _, _ = trim_hull(h, vis, x, free, 0.002, TrimParams(cost=4.0))
    assert out is h
    # at cost 1 the same region is worth cutting
    out, _, fs = trim_hull(h, vis, x, free, 0.002, TrimParams(cost=1.0))
    assert out.volume_m3 < 0.7 and np.all(out.contains(vis))


def test_trim_hull_removes_the_free_corner_and_keeps_every_visible_point():
    h, vis, x, _ = _setup()
    free = (x[:, 0] > 0.6) & (x[:, 2] > 0.5)  # a seen-free block in one corner
    out, xs, fs = trim_hull(h, vis, x, free, pixel_m=0.002)
    assert out is not h and out.meta["trim_planes"] >= 1
    assert np.all(out.contains(vis))
    assert fs.mean() <= 0.5 * free.mean()  # a corner block needs a diagonal cut
    # the hidden volume kept: every hidden sample the cut removed was paid for
    kept_hidden = np.count_nonzero(out.contains(x[~free]))
    assert kept_hidden >= 0.9 * np.count_nonzero(~free)
    assert out.volume_m3 < h.volume_m3 - 0.1


def test_trim_hull_leaves_interleaved_free_space_alone():
    h, vis, x, rng = _setup()
    free = rng.random(len(x)) < 0.3  # free samples everywhere, as noise would be
    out, xs, fs = trim_hull(h, vis, x, free, pixel_m=0.002)
    assert out is h and len(xs) == len(x)


def test_trim_hull_without_free_samples_is_the_identity():
    h, vis, x, _ = _setup()
    out, xs, fs = trim_hull(h, vis, x, np.zeros(len(x), bool), pixel_m=0.002)
    assert out is h


def test_max_away_forbids_cuts_behind_the_visible_surface():
    """The camera looks along +x at the visible slab x < 0.1; the back half of the
    cube is seen free. Any cut may take it (a plane facing away from the camera);
    with max_away = 0.05 no cut faces away, so the back stays (it is where a
    piece's own hidden back would be), and cuts across the view still may."""
    h, vis, x, _ = _setup()
    eye = np.array([-2.0, 0.5, 0.5])
    d = vis.mean(axis=0) - eye
    d /= np.linalg.norm(d)
    free = x[:, 0] > 0.5
    out, _, _ = trim_hull(h, vis, x, free, 0.002, TrimParams(), eye=eye)
    assert out.volume_m3 < 0.6  # the back half cut off by a back-facing plane
    out, _, _ = trim_hull(h, vis, x, free, 0.002, TrimParams(max_away=0.05), eye=eye)
    assert out is h
    # visible points only at y < 0.6 and the space beside them (y > 0.7) seen free:
    # a plane across the view (n . d = 0) still cuts it
    vis = vis[vis[:, 1] < 0.6]
    free = x[:, 1] > 0.7
    out, _, _ = trim_hull(h, vis, x, free, 0.002, TrimParams(max_away=0.05), eye=eye)
    assert out is not h and np.all(out.contains(vis)) and out.volume_m3 < 0.8
    new = [p for p in out.planes if not np.any(np.all(np.isclose(h.planes, p), axis=1))]
    assert new and all(float(p[:3] @ d) <= 0.05 for p in new)


@pytest.mark.parametrize(
    "kw",
    [{"cost": 0.5}, {"min_free_share": 0.0}, {"max_planes": -1}, {"keep_px": -1.0},
     {"max_away": 1.5}],
)
def test_trim_params_are_checked(kw):
    with pytest.raises(ConfigError):
        TrimParams(**kw)


@pytest.fixture(scope="module")
def slab():
    """(points of a rendered upright slab, FreeSpace of the frame): a board 4 cm
    thick on a table, a panel behind it."""
    from synth_frames import object_before_panel

    from kinect2hull.rooms import _box

    board = _box("board", (0.0, 0.0, 0.15), (0.04, 0.3, 0.3))
    return object_before_panel(board, (1.0, 0.15, 0.45), (0.0, 0.0, 0.15))


def test_trim_pieces_cuts_a_completion_grown_into_seen_free_space(slab):
    """A hull grown 25 cm toward the camera (space it saw empty) is cut back to the
    board; every point stays inside and the hidden back is kept."""
    from kinect2hull.thin_split import free_fraction
    from kinect2hull.thin_trim import trim_pieces

    pts, space = slab
    eye = space.camera.center_world
    ray = (pts - eye) / np.linalg.norm(pts - eye, axis=1, keepdims=True)
    grown = np.vstack([pts, pts - 0.25 * ray, pts + 0.04 * ray])
    h = bounded_hull(grown, "obj0-p0", 0, n_points=len(pts), meta={"part": 0})
    rng = np.random.default_rng(0)
    before = free_fraction(h, space, rng, 4000)[0]
    lab = np.zeros(len(pts), dtype=np.int64)
    (out,) = trim_pieces(lab, [h], pts, pts, space, seed=0)
    after = free_fraction(out, space, rng, 4000)[0]
    assert before > 0.5 and after < 0.1
    assert out.meta["trim_planes"] >= 1 and np.all(out.contains(pts))
    back = pts + 0.03 * ray  # hidden behind the board: not seen-free, kept
    assert np.mean(out.contains(back)) > 0.95
    # deterministic
    (again,) = trim_pieces(lab, [h], pts, pts, space, seed=0)
    assert np.array_equal(again.vertices, out.vertices)


def test_lda_cut_separates_free_from_hidden_samples():
    h, _, x, rng = _setup()
    vis = rng.random((400, 3))  # visible points on both sides of the boundary
    free = x[:, 2] + 0.3 * x[:, 0] > 0.6
    n, c = lda_cut(vis, x, free, min_points=30)
    n = n * np.sign(n[2])
    assert np.allclose(n / n[2], [0.3, 0.0, 1.0], atol=0.08)
    wrong = (x @ n > c) != free
    assert wrong.mean() < 0.03
    # no plane leaves min_points visible points on both sides
    assert lda_cut(vis[:10], x, free, min_points=30) is None


def test_cut_hull_sides_partition_the_parent_and_keep_their_points():
    h, _, x, rng = _setup()
    vis = rng.random((400, 3))
    n, c = np.array([0.0, 0.0, 1.0]), 0.4
    side = vis @ n <= c
    free = np.zeros(len(x), bool)
    (a, xa, _), (b, xb, _) = cut_hull(h, n, c, vis, side, x, free, 0.002)
    assert a.volume_m3 == pytest.approx(0.4) and b.volume_m3 == pytest.approx(0.6)
    assert np.all(a.contains(vis[side])) and np.all(b.contains(vis[~side]))
    assert len(xa) + len(xb) == len(x) and np.all(a.contains(xa, 1e-9))


def test_compiled_scan_finds_the_numpy_cuts():
    """`best_plane`'s compiled scan and its numpy reference agree exactly, ties too
    (coarse projections make many)."""
    rng = np.random.default_rng(5)
    for trial in range(40):
        n, k = int(rng.integers(5, 400)), int(rng.integers(1, 30))
        x = np.round(rng.random((n, 3)), 1 + trial % 3)
        normals = rng.normal(size=(k, 3))
        normals /= np.linalg.norm(normals, axis=1, keepdims=True)
        vis = rng.random((20, 3)) * 0.4
        free = rng.random(n) < rng.random()
        cost = 1.0 + trial % 4 + (0.37 if trial % 5 == 0 else 0.0)  # and not integral
        args = (vis, normals, x, free, 0.01 * (trial % 2), cost)
        for min_free in (1, 5):
            a = best_plane(*args, min_free=min_free, compiled=True)
            b = best_plane(*args, min_free=min_free, compiled=False)
            assert (a is None) == (b is None)
            if a is not None:
                assert np.array_equal(a[0], b[0]) and a[1:] == b[1:]


def test_sorted_unique_rows_is_numpy_unique():
    from kinect2hull.trim_candidates import sorted_unique_rows

    g = np.random.default_rng(4)
    for n in (0, 1, 2, 9, 80):
        a = np.round(g.normal(size=(n, 4)), 1)
        a = np.vstack([a, a[: n // 2]])  # duplicates, in another order
        g.shuffle(a)
        np.testing.assert_array_equal(sorted_unique_rows(a), np.unique(a, axis=0))


def test_silhouette_planes_pass_through_the_eye_and_touch_the_outline():
    from kinect2hull.trim_candidates import silhouette_normals

    g = np.random.default_rng(2)
    eye = np.array([0.3, -0.2, 0.1])
    pts = eye + g.uniform([-0.1, -0.1, 1.0], [0.1, 0.1, 1.2], (400, 3))
    n = silhouette_normals(pts, eye)
    assert len(n) >= 4
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0)
    s = (pts - eye) @ n.T  # the planes n.(x - eye) = 0 hold every point ...
    assert (s <= 1e-12).all()
    assert (s.max(axis=0) > -1e-12).all()  # ... and each touches one
    # the shadow cone: beyond the points along their rays is inside every plane,
    # beside them (same depth, outside the outline) is outside one
    behind = eye + 1.7 * (pts - eye)
    assert ((behind - eye) @ n.T <= 1e-12).all()
    beside = pts[:50] + [0.25, 0.0, 0.0]
    assert (((beside - eye) @ n.T).max(axis=1) > 0).all()


def test_silhouette_cut_trims_a_completion_leaving_its_shadow_cone():
    # a square patch facing the eye (at the origin) extruded back and sideways, not
    # along its rays: the extrusion leaves the patch's shadow cone on two sides, where
    # the camera sees past the patch (seen free); planes through the eye cut it off
    g = np.random.default_rng(5)
    vis = g.uniform([-0.1, -0.1, 1.0], [0.1, 0.1, 1.0 + 1e-3], (600, 3))
    h = bounded_hull(np.vstack([vis, vis + [-0.15, -0.15, 0.5]]), "obj0-p0", 0)
    x = sample_hull(h, 4000, g)
    r = x[:, :2] / x[:, 2:]  # image coordinates: the cone is |u|, |v| <= 0.1
    free = (r < -0.1 - 1e-4).any(axis=1)
    assert 0.05 < free.mean() < 0.7
    eye = np.zeros(3)
    with_s, xs, fs = trim_hull(h, vis, x, free, 0.002, eye=eye)
    without, _, fw = trim_hull(h, vis, x, free, 0.002, TrimParams(silhouette=False))
    assert with_s.contains(vis, 1e-9).all()
    assert fs.sum() < 0.1 * free.sum()  # nearly all of the free volume is gone
    assert fs.sum() < 0.5 * fw.sum()
    assert (~fs).sum() >= 0.97 * (~free).sum()  # and the shadow cone stays
