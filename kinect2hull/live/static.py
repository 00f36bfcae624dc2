"""Skip the object filter on frames where nothing above the support changed.

Stage 1 keeps the last frame it ran the object filter (outliers, clustering, voxels)
on as a reference. A new frame with the same support plane and camera whose pixels
above the support differ from the reference's by less than `min_changed_px`
*coherent* changes (a pixel counts when it and its whole 3x3 neighbourhood changed:
above the support in one frame only, or depths apart by more than the noise of two
Kinect samples, `_front_kernel.coherent_changes`) takes the reference's objects as its
own: noise flickers single pixels and edges, while an object that moved by 2-3 pixels
(5 mm at 1 m), appeared or vanished changes whole patches. The comparison is against
the reference, not the previous frame, so slow motion accumulates until it is seen;
and the filter runs again at least every `refilter_frames` frames.

Anything that could become an object (a cluster of at least `cluster_min_points`
pixels, 10 x 10 or more) changes more than `min_changed_px` coherent pixels, so no
object is missed; measured on the moving box-bottle stream, noise alone gives 0-3
such pixels per frame and a push of 5 mm gives ~40.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..constants import KINECT_V1_BASELINE_M, KINECT_V1_DISPARITY_SUBPIXEL


@dataclass(frozen=True)
class StaticConfig:
    """When the object filter is skipped."""

    enabled: bool = True
    min_changed_px: int = 10
    """Coherent changed pixels at which the frame counts as changed."""
    k_sigma: float = 3.0
    """Depth change that counts, in noise standard deviations of a depth difference."""
    refilter_frames: int = 30
    """Run the filter at least this often (frames)."""


@dataclass(frozen=True)
class StaticRef:
    """The last filtered frame: depth above the support, its mask, its objects."""

    z: np.ndarray
    above: np.ndarray
    objects: list
    plane: np.ndarray
    camera_key: bytes
    age: int = 0


def camera_key(cam) -> bytes:
    head = np.array([cam.width, cam.height, cam.fx, cam.fy, cam.cx, cam.cy], float)
    return head.tobytes() + np.asarray(cam.camera2world, dtype=np.float64).tobytes()


def above_image(pix: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    a = np.zeros(shape[0] * shape[1], dtype=bool)
    a[pix] = True
    return a.reshape(shape)


def unchanged(
    ref: StaticRef | None, z: np.ndarray, above: np.ndarray, plane, cam, cfg: StaticConfig
) -> bool:
    """Whether this frame may take the reference's objects (see the module doc)."""
    from ._front_kernel import coherent_changes

    if (
        ref is None
        or ref.age + 1 >= cfg.refilter_frames
        or plane is None
        or not np.array_equal(ref.plane, plane)
        or ref.camera_key != camera_key(cam)
        or ref.z.shape != z.shape
    ):
        return False
    q_k = 1.0 / (KINECT_V1_DISPARITY_SUBPIXEL * KINECT_V1_BASELINE_M * cam.fx)
    n = coherent_changes(z, above, ref.z, ref.above, float(cfg.k_sigma), q_k,
                         int(cfg.min_changed_px))  # fmt: skip
    return n < cfg.min_changed_px
