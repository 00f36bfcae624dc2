"""Depth images and organised clouds to world-frame points with pixel provenance.

Raw depth units are converted to metres exactly once, here (`depth_to_m`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .camera import Camera
from .errors import DataError
from .transforms import transform_points


@dataclass(frozen=True)
class Cloud:
    """Points of one frame in the world frame.

    points_world : (n, 3) float64, metres, world frame.
    pixel_index : (n,) int64, flat row-major pixel index (v * width + u) each point
        came from, or -1 for points of an unorganised cloud.
    colors : (n, 3) uint8 RGB or None.
    depth_m : (h, w) float64 depth image in metres (0 = no measurement) when the frame
        is organised, else None. It is what image-space filters and the free-space
        test use.
    camera : Camera (intrinsics and camera2world).
    """

    points_world: np.ndarray
    pixel_index: np.ndarray
    colors: np.ndarray | None
    depth_m: np.ndarray | None
    camera: Camera

    def subset(self, idx: np.ndarray) -> Cloud:
        """Cloud restricted to the points `idx` (indices into this cloud)."""
        idx = np.asarray(idx, dtype=np.int64)
        return Cloud(
            points_world=self.points_world[idx],
            pixel_index=self.pixel_index[idx],
            colors=None if self.colors is None else self.colors[idx],
            depth_m=self.depth_m,
            camera=self.camera,
        )


def depth_to_m(depth_raw: np.ndarray, camera: Camera) -> np.ndarray:
    """(h, w) raw uint16 depth to float64 metres; 0 and beyond depth_trunc_m become 0.

    Raises DataError when the image size does not match the intrinsics.
    """
    raw = np.asarray(depth_raw)
    if raw.shape != (camera.height, camera.width):
        raise DataError(
            f"depth image is {raw.shape[1]}x{raw.shape[0]} but the camera says "
            f"{camera.width}x{camera.height}"
        )
    z = raw.astype(np.float64)
    z *= 1.0 / camera.depth_scale
    if np.issubdtype(raw.dtype, np.floating):  # integer depth cannot hold NaN/inf
        z[~np.isfinite(z)] = 0.0
    z[z > camera.depth_trunc_m] = 0.0
    return z


def backproject(depth_m: np.ndarray, camera: Camera) -> tuple[np.ndarray, np.ndarray]:
    """Back-project valid pixels (depth > 0) of an (h, w) metric depth image.

    Returns (points_camera (n, 3) float64 metres in the optical frame, pixel_index (n,)
    int64 flat row-major). x = (u - cx) z / fx, y = (v - cy) z / fy.
    """
    flat = depth_m.reshape(-1)
    pix = np.flatnonzero(flat > 0)
    z = flat[pix]
    v, u = np.divmod(pix, camera.width)
    pts = np.stack(
        [(u - camera.cx) * z / camera.fx, (v - camera.cy) * z / camera.fy, z], 1
    )
    return pts, pix.astype(np.int64)


_RAYS_CACHE: dict[bytes, np.ndarray] = {}


def world_rays(camera: Camera) -> np.ndarray:
    """(h*w, 3) world-frame ray directions (optical-frame z = 1) per pixel, cached per
    camera: back-projection then costs one multiply-add per point, no per-frame
    rotation."""
    key = (
        np.array(
            [camera.width, camera.height, camera.fx, camera.fy, camera.cx, camera.cy],
            dtype=np.float64,
        ).tobytes()
        + camera.camera2world.tobytes()
    )
    rays = _RAYS_CACHE.get(key)
    if rays is None:
        r = camera.ray_directions().reshape(-1, 3)
        rays = r @ camera.camera2world[:3, :3].T
        rays.setflags(write=False)
        if len(_RAYS_CACHE) > 8:
            _RAYS_CACHE.clear()
        _RAYS_CACHE[key] = rays
    return rays


def cloud_from_depth(
    depth_raw: np.ndarray, camera: Camera, color: np.ndarray | None = None
) -> Cloud:
    """A Cloud from a raw uint16 depth image (+ optional (h, w, 3) colour)."""
    depth_m = depth_to_m(depth_raw, camera)
    if not np.any(depth_m > 0):
        raise DataError(
            "depth image holds no valid depth (all zero or beyond depth_trunc_m)"
        )
    if color is not None and color.shape[:2] != depth_m.shape:
        raise DataError(
            f"colour image is {color.shape[1]}x{color.shape[0]} but depth is "
            f"{depth_m.shape[1]}x{depth_m.shape[0]}"
        )
    flat = depth_m.reshape(-1)
    pix = np.flatnonzero(flat > 0).astype(np.int64)
    # np.take gathers rows ~3x faster than fancy indexing (measured); a copy, scaled
    # in place
    pts = np.take(world_rays(camera), pix, axis=0)
    pts *= flat[pix, None]
    pts += camera.camera2world[:3, 3]
    colors = None if color is None else np.take(color.reshape(-1, 3), pix, axis=0)
    return Cloud(pts, pix, colors, depth_m, camera)


def estimate_intrinsics(points_grid: np.ndarray) -> tuple[float, float, float, float]:
    """Recover (fx, fy, cx, cy) from an (h, w, 3) organised cloud in the optical frame.

    Least squares on u = fx x/z + cx and v = fy y/z + cy over the valid pixels. An
    organised cloud from a pinhole sensor fits exactly (up to float32 rounding).
    """
    h, w, _ = points_grid.shape
    p = points_grid.reshape(-1, 3)
    ok = np.isfinite(p).all(axis=1) & (p[:, 2] > 0)
    if np.count_nonzero(ok) < 10:
        raise DataError("organised cloud has too few valid points to recover intrinsics")
    v, u = np.divmod(np.flatnonzero(ok), w)
    xz, yz = p[ok, 0] / p[ok, 2], p[ok, 1] / p[ok, 2]
    fx, cx = np.linalg.lstsq(np.stack([xz, np.ones_like(xz)], 1), u, rcond=None)[0]
    fy, cy = np.linalg.lstsq(np.stack([yz, np.ones_like(yz)], 1), v, rcond=None)[0]
    return float(fx), float(fy), float(cx), float(cy)


def cloud_from_points(
    points_sensor: np.ndarray,
    grid: tuple[int, int] | None,
    camera: Camera,
    colors: np.ndarray | None = None,
) -> Cloud:
    """A Cloud from sensor-frame points (organised with NaN holes when `grid` is set).

    For an organised cloud the depth image is its z channel, so the image-space filters
    and the free-space test work as for a depth frame; `camera` must then match the
    grid size.
    """
    pts = np.asarray(points_sensor, dtype=np.float64)
    trunc = camera.depth_trunc_m
    if grid is None:
        ok = np.isfinite(pts).all(axis=1) & (np.linalg.norm(pts, axis=1) <= trunc)
        pix = -np.ones(int(np.count_nonzero(ok)), dtype=np.int64)
        depth_m = None
    else:
        h, w = grid
        if (h, w) != (camera.height, camera.width):
            raise DataError(
                f"organised cloud is {w}x{h} but the camera says "
                f"{camera.width}x{camera.height}"
            )
        ok = np.isfinite(pts).all(axis=1) & (pts[:, 2] > 0) & (pts[:, 2] <= trunc)
        pix = np.flatnonzero(ok).astype(np.int64)
        depth_m = np.where(ok, np.nan_to_num(pts[:, 2]), 0.0).reshape(h, w)
    if not np.any(ok):
        raise DataError("point cloud holds no valid points within depth_trunc_m")
    cols = None if colors is None else np.asarray(colors, dtype=np.uint8)[ok]
    return Cloud(
        transform_points(camera.camera2world, pts[ok]), pix, cols, depth_m, camera
    )
