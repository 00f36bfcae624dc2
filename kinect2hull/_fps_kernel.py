"""Compiled farthest-point sampling for `wcseg.farthest_point_sample` (numba,
`cache=True`).

The numpy version builds the candidates' squared distances at once and then runs a
Python loop of one argmax and one minimum per sample (~100 samples per object, ~3 us
of dispatch each). The kernel does the same in one call: the squared distances as
numpy forms them ((dx^2 + dy^2) + dz^2, per pair), the first largest remaining
distance at each step (np.argmax's choice), the running minimum; so the same indices.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def farthest_point_indices(points, m, first):  # pragma: no cover - compiled
    """(m,) int64 indices of farthest-point sampling of (n, 3) `points` (m <= n)
    from index `first`: each next one the point farthest from those chosen (the
    lowest index among equals)."""
    n = points.shape[0]
    idx = np.zeros(m, dtype=np.int64)
    idx[0] = first
    d2 = np.empty(n)
    for k in range(n):
        d0 = points[first, 0] - points[k, 0]
        d1 = points[first, 1] - points[k, 1]
        d2_ = points[first, 2] - points[k, 2]
        d2[k] = d0 * d0 + d1 * d1 + d2_ * d2_
    for i in range(1, m):
        best = 0
        for k in range(1, n):
            if d2[k] > d2[best]:
                best = k
        idx[i] = best
        for k in range(n):
            e0 = points[best, 0] - points[k, 0]
            e1 = points[best, 1] - points[k, 1]
            e2 = points[best, 2] - points[k, 2]
            dk = e0 * e0 + e1 * e1 + e2 * e2
            if dk < d2[k]:
                d2[k] = dk
    return idx
