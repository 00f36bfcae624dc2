"""Plane search primitives: depth-adaptive inlier bands, direction grids in a cone,
height-histogram search for horizontal planes, least-squares refinement, and convex
polygons of planar point sets (area, width). Pure numpy/scipy; used by `planes`.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from .constants import KINECT_V1_BASELINE_M, KINECT_V1_DISPARITY_SUBPIXEL
from .noise import axial_sigma_m

#: Horizontal search: coarse direction grid spacing, its height bin and points scored
#: (a 1.5 deg error spreads a 3 m wide floor over 8 cm: two 3 cm bins still peak).
COARSE_STEP_DEG = 3.0
COARSE_BIN_M = 0.03
COARSE_POINTS = 600
#: Fine pass around the best coarse direction: spacing and points scored.
FINE_STEP_DEG = 1.0
FINE_POINTS = 2000
#: Least-squares refinements fit at most this many inliers.
REFINE_POINTS = 3000


def inlier_band_m(depth_m: np.ndarray, threshold_m: float) -> np.ndarray:
    """(n,) depth-adaptive plane band: max(threshold, 2 sigma_z(z) + q(z) / 2), with q
    the Kinect v1 disparity step at the camera's focal length of ~525 px."""
    z = np.asarray(depth_m, dtype=np.float64)
    q = z * z / (KINECT_V1_DISPARITY_SUBPIXEL * KINECT_V1_BASELINE_M * 525.0)
    return np.maximum(threshold_m, 2.0 * axial_sigma_m(z) + 0.5 * q)


def cone_directions(up: np.ndarray, cone_deg: float, step_deg: float) -> np.ndarray:
    """(k, 3) unit directions within `cone_deg` of `up`, ~`step_deg` apart (rings)."""
    u = np.asarray(up, dtype=np.float64)
    u = u / np.linalg.norm(u)
    a = np.cross(u, [1.0, 0.0, 0.0] if abs(u[0]) < 0.9 else [0.0, 1.0, 0.0])
    a /= np.linalg.norm(a)
    b = np.cross(u, a)
    out = [u]
    n_rings = int(np.ceil(cone_deg / step_deg))
    for i in range(1, n_rings + 1):
        t = np.deg2rad(min(i * step_deg, cone_deg))
        m = max(int(np.ceil(2 * np.pi * np.sin(t) / np.deg2rad(step_deg))), 6)
        ph = np.arange(m) * 2 * np.pi / m + (i % 2) * np.pi / m
        ring = np.cos(t) * u + np.sin(t) * (
            np.cos(ph)[:, None] * a + np.sin(ph)[:, None] * b
        )
        out.extend(ring)
    return np.asarray(out)


def refine_plane(
    pts: np.ndarray, band: np.ndarray, n: np.ndarray, d: float, iters: int = 2
):
    """Least-squares plane through the band inliers of (n, d), repeated; the fit uses
    at most REFINE_POINTS inliers (evenly spaced), the inlier test all points."""
    inl = np.abs(pts @ n + d) <= band
    for _ in range(iters):
        idx = np.flatnonzero(inl)
        if len(idx) < 3:
            break
        if len(idx) > REFINE_POINTS:
            idx = idx[:: len(idx) // REFINE_POINTS + 1]
        p = pts[idx]
        c = p.mean(axis=0)
        q = p - c
        nn = np.linalg.eigh(q.T @ q)[1][:, 0]
        if nn @ n < 0:
            nn = -nn
        n, d = nn, float(-nn @ c)
        inl = np.abs(pts @ n + d) <= band
    return n, d, inl


def _best_peak(h: np.ndarray, bin_m: float) -> tuple[int, int, int, float]:
    """Over the columns (directions) of heights h (m, k): the fullest window of two
    adjacent bins of width bin_m: (direction, bin, count, window centre height)."""
    lo = h.min(axis=0)
    bins = ((h - lo) * np.float32(1.0 / bin_m)).astype(np.int32)
    nb = int(bins.max()) + 2
    bins += np.arange(h.shape[1], dtype=np.int32) * nb
    cnt = np.bincount(bins.ravel(), minlength=nb * h.shape[1]).reshape(h.shape[1], nb)
    score = cnt[:, :-1] + cnt[:, 1:]
    k, j = np.unravel_index(int(np.argmax(score)), score.shape)
    return int(k), int(j), int(score[k, j]), float(lo[k] + (j + 1) * bin_m)


def horizontal_candidates(
    pts: np.ndarray,
    band: np.ndarray,
    up: np.ndarray,
    cone_deg: float,
    min_points: int,
    max_planes: int,
    rng: np.random.Generator,
) -> list[tuple[np.ndarray, float, np.ndarray]]:
    """Horizontal planes (normal within `cone_deg` of `up`, oriented along it) as
    (normal, d, inlier mask) by height histograms: a coarse pass over directions
    COARSE_STEP_DEG apart with wide bins, a fine pass around its best direction, then a
    least-squares refinement; the inliers are set aside and the search repeats."""
    coarse = cone_directions(up, cone_deg, COARSE_STEP_DEG)
    coarse32 = coarse.astype(np.float32)
    # heights in float32 about a local origin: 1e-7 relative rounding << 1 mm
    pts32 = (pts - pts.mean(axis=0)).astype(np.float32) if len(pts) else pts
    shift = pts.mean(axis=0) if len(pts) else np.zeros(3)
    free = np.ones(len(pts), dtype=bool)
    out = []
    thr = float(np.min(band)) if len(band) else 0.01
    rejected = 0
    for _ in range(2 * max_planes):
        if len(out) >= max_planes or rejected >= 2:
            break
        idx = np.flatnonzero(free)
        if len(idx) < max(min_points, 3):
            break
        m = min(len(idx), COARSE_POINTS)
        sub = np.sort(rng.choice(idx, m, replace=False)) if m < len(idx) else idx
        k, _, _, _ = _best_peak(pts32[sub] @ coarse32.T, COARSE_BIN_M)
        fine = cone_directions(coarse[k], COARSE_STEP_DEG, FINE_STEP_DEG)
        m = min(len(idx), FINE_POINTS)
        sub = np.sort(rng.choice(idx, m, replace=False)) if m < len(idx) else idx
        h = pts32[sub] @ fine.astype(np.float32).T
        kf, _, count, hc = _best_peak(h, thr)
        if count * len(idx) / len(sub) < min_points:
            break
        n, d, inl = refine_plane(pts, band, fine[kf], -hc - float(fine[kf] @ shift))
        inl &= free
        tilt = np.degrees(np.arccos(np.clip(n @ up, -1, 1)))
        if tilt > cone_deg or np.count_nonzero(inl) < min_points:
            free[sub[np.abs(h[:, kf] - hc) <= thr]] = False  # drop this peak
            rejected += 1
            continue
        rejected = 0
        out.append((n, d, inl))
        free &= ~inl
    return out


def plane_polygon(pts: np.ndarray, n: np.ndarray, d: float) -> tuple[np.ndarray, float]:
    """Convex polygon (k, 3) of points projected onto the plane (counter-clockwise about
    n) and its area; an empty polygon for fewer than 3 non-collinear points."""
    if len(pts) < 3:
        return np.zeros((0, 3)), 0.0
    a = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
    a /= np.linalg.norm(a)
    b = np.cross(n, a)
    uv = np.stack([pts @ a, pts @ b], axis=1)  # a, b are orthogonal to n
    try:
        ch = ConvexHull(uv)
    except QhullError:
        return np.zeros((0, 3)), 0.0
    ring = uv[ch.vertices]  # counter-clockwise in (a, b), and a x b = n
    o = -d * n  # the plane's point nearest the origin: (a, b) coordinates are 0 there
    return o + ring[:, :1] * a + ring[:, 1:] * b, float(ch.volume)


def polygon_width_m(poly: np.ndarray) -> float:
    """Smallest width of a convex polygon (k, 3): over its edges, the largest distance
    of a vertex from the edge's line (rotating calipers)."""
    if len(poly) < 3:
        return 0.0
    e = np.roll(poly, -1, axis=0) - poly
    ln = np.linalg.norm(e, axis=1)
    ok = ln > 1e-12
    e, base = e[ok] / ln[ok, None], poly[ok]
    rel = poly[None, :, :] - base[:, None, :]  # (edges, vertices, 3)
    along = np.einsum("evk,ek->ev", rel, e)
    perp = np.linalg.norm(rel - along[..., None] * e[:, None, :], axis=2)
    return float(perp.max(axis=1).min())
