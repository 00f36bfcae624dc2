"""wcseg.farthest_point_sample: the compiled loop against the numpy one."""

import numpy as np

from kinect2hull.wcseg import farthest_point_sample


def test_compiled_sampling_picks_the_numpy_indices():
    """Random clouds and grid points (equal distances: the first largest wins in
    both), every sample count from 1 to all points."""
    for seed in range(120):
        g = np.random.default_rng(seed)
        n = int(g.integers(2, 600))
        grid = seed % 3 == 0
        pts = g.integers(0, 5, (n, 3)) * 0.01 if grid else g.normal(size=(n, 3))
        m = int(g.integers(1, n + 1))
        got = farthest_point_sample(pts, m, np.random.default_rng(seed))
        ref = farthest_point_sample(pts, m, np.random.default_rng(seed), compiled=False)
        np.testing.assert_array_equal(got, ref)


def test_the_ends_of_a_line_come_first():
    """Points on a line: from the random start, the farther end (from the midpoint
    the lower index, the first of two equal distances), then the point farthest
    from both (from an end: the midpoint)."""
    pts = np.c_[np.linspace(0.0, 1.0, 11), np.zeros(11), np.zeros(11)]
    for seed in range(12):
        first = int(np.random.default_rng(seed).integers(11))
        idx = farthest_point_sample(pts, 3, np.random.default_rng(seed))
        far = 10 if first < 5 else 0
        assert idx[:2].tolist() == [first, far]
        if first in (0, 10):
            assert idx[2] == 5
