"""Line-of-sight primitives of wcseg: sensor noise, nearest-surface lookup, free-space
image, the segment test and the visibility matrix between samples (REFERENCE §3).

A segment point x at depth z (camera frame) is *outside* the shape when
(a) the camera saw through it: the measured depth at its pixel (min-filtered over
    `free_space_erode_px`) exceeds z by more than free_space_tol_m +
    free_space_tol_sigma * sigma_z(z) (that ray hit nothing at x: free space), or
(b) it lies beyond its nearest surface point p along p's outward normal:
    (x - p) . n_p > normal_tol_m + normal_tol_sigma * sigma_z(z);
a segment is visible when none of its `n_segment_samples` interior points is outside.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import cv2
import numpy as np
from scipy.ndimage import distance_transform_edt

from .camera import Camera

if TYPE_CHECKING:
    from .wcseg import LosParams


def kinect_sigma_z_m(z_m: np.ndarray) -> np.ndarray:
    """Kinect v1 axial noise at normal incidence (Nguyen, Izadi, Lovell 2012), metres."""
    return 0.0012 + 0.0019 * (np.asarray(z_m) - 0.4) ** 2


class NearestLookup:
    """Approximate nearest surface point by a voxel table.

    Each surface point marks its voxel; a Euclidean distance transform with indices
    (scipy.ndimage) gives every voxel its nearest marked voxel, hence a surface point
    within about one voxel of the true nearest one. O(cells), a few milliseconds.
    """

    def __init__(self, surface: np.ndarray, voxel_m: float, max_cells: int, pad_m: float):
        lo = surface.min(axis=0) - pad_m
        hi = surface.max(axis=0) + pad_m
        ext = hi - lo
        vox = max(voxel_m, float(np.cbrt(np.prod(ext) / max_cells)))
        shape = np.maximum(np.ceil(ext / vox).astype(np.int64), 1)
        while np.prod(shape) > max_cells:  # rounding up can overshoot the cap
            vox *= 1.05
            shape = np.maximum(np.ceil(ext / vox).astype(np.int64), 1)
        self.lo, self.vox, self.shape = lo, vox, shape
        ijk = self._ijk(surface)
        owner = -np.ones(tuple(shape), dtype=np.int64)
        owner[ijk[:, 0], ijk[:, 1], ijk[:, 2]] = np.arange(len(surface))
        ind = distance_transform_edt(
            owner < 0, return_distances=False, return_indices=True
        )
        self.table = owner[ind[0], ind[1], ind[2]]
        self.flat_table = self.table.reshape(-1)

    def _ijk(self, x: np.ndarray) -> np.ndarray:
        ijk = np.floor((x - self.lo) / self.vox).astype(np.int64)
        return np.clip(ijk, 0, self.shape - 1)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        ijk = self._ijk(x)
        # one flat gather (row-major strides) instead of a three-array fancy index
        flat = ijk @ np.array([self.shape[1] * self.shape[2], self.shape[2], 1])
        return self.flat_table[flat]


def free_space_image(depth_m: np.ndarray, erode_px: int) -> np.ndarray:
    """(h, w) float32 depth after a min filter over (2r+1)^2 pixels; 0 = unknown.

    A segment point is free only if every pixel around its projection saw beyond it,
    so silhouette rounding and single missing pixels never open a false line of sight.
    """
    d = np.nan_to_num(np.asarray(depth_m, dtype=np.float32), nan=0.0, posinf=0.0)
    d[d < 0] = 0.0
    if erode_px <= 0:
        return d
    k = np.ones((2 * erode_px + 1, 2 * erode_px + 1), np.uint8)
    return cv2.erode(d, k, borderType=cv2.BORDER_CONSTANT, borderValue=0.0)


def segments_visible(
    a: np.ndarray,
    b: np.ndarray,
    lookup: NearestLookup,
    surface: np.ndarray,
    surface_normals: np.ndarray,
    camera: Camera,
    free_depth: np.ndarray | None,
    p: LosParams,
) -> np.ndarray:
    """(k,) bool: whether each segment a[i]-b[i] ((k, 3) each) stays inside the shape,
    i.e. none of its `n_segment_samples` interior points is outside (module docstring,
    step 3). Everything is in the camera (optical) frame."""
    t = np.arange(1, p.n_segment_samples + 1, dtype=np.float64) / (
        p.n_segment_samples + 1
    )
    x = (a[:, None, :] + t[None, :, None] * (b - a)[:, None, :]).reshape(-1, 3)
    z = x[:, 2]
    sig = kinect_sigma_z_m(z)
    outside = np.zeros(len(x), dtype=bool)
    if free_depth is not None:
        h, w = free_depth.shape
        zs = np.where(z > 1e-6, z, 1e-6)
        ui = np.rint(camera.fx * x[:, 0] / zs + camera.cx).astype(np.int64)
        vi = np.rint(camera.fy * x[:, 1] / zs + camera.cy).astype(np.int64)
        ok = (z > 1e-6) & (ui >= 0) & (ui < w) & (vi >= 0) & (vi < h)
        # gather at clipped pixels (one flat take), then keep the in-image ones
        flat = np.clip(vi, 0, h - 1) * w + np.clip(ui, 0, w - 1)
        dm = free_depth.reshape(-1).take(flat).astype(np.float64)
        outside = dm > z + (p.free_space_tol_m + p.free_space_tol_sigma * sig)
        outside &= ok
    # the normal test on every segment point (cheaper than compacting the rest first)
    nn = lookup(x)
    s = np.einsum("ij,ij->i", x - surface[nn], surface_normals[nn])
    outside |= s > p.normal_tol_m + p.normal_tol_sigma * sig
    return ~outside.reshape(len(a), -1).any(axis=1)


def visibility_matrix(
    samples: np.ndarray,
    lookup: NearestLookup,
    surface: np.ndarray,
    surface_normals: np.ndarray,
    camera: Camera,
    free_depth: np.ndarray | None,
    p: LosParams,
) -> np.ndarray:
    """(m, m) bool: which sample pairs see each other (module docstring, step 3).

    Everything is in the camera (optical) frame: samples, surface, normals.
    """
    m = len(samples)
    iu, ju = np.triu_indices(m, k=1)
    vis_pair = segments_visible(
        samples[iu], samples[ju], lookup, surface, surface_normals, camera, free_depth, p
    )
    vis = np.eye(m, dtype=bool)
    vis[iu, ju] = vis_pair
    vis[ju, iu] = vis_pair
    return vis
