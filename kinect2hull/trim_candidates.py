"""Candidate normals for the trimming cuts of `thin_trim`, and what they are computed
from: a piece's visible points (`VisiblePoints`), the hull's facets, the samples.

Each candidate is only a direction; `thin_trim.best_plane` places its offset. The
silhouette planes (`silhouette_normals`) pass through the camera centre along the
outline of the visible points' image: together they bound the points' shadow cone,
the only space the piece's own completion can hide in. Hull volume beyond one of them
is either seen free or hidden behind something else, which the cut's cost of hidden
samples weighs. Measured on bench/real_frames.py (13 frames plus dining seeds 14-20),
adding them moved the seen-free share down on 14 of 20 frames (dining mean
0.0444 -> 0.0429, TUM desk 0.0494 -> 0.0473) and up on 5 (worst: static seed 13
0.0557 -> 0.0578, NYU dining 4 0.0336 -> 0.0346).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import QhullError

from .hullops import cross3
from .qhull_direct import hull_equations, hull_vertex_index


class VisiblePoints:
    """What the cut candidates need of a piece's visible points, computed once: their
    hull vertices (the maximum of any projection is attained there), mean, principal
    axes and second moments."""

    def __init__(self, vis: np.ndarray, eye: np.ndarray | None = None) -> None:
        self.mean = vis.mean(axis=0)
        c = vis - self.mean
        _, _, self.axes = np.linalg.svd(c[:: max(1, len(c) // 2000)], full_matrices=False)
        try:
            self.extreme = vis[hull_vertex_index(vis)]
        except QhullError:
            self.extreme = vis
        self.n, self.sum, self.outer = len(vis), vis.sum(axis=0), vis.T @ vis
        self.silhouette = (
            np.zeros((0, 3)) if eye is None else silhouette_normals(self.extreme, eye)
        )


def cut_normals(
    planes: np.ndarray, v: VisiblePoints, x: np.ndarray, f: np.ndarray, keep_m: float
):
    """Unit normals to try: the hull's facets, both signs of the visible points'
    principal axes (a flat visible surface's normal cuts a completion grown off its
    face), the direction from the visible points to the seen-free samples, and the
    discriminants of the seen-free samples against the hidden ones (with and
    without the visible points)."""
    # a facet within keep_m of the visible points has nothing beyond its cut
    pl = sorted_unique_rows(np.round(planes, 9))
    reach = -pl[:, 3] - (v.extreme @ pl[:, :3].T).max(axis=0)
    cands = [pl[reach > keep_m, :3], v.axes, -v.axes, v.silhouette]
    nf = int(np.count_nonzero(f))
    if nf:
        xf, xh = x[f], x[~f]
        d = xf.mean(axis=0) - v.mean
        if np.linalg.norm(d) > 1e-9:
            cands.append(d[None, :])
        if nf >= 4 and len(xh) >= 4:
            a = moments(xf.sum(axis=0), xf.T @ xf, nf)
            sh, oh = xh.sum(axis=0), xh.T @ xh
            cands.append(lda_direction(a, moments(sh, oh, len(xh)))[None, :])
            b = moments(sh + v.sum, oh + v.outer, len(xh) + v.n)
            cands.append(lda_direction(a, b)[None, :])
    n = np.vstack(cands)
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def sorted_unique_rows(a: np.ndarray) -> np.ndarray:
    """np.unique(a, axis=0) for a (m, c) float array (the distinct rows in
    lexicographic order) by one lexsort, without np.unique's structured-dtype pass."""
    if len(a) < 2:
        return a
    s = a[np.lexsort(a.T[::-1])]
    keep = np.ones(len(s), dtype=bool)
    keep[1:] = np.any(s[1:] != s[:-1], axis=1)
    return s[keep]


def silhouette_normals(pts: np.ndarray, eye: np.ndarray) -> np.ndarray:
    """(m, 3) unit outward normals of the planes through the camera centre `eye` that
    touch the points `pts` (world frame) along their silhouette: one per edge of the
    convex hull of their image, in a pinhole frame looking along their mean ray (a
    line a u + b v + c = 0 of the image is the plane n.(x - eye) = 0 with
    n = a e1 + b e2 + c f). These planes bound the points' shadow cone, the only
    space their own completion can hide in; beyond them a hull is either seen free
    or hidden by something else."""
    r = pts - eye
    f = r.mean(axis=0)
    if len(pts) < 3 or np.linalg.norm(f) < 1e-9:
        return np.zeros((0, 3))
    f = f / np.linalg.norm(f)
    e1 = cross3(f, [1.0, 0.0, 0.0] if abs(f[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = cross3(f, e1)
    depth = r @ f
    if np.any(depth <= 1e-6):
        return np.zeros((0, 3))
    uv = np.stack([r @ e1, r @ e2], axis=1) / depth[:, None]
    try:
        eq = hull_equations(uv)  # (k, 3): a u + b v + c <= 0 inside
    except QhullError:
        return np.zeros((0, 3))
    n = eq[:, :1] * e1 + eq[:, 1:2] * e2 + eq[:, 2:3] * f
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def moments(total: np.ndarray, outer: np.ndarray, n: int):
    """(mean, covariance as np.cov) of n points from their sum and sum of outer
    products."""
    mean = total / n
    return mean, (outer - n * np.outer(mean, mean)) / max(n - 1, 1)


def lda_direction(a, b) -> np.ndarray:
    """Fisher's discriminant direction from the set `b` toward the set `a`, each given
    as (mean, covariance)."""
    cov = a[1] + b[1]
    cov = cov + np.eye(3) * (1e-9 + 1e-6 * np.trace(cov))
    return np.linalg.solve(cov, a[0] - b[0])
