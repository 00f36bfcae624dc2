"""A single plane fitted by seeded RANSAC: the `Plane` result and `fit_plane_ransac`.

Used by `planes.detect_planes` for walls and other non-horizontal structures, and by
`live.plane` for the live loop's support plane. Randomness comes only from the `rng`
passed in.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Plane:
    """A plane n.x + d = 0 with unit normal `normal` (3,) and offset `d` (metres).

    The normal points toward the camera (the side the sensor saw the plane from).
    """

    normal: np.ndarray
    d: float
    inliers: np.ndarray  # (k,) int64 indices into the points given to the fit

    @property
    def equation(self) -> np.ndarray:
        """(4,) [a, b, c, d]."""
        return np.append(self.normal, self.d)


def fit_plane_ransac(
    points: np.ndarray,
    threshold_m: float,
    rng: np.random.Generator,
    iterations: int = 256,
    up: np.ndarray | None = None,
    max_tilt_deg: float = 30.0,
    viewpoint: np.ndarray | None = None,
) -> Plane | None:
    """Seeded RANSAC plane fit with least-squares refinement; None if no plane found.

    All hypotheses are scored at once (vectorised). With `up`, only planes whose normal
    is within `max_tilt_deg` of `up` are accepted (a support surface is horizontal).
    The normal is oriented toward `viewpoint` when given, else along `up`.
    """
    n = len(points)
    if n < 3:
        return None
    # score on a subsample for speed; refine on all points
    # with replacement: a full permutation of n just to draw 2000 costs more than the fit
    sub = points if n <= 2000 else points[rng.integers(0, n, 2000)]
    tri = rng.integers(0, len(sub), size=(iterations, 3))
    a, b, c = sub[tri[:, 0]], sub[tri[:, 1]], sub[tri[:, 2]]
    nrm = np.cross(b - a, c - a)
    ln = np.linalg.norm(nrm, axis=1)
    good = ln > 1e-12
    nrm[good] /= ln[good, None]
    if up is not None:
        upv = np.asarray(up, dtype=np.float64) / np.linalg.norm(up)
        good &= np.abs(nrm @ upv) >= np.cos(np.deg2rad(max_tilt_deg))
    if not np.any(good):
        return None
    nrm, a = nrm[good], a[good]
    d = -np.einsum("ij,ij->i", nrm, a)
    # score in float32 relative to the first sample point: half the memory traffic of
    # float64, and centring keeps the 1e-7 relative rounding far below the threshold
    o = sub[0]
    sub32 = (sub - o).astype(np.float32)
    d32 = (d + nrm @ o).astype(np.float32)
    res = sub32 @ nrm.T.astype(np.float32)
    res += d32
    scores = np.count_nonzero(np.abs(res) <= np.float32(threshold_m), axis=0)
    best = int(np.argmax(scores))
    normal, off = nrm[best], d[best]
    # refine: least squares on the inliers of a fixed subsample (5000 points pin a
    # plane far below sensor noise), then select inliers among all points once
    ref = points if n <= 5000 else points[rng.integers(0, n, 5000)]
    for _ in range(3):
        inl = np.flatnonzero(np.abs(ref @ normal + off) <= threshold_m)
        if len(inl) < 3:
            return None
        centre = ref[inl].mean(axis=0)
        dev = ref[inl] - centre
        normal = np.linalg.eigh(dev.T @ dev)[1][:, 0]  # smallest-variance direction
        off = -float(normal @ centre)
    if viewpoint is not None:
        if normal @ np.asarray(viewpoint) + off < 0:
            normal, off = -normal, -off
    elif up is not None and normal @ upv < 0:
        normal, off = -normal, -off
    if up is not None and abs(normal @ upv) < np.cos(np.deg2rad(max_tilt_deg)):
        return None
    inl = np.flatnonzero(np.abs(points @ normal + off) <= threshold_m)
    return Plane(normal=normal, d=float(off), inliers=inl.astype(np.int64))
