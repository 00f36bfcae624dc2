"""hull_samples: the compiled sample arithmetic against its numpy reference."""

import numpy as np

from kinect2hull.hull_samples import sample_hull
from kinect2hull.hullops import bounded_hull


def test_compiled_samples_equal_the_numpy_ones_bit_for_bit():
    for seed in range(6):
        g = np.random.default_rng(seed)
        h = bounded_hull(g.normal(size=(int(g.integers(8, 300)), 3)), "h", 0)
        got = sample_hull(h, 5000, np.random.default_rng(seed))
        ref = sample_hull(h, 5000, np.random.default_rng(seed), compiled=False)
        assert got.shape == (5000, 3)
        np.testing.assert_array_equal(got, ref)
        assert h.contains(got, 1e-12).all()


def test_samples_draw_the_same_stream_either_way():
    h = bounded_hull(np.random.default_rng(0).normal(size=(50, 3)), "h", 0)
    a, b = np.random.default_rng(3), np.random.default_rng(3)
    sample_hull(h, 700, a)
    sample_hull(h, 700, b, compiled=False)
    assert a.random() == b.random()


def test_flat_hull_gives_no_samples_and_draws_nothing():
    from kinect2hull.hulls import Hull

    h = bounded_hull(np.random.default_rng(0).normal(size=(20, 3)), "h", 0)
    squash = [1.0, 1.0, 0.0]
    flat = Hull(
        **{**h.__dict__, "vertices": h.vertices * squash, "centroid": h.centroid * squash}
    )
    rng = np.random.default_rng(1)
    assert sample_hull(flat, 100, rng).shape == (0, 3)
    assert rng.random() == np.random.default_rng(1).random()


def test_compiled_tetrahedra_equal_numpy_also_past_one_sum_block():
    """The volumes, their total (numpy's blocked pairwise sum, up to 128 values per
    block; longer arrays in numpy) and so the samples are numpy's to the bit, for
    hulls with fewer and with more than 128 faces."""
    from kinect2hull.hull_samples import _BLOCK, _block_sum, _tetra_compiled, _tetra_numpy

    faces = []
    for seed in range(12):
        g = np.random.default_rng(seed)
        p = g.normal(size=(int(g.integers(20, 2000)), 3))
        if seed % 2:
            p /= np.linalg.norm(p, axis=1, keepdims=True)  # on a sphere: many faces
        h = bounded_hull(p, "h", 0, max_vertices=400)
        c = np.asarray(h.centroid, dtype=np.float64)
        got = _tetra_compiled(h.vertices, h.faces, c)
        ref = _tetra_numpy(h.vertices, h.faces, c)
        for x, y in zip(got, ref, strict=True):
            assert np.asarray(x).tobytes() == np.asarray(y).tobytes()
        a = sample_hull(h, 999, np.random.default_rng(seed))
        b = sample_hull(h, 999, np.random.default_rng(seed), compiled=False)
        np.testing.assert_array_equal(a, b)
        faces.append(len(h.faces))
    assert min(faces) < _BLOCK < max(faces)
    for n in (0, 1, 7, 8, 9, 64, 127, 128):
        x = np.random.default_rng(n).random(n) * 1e-3
        assert _block_sum(x) == x.sum()
