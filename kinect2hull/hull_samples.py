"""Uniform Monte-Carlo samples inside a convex hull, and the share of them the camera saw
empty: the measure `thin_split` and `thin_trim` decide on.

A hull is cut into tetrahedra from its centroid to each face; a sample picks one by
volume and is then uniform inside it (the unit cube folded onto the simplex, Rocchini &
Cignoni 2000), with no rejection, so a thin hull costs what a round one does. The random
numbers are drawn in numpy (the stream is the caller's `rng`), the arithmetic is
compiled (`_tetra_kernel`, `_cdf_kernel`, `_fold_kernel`: the same operations in the same
order as `_tetra_numpy` and `_fold_numpy`, numpy's sum included, so the same samples to
the bit; tests/test_hull_samples.py).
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
    c = np.ascontiguousarray(hull.centroid, dtype=np.float64)
    tets = _tetra_compiled if compiled else _tetra_numpy
    a, b, d, vol, tot = tets(
        np.ascontiguousarray(hull.vertices, dtype=np.float64),
        np.ascontiguousarray(hull.faces, dtype=np.int64),
        c,
    )
    if n <= 0 or tot <= 0.0 or not np.isfinite(tot):
        return np.zeros((0, 3))
    # = rng.choice(len(vol), size=n, p=vol / tot), the same draws without its checks
    if compiled:
        cdf = _cdf_kernel(vol, tot)
    else:
        cdf = np.cumsum(vol / tot)
        cdf /= cdf[-1]
    r = rng.random(n)
    u = rng.random((n, 3))
    fold = _fold_kernel if compiled else _fold_numpy
    return fold(c, a, b, d, cdf, r, u)


def _tetra_numpy(vertices, faces, c):
    """(a, b, d, vol, tot): the face corners from the centroid `c`, the tetrahedra
    (c, face)'s volumes (times 6) and their total."""
    tri = vertices[faces]  # (m, 3, 3)
    a, b, d = tri[:, 0] - c, tri[:, 1] - c, tri[:, 2] - c
    vol = np.abs(np.einsum("ij,ij->i", a, _cross(b, d)))
    return a, b, d, vol, float(vol.sum())


_BLOCK = 128
"""numpy sums a contiguous array in blocks of up to this many (its pairwise sum)."""


@njit(cache=True)
def _block_sum(x):  # pragma: no cover - compiled
    """numpy's sum of a 1-D array of at most `_BLOCK` values, in its order (8 running
    sums, combined pairwise, then the rest), so `x.sum()` to the bit."""
    n = len(x)
    if n < 8:
        res = 0.0
        for i in range(n):
            res += x[i]
        return res
    r = x[:8].copy()
    i = 8
    while i < n - n % 8:
        for j in range(8):
            r[j] += x[i + j]
        i += 8
    res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]))
    while i < n:
        res += x[i]
        i += 1
    return res


def _tetra_compiled(vertices, faces, c):
    """`_tetra_numpy`, compiled: the same roundings (`_cross`'s products, einsum's
    order (x0 y0 + x2 y2) + x1 y1, numpy's sum, a running cumsum)."""
    a, b, d, vol = _tetra_kernel(vertices, faces, c)
    # numpy halves longer arrays before its blocks: that recursion stays in numpy
    tot = _block_sum(vol) if len(vol) <= _BLOCK else float(vol.sum())
    return a, b, d, vol, float(tot)


@njit(cache=True)
def _tetra_kernel(vertices, faces, c):  # pragma: no cover - compiled
    """(a, b, d, vol) of `_tetra_numpy`: the corners from `c` and |a . (b x d)|."""
    m = faces.shape[0]
    a = np.empty((m, 3))
    b = np.empty((m, 3))
    d = np.empty((m, 3))
    vol = np.empty(m)
    for i in range(m):
        for j in range(3):
            a[i, j] = vertices[faces[i, 0], j] - c[j]
            b[i, j] = vertices[faces[i, 1], j] - c[j]
            d[i, j] = vertices[faces[i, 2], j] - c[j]
        x0 = b[i, 1] * d[i, 2] - b[i, 2] * d[i, 1]
        x1 = b[i, 2] * d[i, 0] - b[i, 0] * d[i, 2]
        x2 = b[i, 0] * d[i, 1] - b[i, 1] * d[i, 0]
        vol[i] = abs((a[i, 0] * x0 + a[i, 2] * x2) + a[i, 1] * x1)
    return a, b, d, vol


@njit(cache=True)
def _cdf_kernel(vol, tot):  # pragma: no cover - compiled
    """np.cumsum(vol / tot) divided by its last value (tot > 0)."""
    m = len(vol)
    cdf = np.empty(m)
    run = 0.0
    for i in range(m):
        q = vol[i] / tot
        run = q if i == 0 else run + q
        cdf[i] = run
    if m:
        last = cdf[m - 1]
        for i in range(m):
            cdf[i] = cdf[i] / last
    return cdf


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
