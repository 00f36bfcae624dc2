"""Compiled mean viewing ray of a part for `completion` (numba, `cache=True`).

`completion._view_frame` averages the unit rays from the camera centre to every
visible point of a part (thousands per part, a few hundred parts per frame); in numpy
that is six passes over the points. The kernel makes one, with numpy's roundings in
numpy's order (the norm as sqrt((x^2 + y^2) + z^2), each ray divided by
max(norm, 1e-12), the rows summed first to last as an axis-0 sum does, then divided by
the count), so the same bits (tests/test_completion.py).
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def mean_unit_ray(pts, eye):  # pragma: no cover - compiled
    """(3,) mean of the unit vectors from `eye` (3,) to each row of (n, 3) `pts`:
    `_unit(pts - eye).mean(axis=0)` bit for bit (NaN for n = 0)."""
    n = pts.shape[0]
    out = np.full(3, np.nan)
    if n == 0:
        return out
    s = np.empty(3)
    for i in range(n):
        d0 = pts[i, 0] - eye[0]
        d1 = pts[i, 1] - eye[1]
        d2 = pts[i, 2] - eye[2]
        m = max(np.sqrt(d0 * d0 + d1 * d1 + d2 * d2), 1e-12)
        if i == 0:  # an axis-0 sum starts from the first row (keeps a -0.0)
            s[0], s[1], s[2] = d0 / m, d1 / m, d2 / m
        else:
            s[0] += d0 / m
            s[1] += d1 / m
            s[2] += d2 / m
    for j in range(3):
        out[j] = s[j] / n
    return out
