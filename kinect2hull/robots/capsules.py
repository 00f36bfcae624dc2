"""Link collision volumes: fitting enclosing capsules to mesh vertices, points along them.

Used offline by `tools/measure_link_radii.py` (the numbers it prints are stored as
data in the robot modules) and at import by the robot modules to place the seed's
collision points (§3.2.3) along the capsule axes.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize
from scipy.spatial import ConvexHull, QhullError

from .dh import Capsule, CollisionPoint


def _enclosing_circle_centre(xy: np.ndarray) -> np.ndarray:
    """Centre of (close to) the smallest circle holding all (k, 2) points.

    The max-distance function is convex; Nelder-Mead from the bounding-box centre
    converges to its minimum within a few micrometres, which is all a link radius
    needs.
    """
    start = 0.5 * (xy.min(axis=0) + xy.max(axis=0))

    def worst(c: np.ndarray) -> float:
        return float(np.max(np.sum((xy - c) ** 2, axis=1)))

    res = minimize(
        worst, start, method="Nelder-Mead", options={"xatol": 1e-7, "fatol": 1e-12}
    )
    return res.x if worst(res.x) < worst(start) else start


def _capsule_along(
    pts: np.ndarray, u: np.ndarray
) -> tuple[float, np.ndarray, np.ndarray, float]:
    """(volume, p0, p1, r) of the smallest enclosing capsule with axis direction u."""
    u = u / np.linalg.norm(u)
    e1 = np.cross(u, [1.0, 0.0, 0.0] if abs(u[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(u, e1)
    t = pts @ u
    xy = np.stack((pts @ e1, pts @ e2), axis=1)
    c = _enclosing_circle_centre(xy)
    rho2 = np.sum((xy - c) ** 2, axis=1)
    r = float(np.sqrt(rho2.max()))
    slack = np.sqrt(np.maximum(r * r - rho2, 0.0))
    t0 = float(np.min(t + slack))
    t1 = float(np.max(t - slack))
    if t0 > t1:  # a ball holds everything: collapse to the middle
        t0 = t1 = 0.5 * (t0 + t1)
    volume = np.pi * r * r * (t1 - t0) + 4.0 / 3.0 * np.pi * r**3
    origin = c[0] * e1 + c[1] * e2
    return volume, origin + t0 * u, origin + t1 * u, r


def fit_capsule(
    points: np.ndarray, directions: np.ndarray | None = None, refine: bool = False
) -> tuple[np.ndarray, np.ndarray, float]:
    """A small-volume capsule enclosing all points.

    points : (k, 3) float64 mesh vertices, metres, in the frame the capsule is wanted.
    directions : (c, 3) candidate axis directions; default the three principal axes
        of the points and the three frame axes.
    Returns (p0 (3,), p1 (3,), radius_m). For an axis direction the axis line goes
    through the centre of the smallest circle enclosing the projected points, the
    radius is the largest distance from that line, and the ends are pulled in as far
    as the hemispherical caps still hold every point (p0 == p1 for a ball); the
    candidate of least volume wins. With `refine`, its direction is then improved by a
    local search on the volume (for pieces not aligned with any candidate; volume may
    then trade a larger radius for a shorter capsule, so links are measured without).
    All points are within radius_m (+1e-12) of segment p0–p1.
    """
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3 or pts.shape[0] < 2:
        raise ValueError(f"points: expected (k >= 2, 3), got {pts.shape}")
    if directions is None:  # principal axes of all points (hull vertices skew them)
        centred = pts - pts.mean(axis=0)
        _, _, vt = np.linalg.svd(centred, full_matrices=False)
        directions = np.vstack((vt, np.eye(3)))
    try:  # a capsule is convex: enclosing the hull vertices encloses everything
        pts = pts[ConvexHull(pts).vertices]
    except QhullError:
        pass
    fits = [_capsule_along(pts, np.asarray(u, dtype=np.float64)) for u in directions]
    best = min(fits, key=lambda f: f[0])
    u0 = best[2] - best[1]
    if refine and np.linalg.norm(u0) > 0:
        u0 = u0 / np.linalg.norm(u0)
        e1 = np.cross(u0, [1.0, 0.0, 0.0] if abs(u0[0]) < 0.9 else [0.0, 1.0, 0.0])
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(u0, e1)

        def volume(x: np.ndarray) -> float:
            return _capsule_along(pts, u0 + x[0] * e1 + x[1] * e2)[0]

        res = minimize(volume, np.zeros(2), method="Nelder-Mead", options={"xatol": 1e-5})
        refined = _capsule_along(pts, u0 + res.x[0] * e1 + res.x[1] * e2)
        if refined[0] < best[0]:
            best = refined
    _, p0, p1, r = best
    return p0, p1, r


def distance_to_segments(
    points: np.ndarray, p0: np.ndarray, p1: np.ndarray
) -> np.ndarray:
    """(k, s) distances of (k, 3) points to each of s segments p0 (s, 3) – p1 (s, 3)."""
    pts = np.asarray(points, dtype=np.float64)[:, None, :]
    a = np.asarray(p0, dtype=np.float64)[None]
    ab = np.asarray(p1, dtype=np.float64)[None] - a
    denom = np.sum(ab * ab, axis=-1)
    t = np.where(
        denom > 0, np.sum((pts - a) * ab, axis=-1) / np.where(denom > 0, denom, 1), 0
    )
    t = np.clip(t, 0.0, 1.0)
    return np.linalg.norm(pts - (a + t[..., None] * ab), axis=-1)


def points_along_capsules(
    capsules: tuple[Capsule, ...], skip_links: tuple[int, ...] = (0,)
) -> tuple[CollisionPoint, ...]:
    """The seed's collision points (§3.2.3), placed along each capsule's axis.

    Each capsule of length L and radius r gets `ceil(L / 2r) + 1` evenly spaced points
    from p0 to p1 (spacing <= one link diameter, so the spheres of radius 2r around
    the points cover the capsule); each point's minimum allowed distance is its link's
    diameter 2r, as in the seed. Capsules on `skip_links` (default the fixed base,
    whose points never move) get no points.
    """
    out = []
    for cap in capsules:
        if cap.link in skip_links:
            continue
        p0, p1 = np.asarray(cap.p0_m), np.asarray(cap.p1_m)
        length = float(np.linalg.norm(p1 - p0))
        count = (
            int(np.ceil(length / (2.0 * cap.radius_m) - 1e-9)) + 1 if length > 0 else 1
        )
        for k, s in enumerate(np.linspace(0.0, 1.0, count) if count > 1 else [0.5]):
            p = p0 + s * (p1 - p0)
            out.append(
                CollisionPoint(
                    name=f"{cap.name}.{k}",
                    link=cap.link,
                    p_m=(float(p[0]), float(p[1]), float(p[2])),
                    min_distance_m=2.0 * cap.radius_m,
                )
            )
    return tuple(out)
