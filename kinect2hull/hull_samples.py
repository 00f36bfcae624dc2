"""Uniform Monte-Carlo samples inside a convex hull, and the share of them the camera saw
empty: the measure `thin_split` and `thin_trim` decide on.

A hull is cut into tetrahedra from its centroid to each face; a sample picks one by
volume and is then uniform inside it (the unit cube folded onto the simplex, Rocchini &
Cignoni 2000), with no rejection, so a thin hull costs what a round one does. The random
numbers are drawn in numpy (the stream is the caller's `rng`), the arithmetic on them is
compiled (`_fold_kernel`: the same operations in the same order as `_fold_numpy`, so
the same samples to the bit; tests/test_hull_samples.py).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .freespace import FreeSpace
from .hullops import _cross
from .hulls import Hull


def seen_free(space: FreeSpace, x: np.ndarray) -> np.ndarray:
    """(n,) bool: world points in front of the measured (unfiltered) depth at their
    pixel by more than the noise band: space the camera saw to be empty."""
    return space.free_unfiltered(x)


def sample_hull(
    hull: Hull, n: int, rng: np.random.Generator, compiled: bool = True
) -> np.ndarray:
    """(n, 3) points uniform inside `hull` (world frame, metres); (0, 3) when the hull
    has no volume. Draws n + 3n doubles from `rng` (none when it returns early).
    `compiled=False` does the arithmetic in numpy (`_fold_numpy`, the reference)."""
    c = np.asarray(hull.centroid, dtype=np.float64)
    tri = hull.vertices[hull.faces]  # (m, 3, 3)
    a, b, d = tri[:, 0] - c, tri[:, 1] - c, tri[:, 2] - c
    vol = np.abs(np.einsum("ij,ij->i", a, _cross(b, d)))
    tot = float(vol.sum())
    if n <= 0 or tot <= 0.0 or not np.isfinite(tot):
        return np.zeros((0, 3))
    # = rng.choice(len(vol), size=n, p=vol / tot), the same draws without its checks
    cdf = np.cumsum(vol / tot)
    cdf /= cdf[-1]
    r = rng.random(n)
    u = rng.random((n, 3))
    fold = _fold_kernel if compiled else _fold_numpy
    return fold(c, a, b, d, cdf, r, u)


def _fold_numpy(c, a, b, d, cdf, r, u):
    """Samples from the draws: tetrahedron by `r` against the volume `cdf`, position in
    it by `u` folded onto the simplex."""
    f = np.minimum(np.searchsorted(cdf, r, side="right"), len(cdf) - 1)
    s, t, w = u[:, 0], u[:, 1], u[:, 2]
    m = s + t > 1.0
    s, t = np.where(m, 1.0 - s, s), np.where(m, 1.0 - t, t)
    m1 = t + w > 1.0
    m2 = ~m1 & (s + t + w > 1.0)
    s, t, w = (
        np.where(m2, 1.0 - t - w, s),
        np.where(m1, 1.0 - w, t),
        np.where(m1, 1.0 - s - t, np.where(m2, s + t + w - 1.0, w)),
    )
    return c + s[:, None] * a[f] + t[:, None] * b[f] + w[:, None] * d[f]


@njit(cache=True)
def _fold_kernel(c, a, b, d, cdf, r, u):  # pragma: no cover - compiled
    """`_fold_numpy`, compiled: per sample, the same operations in the same order."""
    n = len(r)
    out = np.zeros((n, 3))
    last = len(cdf) - 1
    for i in range(n):
        f = min(np.searchsorted(cdf, r[i], side="right"), last)
        s, t, w = u[i, 0], u[i, 1], u[i, 2]
        if s + t > 1.0:
            s, t = 1.0 - s, 1.0 - t
        if t + w > 1.0:
            s, t, w = s, 1.0 - w, 1.0 - s - t
        elif s + t + w > 1.0:
            s, t, w = 1.0 - t - w, t, s + t + w - 1.0
        for j in range(3):
            out[i, j] = c[j] + s * a[f, j] + t * b[f, j] + w * d[f, j]
    return out


def free_fraction(hull: Hull, space: FreeSpace, rng: np.random.Generator, n: int):
    """(fraction, samples (n, 3), free mask (n,)) of a hull's volume the camera saw
    empty, from n samples (`sample_hull`, `seen_free`)."""
    x = sample_hull(hull, n, rng)
    if len(x) == 0:
        return 0.0, x, np.zeros(0, dtype=bool)
    f = seen_free(space, x)
    return float(f.mean()), x, f
