"""Compiled front end of stage 1 (numba, `cache=True`): raw depth to metres, the
range clip and the flying-pixel test in one pass over the image.

It computes exactly what `ingest.depth_to_m`, `depth_masks.range_mask` and
`depth_masks.flying_pixel_mask` compute (same formulas, same float32/float64 rounding
steps, the same local-range pre-test), without the ~40 whole-array temporaries of the
numpy version, which took 8-14 ms per VGA frame on this machine (bench/live.py
profile) against ~1-2 ms here. `front_mask` is cross-checked pixel for pixel against
the numpy chain in tests/test_live_speed.py.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..constants import KINECT_V1_BASELINE_M, KINECT_V1_DISPARITY_SUBPIXEL


@njit(cache=True)
def _depth(raw, inv_scale, trunc, zlo, zhi):
    """z (metres, 0 = none), zr (float32, range-clipped) and zinf (zr, +inf where
    none: the input of the local minimum)."""
    h, w = raw.shape
    z = np.empty((h, w), np.float64)
    zr = np.zeros((h, w), np.float32)
    zinf = np.full((h, w), np.inf, np.float32)
    for v in range(h):
        for u in range(w):
            x = np.float64(raw[v, u]) * inv_scale
            if not np.isfinite(x) or x > trunc:
                x = 0.0
            z[v, u] = x
            if x >= zlo and x <= zhi:
                zr[v, u] = np.float32(x)
                zinf[v, u] = np.float32(x)
    return z, zr, zinf


@njit(cache=True)
def _flying(zr, zmax, zmin, radius, k_sigma, q_k, slope_k):
    """good: valid and not flagged, the tests of `depth_masks.flying_pixel_mask`."""
    h, w = zr.shape
    good = zr > 0
    f32 = np.float32
    ks32, q32, sl32 = f32(k_sigma), f32(q_k), f32(slope_k)
    c0, c1, c4 = f32(0.0012), f32(0.0019), f32(0.4)
    for v in range(h):
        for u in range(w):
            zc = zr[v, u]
            if zc <= 0:
                continue
            # the local range pre-test (max over the window, min over its valid
            # pixels, from cv2 as in the numpy version)
            mx = zmax[v, u]
            mn = zmin[v, u]
            dz = zc - c4
            t_min = ks32 * (c0 + c1 * dz * dz) + zc * (zc * q32 + sl32)
            if not (mx - mn > t_min):
                continue
            zd = np.float64(zc)
            sig = 0.0012 + 0.0019 * (zd - 0.4) ** 2 + 0.0
            base = k_sigma * sig + np.float64((zc * zc) * q32)
            slope = zc * sl32
            hit = False
            for r in range(1, radius + 1):
                t = base + np.float64(f32(r) * slope)
                for k in range(4):
                    dv = 0 if k == 0 else 1
                    du = 1 if k == 0 else (0 if k == 1 else (1 if k == 2 else -1))
                    va, ua = v + r * dv, u + r * du
                    vb, ub = v - r * dv, u - r * du
                    a = zr[va, ua] if 0 <= va < h and 0 <= ua < w else f32(0.0)
                    b = zr[vb, ub] if 0 <= vb < h and 0 <= ub < w else f32(0.0)
                    lo, hi = min(a, b), max(a, b)
                    if lo > 0 and np.float64(zc - lo) > t and np.float64(hi - zc) > t:
                        hit = True
            if not hit:
                t1 = base + np.float64(slope)
                n_valid = 0
                n_far = 0
                for dv in range(-1, 2):
                    for du in range(-1, 2):
                        if dv == 0 and du == 0:
                            continue
                        vv, uu = v + dv, u + du
                        if 0 <= vv < h and 0 <= uu < w:
                            a = zr[vv, uu]
                            if a > 0:
                                n_valid += 1
                                if np.float64(abs(zc - a)) > t1:
                                    n_far += 1
                hit = n_valid >= 3 and n_far == n_valid
            if hit:
                good[v, u] = False
    return good


@njit(cache=True)
def masked_depth(z, good):
    """(where(good, z, 0) as float64, the same as float32) in one pass."""
    h, w = z.shape
    zs = np.zeros((h, w), np.float64)
    zs32 = np.zeros((h, w), np.float32)
    for v in range(h):
        for u in range(w):
            if good[v, u]:
                zs[v, u] = z[v, u]
                zs32[v, u] = np.float32(z[v, u])
    return zs, zs32


@njit(cache=True)
def above_plane_pixels(flat, nr, off, clear):
    """Flat indices of the pixels with depth whose point c + z r lies more than `clear`
    above the plane: z (n.r) + (n.c + d) > clear, evaluated as the numpy expression
    `flat * nr + off` is (same rounding)."""
    n = 0
    for i in range(flat.shape[0]):
        z = flat[i]
        if z > 0 and z * nr[i] + off > clear:
            n += 1
    out = np.empty(n, np.int64)
    k = 0
    for i in range(flat.shape[0]):
        z = flat[i]
        if z > 0 and z * nr[i] + off > clear:
            out[k] = i
            k += 1
    return out


@njit(cache=True)
def coherent_changes(z, above, z_ref, above_ref, k_sigma, q_k, enough):
    """How many pixels changed together with their whole 3x3 neighbourhood between a
    reference frame and this one (stopping once `enough` are found). A pixel changed
    when it is above the support in one frame only, or above in both with depths
    apart by more than k_sigma * sqrt(2) * sigma_z(z) + q(z) (two noisy samples of one
    surface, `noise.axial_sigma_m` at normal incidence, q the disparity step)."""
    h, w = z.shape
    ch = np.zeros((h, w), np.uint8)
    any_ch = False
    for v in range(h):
        for u in range(w):
            a, b = above[v, u], above_ref[v, u]
            if a != b:
                ch[v, u] = 1
                any_ch = True
            elif a:
                zz = z[v, u]
                dz = zz - 0.4
                tol = k_sigma * 1.4142135623730951 * (0.0012 + 0.0019 * dz * dz)
                tol += zz * zz * q_k
                if abs(zz - z_ref[v, u]) > tol:
                    ch[v, u] = 1
                    any_ch = True
    if not any_ch:
        return 0
    n = 0
    for v in range(1, h - 1):
        for u in range(1, w - 1):
            if ch[v, u] == 0:
                continue
            full = True
            for dv in range(-1, 2):
                for du in range(-1, 2):
                    if ch[v + dv, u + du] == 0:
                        full = False
            if full:
                n += 1
                if n >= enough:
                    return n
    return n


def front_mask(raw: np.ndarray, camera, fcfg) -> tuple[np.ndarray, np.ndarray]:
    """(z (h, w) float64 metres as `depth_to_m`, good (h, w) bool: in range and not a
    flying pixel) for a raw depth image of the camera's size (checked by the caller).
    `flying_dilate_px` > 0 is not handled here (the caller uses the numpy chain)."""
    import cv2

    r = np.ascontiguousarray(raw)
    if r.dtype != np.uint16:
        r = r.astype(np.float64)
    z, zr, zinf = _depth(r, 1.0 / camera.depth_scale, float(camera.depth_trunc_m),
                         float(fcfg.min_depth_m), float(fcfg.max_depth_m))  # fmt: skip
    if not fcfg.flying_pixels:
        return z, zr > 0
    rad = max(int(fcfg.flying_radius_px), 1)
    k = np.ones((2 * rad + 1, 2 * rad + 1), np.uint8)
    slope_k = float(np.tan(np.deg2rad(fcfg.flying_max_slope_deg)) / camera.fx)
    q_k = 1.0 / (KINECT_V1_DISPARITY_SUBPIXEL * KINECT_V1_BASELINE_M * camera.fx)
    good = _flying(zr, cv2.dilate(zr, k), cv2.erode(zinf, k),
                   int(fcfg.flying_radius_px), float(fcfg.flying_k_sigma), q_k,
                   slope_k)  # fmt: skip
    return z, good
