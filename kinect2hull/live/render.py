"""Ray casting of link capsules into a pinhole camera, vectorised per capsule.

Each capsule (segment p0-p1, radius r) is cast only on the pixels of its image
bounding box: for the ray x = t d through a pixel (camera frame, d = ((u - cx)/fx,
(v - cy)/fy, 1), so t is the depth z), the capsule is the union of two balls and a
finite cylinder, each convex, so its intersection with the ray is the interval
[min of the parts' entries, max of the parts' exits]. Used by the robot self-filter
(padded capsules) and by the synthetic live camera (the arm when no link meshes are
available).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..camera import Camera

_BEHIND_M = 1e-3  # capsule parts nearer than this to the camera plane: cast on all pixels


@dataclass(frozen=True)
class CapsuleHits:
    """Per-capsule ray intervals on image windows.

    index : list of int, the capsule each window belongs to (capsules that cannot be
        seen get no window).
    windows : list of (v0, v1, u0, u1) pixel windows (rows v0:v1, columns u0:u1).
    entry, exit : list of (v1-v0, u1-u0) float32 depth of entry/exit in metres along
        the optical axis; inf (entry) / -inf (exit) where the ray misses.
    """

    index: list[int]
    windows: list[tuple[int, int, int, int]]
    entry: list[np.ndarray]
    exit: list[np.ndarray]


def _window(
    camera: Camera, a: np.ndarray, b: np.ndarray, r: float
) -> tuple[int, int, int, int] | None:
    """Pixel window holding the projection of the capsule a-b (camera frame), or None
    when it is wholly behind the camera or outside the image."""
    h, w = camera.height, camera.width
    if max(a[2], b[2]) + r <= _BEHIND_M:
        return None
    if min(a[2], b[2]) - r <= _BEHIND_M:
        return 0, h, 0, w
    us, vs = [], []
    for p in (a, b):
        z = p[2] - r  # the nearest depth of the ball: the widest projected radius
        for sx in (-1.0, 1.0):
            for sy in (-1.0, 1.0):
                q = p + np.array([sx * r, sy * r, 0.0])
                us.append(camera.fx * q[0] / z + camera.cx)
                vs.append(camera.fy * q[1] / z + camera.cy)
                us.append(camera.fx * q[0] / p[2] + camera.cx)
                vs.append(camera.fy * q[1] / p[2] + camera.cy)
    u0 = max(int(np.floor(min(us))) - 1, 0)
    u1 = min(int(np.ceil(max(us))) + 2, w)
    v0 = max(int(np.floor(min(vs))) - 1, 0)
    v1 = min(int(np.ceil(max(vs))) + 2, h)
    if u0 >= u1 or v0 >= v1:
        return None
    return v0, v1, u0, u1


def windows_of(camera: Camera, segs: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """(k, 4) int64 pixel windows v0, v1, u0, u1 of k capsules (camera frame), all
    at once (same bounds as `_window`); v1 <= v0 for a capsule that cannot be seen."""
    segs = np.asarray(segs, dtype=np.float64).reshape(-1, 2, 3)
    r = np.asarray(radii, dtype=np.float64).reshape(-1, 1)
    h, w = camera.height, camera.width
    zs = segs[:, :, 2]
    zmin = zs.min(axis=1, keepdims=True) - r
    zmax = zs.max(axis=1, keepdims=True) + r
    near = np.maximum(zs - r, _BEHIND_M)  # (k, 2) nearest depth of each end ball
    xs, ys = segs[:, :, 0], segs[:, :, 1]
    cand_u, cand_v = [], []
    for zz in (near, np.maximum(zs, _BEHIND_M)):
        for s in (-1.0, 1.0):
            cand_u.append(camera.fx * (xs + s * r) / zz + camera.cx)
            cand_v.append(camera.fy * (ys + s * r) / zz + camera.cy)
    cu, cv = np.concatenate(cand_u, axis=1), np.concatenate(cand_v, axis=1)
    u0 = np.clip(np.floor(cu.min(axis=1)) - 1, 0, w)
    u1 = np.clip(np.ceil(cu.max(axis=1)) + 2, 0, w)
    v0 = np.clip(np.floor(cv.min(axis=1)) - 1, 0, h)
    v1 = np.clip(np.ceil(cv.max(axis=1)) + 2, 0, h)
    win = np.stack([v0, v1, u0, u1], axis=1).astype(np.int64)
    full = (zmin[:, 0] <= _BEHIND_M) & (zmax[:, 0] > _BEHIND_M)
    win[full] = (0, h, 0, w)
    win[zmax[:, 0] <= _BEHIND_M] = (0, 0, 0, 0)
    return win


def _ball(dd, da, aa, r2):
    """Entry/exit t of rays t d through the ball |x - a| <= r (dd = d.d, da = d.a)."""
    disc = da * da - dd * (aa - r2)
    ok = disc >= 0
    s = np.sqrt(np.where(ok, disc, 0.0))
    return (
        np.where(ok, (da - s) / dd, np.inf),
        np.where(ok, (da + s) / dd, -np.inf),
    )


def cast_capsules(camera: Camera, segments_camera: np.ndarray, radii: np.ndarray):
    """Cast every pixel ray of `camera` against capsules given in its optical frame.

    segments_camera : (k, 2, 3) float64 segment ends, metres, camera frame.
    radii : (k,) float64 radii, metres.
    Returns CapsuleHits (one window per capsule that can be seen; others skipped).
    """
    segs = np.asarray(segments_camera, dtype=np.float64).reshape(-1, 2, 3)
    rad = np.asarray(radii, dtype=np.float64).reshape(-1)
    if len(rad) != len(segs):
        raise ValueError(f"radii: expected {len(segs)} values, got {len(rad)}")
    index, windows, entries, exits = [], [], [], []
    for k, ((a, b), r) in enumerate(zip(segs, rad, strict=True)):
        win = _window(camera, a, b, float(r))
        if win is None:
            continue
        v0, v1, u0, u1 = win
        x = ((np.arange(u0, u1, dtype=np.float64) - camera.cx) / camera.fx)[None, :]
        y = ((np.arange(v0, v1, dtype=np.float64) - camera.cy) / camera.fy)[:, None]
        dd = x * x + y * y + 1.0
        r2 = float(r) * float(r)
        t_in, t_out = _ball(dd, x * a[0] + y * a[1] + a[2], float(a @ a), r2)
        ba = b - a
        length = float(np.linalg.norm(ba))
        if length > 0:
            tb_in, tb_out = _ball(dd, x * b[0] + y * b[1] + b[2], float(b @ b), r2)
            t_in, t_out = np.minimum(t_in, tb_in), np.maximum(t_out, tb_out)
            u = ba / length
            du = x * u[0] + y * u[1] + u[2]
            au = float(a @ u)
            da = x * a[0] + y * a[1] + a[2]
            # |t d - a|^2 - ((t d - a).u)^2 = r^2  (infinite cylinder)
            qa = dd - du * du
            qb = da - du * au
            qc = float(a @ a) - au * au - r2
            disc = qb * qb - qa * qc
            ok = (disc >= 0) & (qa > 1e-12)
            s = np.sqrt(np.where(ok, disc, 0.0))
            qa_safe = np.where(ok, qa, 1.0)
            c_in, c_out = (qb - s) / qa_safe, (qb + s) / qa_safe
            # slab 0 <= (t d - a).u <= length
            du_safe = np.where(np.abs(du) > 1e-12, du, 1e-12)
            s0, s1 = au / du_safe, (au + length) / du_safe
            lo, hi = np.minimum(s0, s1), np.maximum(s0, s1)
            c_in, c_out = np.maximum(c_in, lo), np.minimum(c_out, hi)
            ok &= c_in <= c_out
            t_in = np.where(ok, np.minimum(t_in, c_in), t_in)
            t_out = np.where(ok, np.maximum(t_out, c_out), t_out)
        entries.append(t_in.astype(np.float32))
        exits.append(t_out.astype(np.float32))
        windows.append(win)
        index.append(k)
    return CapsuleHits(index, windows, entries, exits)


def capsule_depth(
    camera: Camera, segments_camera: np.ndarray, radii: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(depth (h, w) float64 metres, 0 where no capsule is hit; capsule index (h, w)
    int64, -1 where none) of the nearest capsule surface seen by each pixel."""
    h, w = camera.height, camera.width
    depth = np.full((h, w), np.inf)
    index = -np.ones((h, w), dtype=np.int64)
    hits = cast_capsules(camera, segments_camera, radii)
    for k, (v0, v1, u0, u1), t in zip(hits.index, hits.windows, hits.entry, strict=True):
        win = depth[v0:v1, u0:u1]
        nearer = (t > 0) & (t < win)
        win[nearer] = t[nearer]
        index[v0:v1, u0:u1][nearer] = k
    depth[~np.isfinite(depth)] = 0.0
    return depth, index
