"""Concave-but-thin structures (issue 12, item 4): pieces whose hulls bridge space the
camera saw empty are split (`kinect2hull.thin_split`), without losing any point.

The scene: a rendered comb (five vertical slats 3 cm wide with 5 cm gaps, a top rail
and a foot) standing on a table, a panel 35 cm behind it, so the camera sees the
panel through the gaps. The comb's points form one object; as one convex piece its
hull spans the gaps. The hull builder of the tests is a stand-in completion (the
piece's points pushed 2 cm back along their viewing rays, clipped at seen-free
space), so the test measures the splitting, not the completion rules.
"""

from __future__ import annotations

import numpy as np
import pytest
from synth_frames import object_before_panel

from kinect2hull.errors import ConfigError
from kinect2hull.hullops import bounded_hull
from kinect2hull.rooms import _box, _merge
from kinect2hull.thin_split import (
    ThinSplitParams,
    cover_points,
    free_fraction,
    sample_hull,
    seen_free,
    split_thin_parts,
)

UP = np.array([0.0, 0.0, 1.0])


def _comb():
    w, gap, h = 0.03, 0.05, 0.35
    ys = (np.arange(5) - 2) * (w + gap)
    parts = [
        _box(f"s{i}", (0.0, y, 0.02 + h / 2), (0.02, w, h)) for i, y in enumerate(ys)
    ]
    span = ys[-1] - ys[0] + w
    parts.append(_box("rail", (0.0, 0.0, 0.02 + h + 0.02), (0.02, span, 0.04)))
    parts.append(_box("foot", (0.0, 0.0, 0.01), (0.06, span, 0.02)))
    return _merge("comb", parts)


@pytest.fixture(scope="module")
def comb():
    """(points (n, 3) of the comb, FreeSpace of the frame)."""
    pts, space = object_before_panel(_comb(), (1.0, 0.15, 0.35), (0.0, 0.0, 0.2))
    return pts[::2], space  # every other point: enough, and faster


def _builder(pts, space):
    eye = space.camera.center_world

    def build(sel, k):
        p = pts[sel]
        ray = p - eye
        ray /= np.linalg.norm(ray, axis=1, keepdims=True)
        back = space.clip(p, p + 0.02 * ray, 0.002)
        return bounded_hull(
            np.vstack([p, back]), f"obj0-p{k}", 0, n_points=len(p), meta={"part": k}
        )

    return build


def _frame_fraction(hulls, space, seed=7):
    rng = np.random.default_rng(seed)
    vol = sum(h.volume_m3 for h in hulls)
    return sum(free_fraction(h, space, rng, 4000)[0] * h.volume_m3 for h in hulls) / vol


def test_sample_hull_is_uniform_inside():
    rng = np.random.default_rng(0)
    pts = rng.normal(size=(60, 3)) * [0.3, 0.02, 0.1]  # a thin slab
    h = bounded_hull(pts, "x", 0)
    x = sample_hull(h, 40000, rng)
    assert len(x) == 40000 and h.contains(x, 1e-12).all()
    box = rng.uniform(pts.min(0), pts.max(0), size=(400000, 3))
    ref = box[h.contains(box, 0.0)]
    for axis, t in ((0, 0.1), (1, 0.005), (2, -0.03)):
        assert np.mean(x[:, axis] > t) == pytest.approx(
            np.mean(ref[:, axis] > t), abs=0.01
        )
    assert x.mean(axis=0) == pytest.approx(h.centroid, abs=3e-3)


def test_one_piece_comb_bridges_the_gaps(comb):
    pts, space = comb
    h = _builder(pts, space)(np.ones(len(pts), bool), 0)
    assert _frame_fraction([h], space) > 0.25  # the gaps are a third of its front
    # the panel seen through a gap is free in front of it, a slat's surface is not
    gap_pt = np.array([[0.0, 0.04, 0.2]])  # between the middle slat and the next
    slat_pt = np.array([[0.012, 0.0, 0.2]])  # just in front of the middle slat
    assert seen_free(space, gap_pt)[0] and not seen_free(space, slat_pt)[0]


def _check_pieces(lab, hulls, pts):
    """Every point in its own piece's hull; ids, meta and labels agree."""
    assert (lab >= 0).all()
    for h in hulls:
        k = int(h.id.split("-p")[1])
        assert h.meta["part"] == k
        assert h.contains(pts[lab == k]).all()
    assert sorted(int(h.id.split("-p")[1]) for h in hulls) == list(range(len(hulls)))


def test_gap_partition_splits_the_comb_and_covers_its_points(comb):
    pts, space = comb
    build = _builder(pts, space)
    labels = np.zeros(len(pts), dtype=np.int64)
    one = build(labels == 0, 0)
    p = ThinSplitParams(gap_partition=True, max_pieces=16, cover_raw=False)
    lab, hulls = split_thin_parts(labels, [one], pts, build, space, UP, 0, p)
    before, after = _frame_fraction([one], space), _frame_fraction(hulls, space)
    assert len(hulls) >= 7  # five slats, the rail, the foot
    # 0.35 -> 0.066 here; 0.28-0.44 -> 0.04-0.07 on four other combs and views
    assert after <= 0.07 and after <= before / 5
    _check_pieces(lab, hulls, pts)
    # deterministic
    lab2, hulls2 = split_thin_parts(labels, [one], pts, build, space, UP, 0, p)
    assert np.array_equal(lab, lab2)
    assert [h.id for h in hulls] == [h.id for h in hulls2]
    pairs = zip(hulls, hulls2, strict=True)
    assert all(np.allclose(a.vertices, b.vertices) for a, b in pairs)


def test_plane_cut_splits_an_l(comb):
    """The rail and one end slat (a Gamma): one plane cut takes the notch out."""
    pts, space = comb
    gamma = (pts[:, 2] > 0.37) | ((pts[:, 1] < -0.14) & (pts[:, 2] > 0.03))
    sub = pts[gamma]
    build = _builder(sub, space)
    labels = np.zeros(len(sub), dtype=np.int64)
    one = build(labels == 0, 0)
    p = ThinSplitParams(min_free_volume_m3=0.0)  # a 1 l object: every cm^3 counts
    lab, hulls = split_thin_parts(labels, [one], sub, build, space, UP, 0, p)
    before, after = _frame_fraction([one], space), _frame_fraction(hulls, space)
    assert before > 0.2 and 2 <= len(hulls) <= 4
    assert after <= 0.05
    assert all("thin_split" in h.meta for h in hulls)
    _check_pieces(lab, hulls, sub)


def test_a_solid_piece_is_left_alone(comb):
    """A slat alone is not bridging anything: no split, same hull object back."""
    pts, space = comb
    one = np.abs(pts[:, 1]) < 0.02  # the middle slat (and its bit of rail and foot)
    one &= (pts[:, 2] > 0.03) & (pts[:, 2] < 0.36)
    sub = pts[one]
    b = _builder(sub, space)
    h = b(np.ones(len(sub), bool), 0)
    lab, hulls = split_thin_parts(np.zeros(len(sub), np.int64), [h], sub, b, space, UP, 0)
    assert hulls[0] is h and len(hulls) == 1


def test_cover_points_adds_exactly_the_outside_points():
    rng = np.random.default_rng(3)
    raw = rng.normal(size=(400, 3)) * [0.1, 0.1, 0.01]
    smooth = raw * [1.0, 1.0, 0.3]  # "denoised": flatter than the raw points
    h = bounded_hull(smooth, "obj0-p0", 0, meta={"part": 0, "max_vertices": 64})
    assert not h.contains(raw).all()
    (g,) = cover_points(np.zeros(400, np.int64), [h], raw)
    assert g.contains(raw).all() and g.contains(smooth).all()
    assert g.meta["raw_points_added"] == int((~h.contains(raw)).sum())
    both = bounded_hull(np.vstack([raw, smooth]), "r", 0)
    assert h.volume_m3 < g.volume_m3 <= both.volume_m3 + 1e-12


def test_params_are_checked():
    with pytest.raises(ConfigError, match="max_free_fraction"):
        ThinSplitParams(max_free_fraction=1.5)
    with pytest.raises(ConfigError, match="min_points"):
        ThinSplitParams(min_points=0)


def _brute_cut(pts, vertices, free, up, view, p, rng):
    """best_cut without pruning or side restriction: both hulls of every candidate."""
    from kinect2hull.split_cuts import (
        _axes,
        _halfspaces,
        _inside,
        _offsets,
        _score_points,
    )

    best, sub = None, _score_points(pts, p.score_points, rng)
    for a in _axes(pts, up, view):
        for c in _offsets(pts @ a, p.min_points):
            cov = np.zeros(len(free), dtype=bool)
            for side, vside in ((sub @ a <= c, vertices @ a <= c),
                                (sub @ a > c, vertices @ a > c)):  # fmt: skip
                cov |= _inside(_halfspaces(np.vstack([sub[side], vertices[vside]])), free)
            if best is None or cov.sum() < best[2]:
                best = (a, float(c), int(cov.sum()))
    return best


def test_pruned_cut_scoring_matches_scoring_every_candidate():
    from kinect2hull.thin_split import best_cut

    p = ThinSplitParams()
    for seed in range(12):
        g = np.random.default_rng(seed)
        # an L or a bar with a gap: two boxes of points, random sizes
        n = int(g.integers(150, 600))
        lo = g.uniform(-0.2, 0.0, (2, 3))
        hi = lo + g.uniform(0.02, 0.3, (2, 3))
        k = g.integers(0, 2, n)
        pts = lo[k] + g.random((n, 3)) * (hi[k] - lo[k])
        h = bounded_hull(pts, "h", 0, max_vertices=1000)
        free = sample_hull(h, 800, g)[g.random(800) < 0.5]
        view = g.normal(size=3)
        view /= np.linalg.norm(view)
        got = best_cut(pts, h.vertices, free, UP, view, p, np.random.default_rng(seed))
        want = _brute_cut(pts, h.vertices, free, UP, view, p, np.random.default_rng(seed))
        assert got[2] == want[2] and got[1] == want[1]
        assert np.array_equal(got[0], want[0])
        assert got[2] < len(free)  # the case is not trivial: some cut helps


def test_sample_hull_draws_what_choice_draws():
    """The inlined face pick equals rng.choice(p=volumes) and leaves the stream where
    choice + random leave it (the split results depend on the stream)."""
    g = np.random.default_rng(3)
    h = bounded_hull(g.normal(size=(200, 3)) * [0.3, 0.1, 0.02], "h", 0)
    r1, r2 = np.random.default_rng(5), np.random.default_rng(5)
    x = sample_hull(h, 500, r1)
    c = h.centroid
    tri = h.vertices[h.faces] - c
    vol = np.abs(np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])))
    f = r2.choice(len(vol), size=500, p=vol / vol.sum())
    r2.random((500, 3))
    assert r1.random() == r2.random()
    # each sample lies in the tetrahedron of its chosen face
    for i in range(0, 500, 25):
        m = np.column_stack([tri[f[i]][0], tri[f[i]][1], tri[f[i]][2]])
        w = np.linalg.solve(m, x[i] - c)
        assert np.all(w >= -1e-9) and w.sum() <= 1 + 1e-9


def test_hull_cut_sides_need_fewer_points_than_a_completion():
    from kinect2hull.hull_cuts import lda_cut

    p = ThinSplitParams()
    assert p.hull_cut_min_points < p.min_points
    with pytest.raises(ConfigError, match="hull_cut_min_points"):
        ThinSplitParams(hull_cut_min_points=0)
    # a piece of 40 visible points whose seen-free samples lie on one side: a hull
    # cut may leave 8 of its points on a side, a re-completed side needs 30
    g = np.random.default_rng(1)
    x = g.random((2000, 3))
    free = x[:, 2] > 0.7
    vis = g.random((40, 3)) * [1.0, 1.0, 0.6] + [0.0, 0.0, 0.15]
    assert lda_cut(vis, x, free, p.min_points) is None
    n, c = lda_cut(vis, x, free, p.hull_cut_min_points)
    assert ((x @ n > c) != free).mean() < 0.1


def test_a_cut_predicted_to_gain_what_a_split_must_gain_is_tried():
    p = ThinSplitParams()
    assert p.min_predicted_gain <= p.min_gain


def test_small_pieces_are_hull_cut_only_in_an_object_mostly_seen_free(comb):
    """Two slats as one piece (its hull bridges the gap between them), too small for
    the main rule (min_free_volume_m3 set above its seen-free volume): the small-piece
    rule cuts it at the gap, by hull cuts only (its own sides, trimmed, no new
    completion); off, or in an object whose hulls are mostly hidden (a 0.1 m^3 hull
    behind the panel), it stays whole. The defaults' trims (cost, kept pixels) apply."""
    pts, space = comb
    two = (pts[:, 2] > 0.03) & (pts[:, 2] < 0.36) & (pts[:, 1] < -0.05)
    sub = pts[two]
    build = _builder(sub, space)
    labels = np.zeros(len(sub), dtype=np.int64)
    one = build(labels == 0, 0)
    before = _frame_fraction([one], space)
    big_only = dict(min_free_volume_m3=1.0, small_free_volume_m3=0.0)
    off = ThinSplitParams(**big_only, small_free_fraction=1.0)  # the rule off
    _, hulls = split_thin_parts(labels, [one], sub, build, space, UP, 0, off)
    assert len(hulls) == 1 and hulls[0] is one

    p = ThinSplitParams(**big_only, small_free_fraction=0.08)
    assert before > 2 * p.small_free_fraction
    lab, hulls = split_thin_parts(labels, [one], sub, build, space, UP, 0, p)
    # (cut at the gap; its sides, trimmed only by planes not facing away from the
    # camera, may be cut once more)
    assert 2 <= len(hulls) <= 3 and all(h.meta.get("hull_cut") for h in hulls)
    assert _frame_fraction(hulls, space) < 0.4 * before
    assert min(np.bincount(lab)) >= p.small_cut_min_points
    _check_pieces(lab, hulls, sub)

    # the same piece beside a large hidden hull: the object is not seen-free enough
    hidden = bounded_hull(
        np.array(np.meshgrid([-0.9, -0.5], [-0.3, 0.3], [0.05, 0.5])).reshape(3, -1).T,
        "obj0-p1", 0, n_points=1, meta={"part": 1},
    )  # fmt: skip
    assert _frame_fraction([hidden], space) == 0.0
    lab2 = np.append(labels, 1)
    pts2 = np.vstack([sub, [[-0.7, 0.0, 0.3]]])
    _, hulls = split_thin_parts(lab2, [one, hidden], pts2, build, space, UP, 0, p)
    assert len(hulls) == 2 and hulls[0] is one


def test_small_rule_params_are_checked():
    with pytest.raises(ConfigError, match="small_free_fraction"):
        ThinSplitParams(small_free_fraction=1.5)
    with pytest.raises(ConfigError, match="small_free_volume_m3"):
        ThinSplitParams(small_free_volume_m3=-1.0)
    with pytest.raises(ConfigError, match="small_cut_min_points"):
        ThinSplitParams(small_cut_min_points=0)
    for bad in ({"small_cut_max_away": 3.0}, {"small_cut_cost": 0.5},
                {"small_cut_keep_px": -1.0}):  # fmt: skip
        with pytest.raises(ConfigError, match="small_cut"):
            ThinSplitParams(**bad)
    t = ThinSplitParams(small_cut_cost=7.0, small_cut_keep_px=2.0).small_trim
    assert (t.cost, t.keep_px, t.max_away) == (7.0, 2.0, 0.05)


def test_joggled_side_hulls_hold_the_samples_the_exact_hull_holds():
    """`split_cuts._halfspaces` joggles qhull's input: on surface-like point sets
    (points on box faces, duplicates included) every sample farther than 1e-7 m from
    the hull's boundary gets the exact hull's answer, and flat sets stay None."""
    from scipy.spatial import ConvexHull

    from kinect2hull.split_cuts import _halfspaces, _inside

    g = np.random.default_rng(4)
    for trial in range(30):
        n = int(g.integers(20, 300))
        lo, size = g.uniform(-1.0, 1.0, 3), g.uniform(0.01, 0.5, 3)
        pts = lo + g.random((n, 3)) * size
        face = g.integers(0, 3, n)  # most points on one of three faces
        pts[np.arange(n), face] = lo[face]
        pts = np.vstack([pts, pts[: n // 10]])  # exact duplicates
        x = lo - 0.1 * size + g.random((2000, 3)) * 1.2 * size
        exact = ConvexHull(pts).equations
        d = np.max(x @ exact[:, :3].T + exact[:, 3], axis=1)
        far = np.abs(d) > 1e-7
        got = _inside(_halfspaces(pts), x)
        assert np.array_equal(got[far], d[far] <= 0), trial
        assert got[d < -1e-7].all() and not got[d > 1e-7].any()
    flat = g.random((50, 3))
    flat[:, 2] = 0.3
    assert _halfspaces(flat) is None
    assert _halfspaces(g.random((4, 3))) is None


def test_sample_seed_draws_other_samples_and_zero_is_the_object_index():
    from kinect2hull.thin_split import _object_seed

    assert _object_seed(3, ThinSplitParams()) == 3  # the seed of every earlier run
    assert _object_seed(3, ThinSplitParams(sample_seed=2)) not in (3, 2)
    assert _object_seed(3, ThinSplitParams(sample_seed=1)) != _object_seed(
        4, ThinSplitParams(sample_seed=1)
    )
    for bad in (-1, 1.5, True):
        with pytest.raises(ConfigError, match="sample_seed"):
            ThinSplitParams(sample_seed=bad)
