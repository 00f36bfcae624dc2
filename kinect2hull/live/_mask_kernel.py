"""Compiled self-filter kernel (numba, `cache=True`).

The numpy ray caster (`render.cast_capsules`) evaluates ~40 array operations on every
pixel of every capsule's image window; with the arm close to the camera the windows
hold ~70k pixels per frame and the filter took 30-60 ms (measured, bench/live.py).
This kernel does the same intersection per pixel with early exits (no depth, outside
the capsule's window, missed by the padded capsule) in 1-3 ms. It is cross-checked
against the numpy caster in tests/test_selffilter.py.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, inline="always")
def _interval(x, y, ax, ay, az, bx, by, bz, r):
    """(entry, exit) depth of the ray t (x, y, 1) through the capsule a-b of radius r;
    entry > exit when missed."""
    dd = x * x + y * y + 1.0
    r2 = r * r
    t_in = np.inf
    t_out = -np.inf
    # ball at a
    da = x * ax + y * ay + az
    aa = ax * ax + ay * ay + az * az
    disc = da * da - dd * (aa - r2)
    if disc >= 0.0:
        s = np.sqrt(disc)
        t_in = min(t_in, (da - s) / dd)
        t_out = max(t_out, (da + s) / dd)
    # ball at b
    db = x * bx + y * by + bz
    bb = bx * bx + by * by + bz * bz
    disc = db * db - dd * (bb - r2)
    if disc >= 0.0:
        s = np.sqrt(disc)
        t_in = min(t_in, (db - s) / dd)
        t_out = max(t_out, (db + s) / dd)
    # finite cylinder
    ux, uy, uz = bx - ax, by - ay, bz - az
    length = np.sqrt(ux * ux + uy * uy + uz * uz)
    if length > 0.0:
        ux /= length
        uy /= length
        uz /= length
        du = x * ux + y * uy + uz
        au = ax * ux + ay * uy + az * uz
        qa = dd - du * du
        qb = da - du * au
        qc = aa - au * au - r2
        disc = qb * qb - qa * qc
        if disc >= 0.0 and qa > 1e-12:
            s = np.sqrt(disc)
            c_in = (qb - s) / qa
            c_out = (qb + s) / qa
            if abs(du) > 1e-12:
                s0 = au / du
                s1 = (au + length) / du
                c_in = max(c_in, min(s0, s1))
                c_out = min(c_out, max(s0, s1))
            elif not (0.0 <= -au <= length):
                c_in, c_out = 1.0, 0.0
            if c_in <= c_out:
                t_in = min(t_in, c_in)
                t_out = max(t_out, c_out)
    return t_in, t_out


@njit(cache=True)
def robot_mask_kernel(z, fx, fy, cx, cy, segs, r_pad, r_core, windows, shadow, out):
    """Set out[v, u] for pixels of depth z (h, w) float on or behind the robot.

    segs (k, 2, 3) capsule ends in the camera frame (already scaled); r_pad, r_core
    (k,) padded and unpadded radii; windows (k, 4) int64 v0, v1, u0, u1 (v1 <= v0:
    capsule not visible); shadow: also flag pixels behind the unpadded capsule.
    """
    for k in range(segs.shape[0]):
        v0, v1, u0, u1 = windows[k, 0], windows[k, 1], windows[k, 2], windows[k, 3]
        ax, ay, az = segs[k, 0, 0], segs[k, 0, 1], segs[k, 0, 2]
        bx, by, bz = segs[k, 1, 0], segs[k, 1, 1], segs[k, 1, 2]
        for v in range(v0, v1):
            y = (v - cy) / fy
            for u in range(u0, u1):
                zz = z[v, u]
                if zz <= 0.0 or out[v, u]:
                    continue
                x = (u - cx) / fx
                t_in, t_out = _interval(x, y, ax, ay, az, bx, by, bz, r_pad[k])
                if t_in > t_out or zz < t_in:
                    continue
                if zz <= t_out:
                    out[v, u] = True
                elif shadow:
                    c_in, c_out = _interval(x, y, ax, ay, az, bx, by, bz, r_core[k])
                    if c_in <= c_out:
                        out[v, u] = True
