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
