"""Image-space masks on a depth image: the measuring range and flying pixels.

Both take the (h, w) depth in metres (0 where there is no measurement) and return an
(h, w) bool mask, so the organised filter path can drop pixels before any point is
looked at. `live._front_kernel` compiles the same tests for the live loop.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .constants import KINECT_V1_BASELINE_M, KINECT_V1_DISPARITY_SUBPIXEL
from .noise import axial_sigma_m

if TYPE_CHECKING:
    from .config import FilterConfig


def range_mask(depth_m: np.ndarray, min_m: float, max_m: float) -> np.ndarray:
    """(h, w) bool: pixels with a measurement inside [min_m, max_m]."""
    return (depth_m >= min_m) & (depth_m <= max_m)


def flying_pixel_mask(
    depth_m: np.ndarray,
    fx_px: float,
    k_sigma: float = 3.0,
    radius_px: int = 2,
    max_slope_deg: float = 80.0,
    dilate_px: int = 0,
) -> np.ndarray:
    """(h, w) bool: pixels that are flying (mixed) pixels or isolated speckle.

    A mixed pixel at a depth edge lies *between* the foreground and the background. A
    pixel is flagged when, along one of the 4 image directions at offset r <= radius_px,
    both opposite neighbours are valid and it is farther than T from the nearer one and
    nearer than the farther one by more than T, with

        T = k_sigma * sigma_z(z) + q(z) + r * (z / fx) * tan(max_slope)

    sigma_z is the Kinect axial noise (Nguyen 2012), q(z) the disparity step, and the
    last term lets a real surface tilted up to `max_slope_deg` from facing the camera
    pass. True edge pixels are kept (they sit at one side of the jump, not between), so
    the object silhouette is not eroded; `dilate_px` can grow the mask anyway. A pixel
    whose depth differs from every valid 8-neighbour by more than T (r = 1) is speckle.

    Only pixels whose local depth range exceeds the smallest threshold can be flagged,
    so the tests run on those candidates alone (a few percent of a typical frame).
    """
    import cv2

    z = np.ascontiguousarray(depth_m, dtype=np.float32)
    h, w = z.shape
    R = max(int(radius_px), 1)
    valid = z > 0
    k = np.ones((2 * R + 1, 2 * R + 1), np.uint8)
    zmax = cv2.dilate(z, k)
    zmin = cv2.erode(np.where(valid, z, np.float32(np.inf)), k)
    slope_k = float(np.tan(np.deg2rad(max_slope_deg)) / fx_px)
    q_k = 1.0 / (KINECT_V1_DISPARITY_SUBPIXEL * KINECT_V1_BASELINE_M * fx_px)
    # the smallest threshold (r = 1) in float32, sigma_z at normal incidence as in the
    # exact test: pixels whose local depth range stays below it cannot be flagged
    f32 = np.float32
    dz = z - f32(0.4)
    t_min = f32(k_sigma) * (f32(0.0012) + f32(0.0019) * dz * dz) + z * (
        z * f32(q_k) + f32(slope_k)
    )
    cand = np.flatnonzero((valid & (zmax - zmin > t_min)).reshape(-1))
    flagged = np.zeros(h * w, dtype=bool)
    if len(cand) == 0:
        return flagged.reshape(h, w)
    zp = np.zeros((h + 2 * R, w + 2 * R), dtype=np.float32)
    zp[R : R + h, R : R + w] = z
    zpf = zp.reshape(-1)
    v, u = np.divmod(cand, w)
    centre = (v + R) * (w + 2 * R) + (u + R)
    zc = zpf[centre]
    base = k_sigma * axial_sigma_m(zc) + zc * zc * q_k
    slope = zc * slope_k
    hit = np.zeros(len(cand), dtype=bool)
    stride = w + 2 * R
    for r in range(1, int(radius_px) + 1):
        t = base + r * slope
        for dv, du in ((0, 1), (1, 0), (1, 1), (1, -1)):
            off = r * (dv * stride + du)
            a, b = zpf[centre + off], zpf[centre - off]
            lo, hi = np.minimum(a, b), np.maximum(a, b)
            hit |= (lo > 0) & (zc - lo > t) & (hi - zc > t)
    t1 = base + slope
    n_valid = np.zeros(len(cand), dtype=np.int8)
    n_far = np.zeros(len(cand), dtype=np.int8)
    for dv in (-1, 0, 1):
        for du in (-1, 0, 1):
            if dv or du:
                a = zpf[centre + dv * stride + du]
                ok = a > 0
                n_valid += ok
                n_far += ok & (np.abs(zc - a) > t1)
    hit |= (n_valid >= 3) & (n_far == n_valid)
    flagged[cand[hit]] = True
    flagged = flagged.reshape(h, w)
    if dilate_px > 0:
        kernel = np.ones((2 * dilate_px + 1, 2 * dilate_px + 1), np.uint8)
        flagged = cv2.dilate(flagged.astype(np.uint8), kernel).astype(bool) & valid
    return flagged


def configured_flying_mask(
    depth_m: np.ndarray, good: np.ndarray, fx_px: float, cfg: FilterConfig
) -> np.ndarray:
    """`flying_pixel_mask` of the depth where `good` (0 elsewhere), with the
    flying-pixel fields of `cfg`: the one mapping the frame filter and the live
    loop share."""
    return flying_pixel_mask(
        np.where(good, depth_m, 0.0),
        fx_px,
        k_sigma=cfg.flying_k_sigma,
        radius_px=cfg.flying_radius_px,
        max_slope_deg=cfg.flying_max_slope_deg,
        dilate_px=cfg.flying_dilate_px,
    )
