"""Stage-1 helpers of the live pipeline: the object filter's config without the steps
stage 1 ran itself, the object candidates cropped to their image window, the per-pixel
plane ray products (cached)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..config import FilterConfig

CROP_MAX_SHARE = 0.8  # the object filter runs on the objects' window below this share


_NR_CACHE: dict[bytes, np.ndarray] = {}


def plane_rays(cam, rays: np.ndarray, plane: np.ndarray) -> np.ndarray:
    """(h*w,) n.r per pixel ray for the plane normal n, cached while the plane and the
    camera stay (the tracked plane changes only when re-fitted)."""
    key = plane.tobytes() + cam.camera2world.tobytes() + bytes(str(rays.shape), "ascii")
    nr = _NR_CACHE.get(key)
    if nr is None:
        nr = rays @ plane[:3]
        if len(_NR_CACHE) > 4:
            _NR_CACHE.clear()
        _NR_CACHE[key] = nr
    return nr


_FC_CACHE: dict[int, tuple] = {}


def object_filter_config(fcfg: FilterConfig) -> FilterConfig:
    """The batch filter chain without the steps stage 1 already ran (flying pixels,
    support plane), built once per config (building one validates every field)."""
    hit = _FC_CACHE.get(id(fcfg))
    if hit is None or hit[0] is not fcfg:
        if len(_FC_CACHE) > 4:
            _FC_CACHE.clear()
        hit = (fcfg, replace(fcfg, flying_pixels=False, support_plane=False))
        _FC_CACHE[id(fcfg)] = hit
    return hit[1]


def cropped_cloud(pts, pix, flat, cam, fc: FilterConfig):
    """The object candidates as an organised Cloud on the image window around them
    (a camera with the principal point shifted), or None when the window is most of
    the image. The window's origin is on the filter's decimation grid and it has a
    margin of the neighbourhood windows, so the grid nodes, their neighbourhoods and
    hence the filter's result are those of the full image (tests/test_live_speed.py);
    the filter just does not walk the empty rest of the image. Pixel indices in the
    returned cloud are the window's; the caller indexes `pts`/`pix` by position."""
    from ..camera import Camera
    from ..ingest import Cloud

    h, w = cam.height, cam.width
    s = max(int(fc.grid_stride), 1)
    pad = s * (int(fc.window_px) + 2)
    v, u = np.divmod(pix, w)
    v0 = max((int(v.min()) - pad) // s * s, 0)
    u0 = max((int(u.min()) - pad) // s * s, 0)
    v1 = min(int(v.max()) + pad + 1, h)
    u1 = min(int(u.max()) + pad + 1, w)
    hh, ww = v1 - v0, u1 - u0
    if hh * ww > CROP_MAX_SHARE * h * w:
        return None
    sub = Camera(ww, hh, cam.fx, cam.fy, cam.cx - u0, cam.cy - v0, cam.depth_scale,
                 cam.depth_trunc_m, cam.camera2world)  # fmt: skip
    lpix = (v - v0) * ww + (u - u0)
    zo = np.zeros(hh * ww)
    zo[lpix] = flat[pix]
    return Cloud(pts, lpix.astype(np.int64), None, zo.reshape(hh, ww), sub)
