"""Compiled edge search of `clustering.organised_clusters` (numba, `cache=True`).

The numpy version makes one pass over all nodes per window offset (12 for radius 2),
each a handful of gathers and temporaries. The kernel visits the same pairs in the
same order and keeps the same ones: squared distances summed as numpy's einsum sums
three products ((x0 y0 + x2 y2) + x1 y1), compared with the larger tolerance of the two
nodes squared; so the same edges (tests/test_clustering.py).
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def window_edges(
    points, idx, member, h, w, offsets, node_tol, per_node, tol2
):  # pragma: no cover - compiled
    """(rows, cols) int64: for each (dv, du) of `offsets` (in order; only the forward
    half, each undirected edge once) and each node i of `idx` (in order), the pair
    (i, member[neighbour]) of grid neighbours closer than the tolerance: `node_tol`
    ((n,) per node, the larger of the pair's) when `per_node`, else sqrt(tol2)."""
    n = idx.shape[0]
    rows = np.empty(n * offsets.shape[0], dtype=np.int64)
    cols = np.empty(n * offsets.shape[0], dtype=np.int64)
    cnt = 0
    for o in range(offsets.shape[0]):
        dv, du = offsets[o, 0], offsets[o, 1]
        if dv < 0 or (dv == 0 and du <= 0):
            continue
        for i in range(n):
            p = idx[i]
            vv, uu = p // w + dv, p % w + du
            if vv < 0 or vv >= h or uu < 0 or uu >= w:
                continue
            nb = vv * w + uu
            j = member[nb]
            if j < 0:
                continue
            d0 = points[nb, 0] - points[p, 0]
            d1 = points[nb, 1] - points[p, 1]
            d2 = points[nb, 2] - points[p, 2]
            s = (d0 * d0 + d2 * d2) + d1 * d1
            if per_node:
                a, b = node_tol[i], node_tol[j]
                t = a if a >= b else b
                if np.isnan(a) or np.isnan(b):
                    t = np.nan
                lim = t * t
            else:
                lim = tol2
            if s <= lim:
                rows[cnt] = i
                cols[cnt] = j
                cnt += 1
    return rows[:cnt].copy(), cols[:cnt].copy()
