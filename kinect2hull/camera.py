"""Pinhole camera model: intrinsics, depth units and pose in the world frame.

Optical frame convention (OpenCV/Open3D/ROS `*_optical_frame`): +z forward along the
optical axis, +x right, +y down in the image. Pixel (u, v) = (column, row); the
centre of the top-left pixel is (0, 0).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .constants import KINECT_V1_MAX_DEPTH_M
from .errors import ConfigError
from .transforms import invert_transform
from .validate import check_positive, check_transform


@dataclass(frozen=True)
class Camera:
    """Intrinsics, depth units and pose of a depth camera.

    width, height : image size in pixels.
    fx, fy, cx, cy : pinhole intrinsics in pixels.
    depth_scale : raw depth units per metre (1000 for millimetre PNGs, 5000 for TUM).
    depth_trunc_m : depths beyond this are treated as invalid, metres.
    camera2world : (4, 4) rigid transform from the optical frame to the world frame.
    """

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    depth_scale: float = 1000.0
    depth_trunc_m: float = KINECT_V1_MAX_DEPTH_M
    camera2world: np.ndarray = field(default_factory=lambda: np.eye(4))

    def __post_init__(self) -> None:
        for name in ("width", "height"):
            v = getattr(self, name)
            if not isinstance(v, (int, np.integer)) or isinstance(v, bool) or v <= 0:
                raise ConfigError(f"camera {name}: must be a positive integer, got {v!r}")
        for name in ("fx", "fy", "depth_scale", "depth_trunc_m"):
            object.__setattr__(
                self, name, check_positive(getattr(self, name), f"camera {name}")
            )
        for name in ("cx", "cy"):
            v = float(getattr(self, name))
            if not np.isfinite(v):
                raise ConfigError(f"camera {name}: must be finite, got {v!r}")
            object.__setattr__(self, name, v)
        object.__setattr__(self, "width", int(self.width))
        object.__setattr__(self, "height", int(self.height))
        c2w = check_transform(self.camera2world, "camera camera_to_world")
        c2w.setflags(write=False)
        object.__setattr__(self, "camera2world", c2w)

    @property
    def K(self) -> np.ndarray:
        """(3, 3) intrinsic matrix."""
        return np.array(
            [[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]]
        )

    @property
    def world2camera(self) -> np.ndarray:
        """(4, 4) inverse of camera2world."""
        return invert_transform(self.camera2world)

    @property
    def center_world(self) -> np.ndarray:
        """(3,) optical centre in the world frame, metres."""
        return np.array(self.camera2world[:3, 3])

    def project(
        self, points_camera: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Project (n, 3) camera-frame points to (u, v, z) arrays (pixels, metres)."""
        p = np.asarray(points_camera, dtype=np.float64)
        z = p[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            u = self.fx * p[:, 0] / z + self.cx
            v = self.fy * p[:, 1] / z + self.cy
        return u, v, z

    def ray_directions(self) -> np.ndarray:
        """(h, w, 3) camera-frame rays through each pixel centre, with z = 1."""
        u = np.arange(self.width, dtype=np.float64)
        v = np.arange(self.height, dtype=np.float64)
        uu, vv = np.meshgrid(u, v)
        return np.stack(
            [(uu - self.cx) / self.fx, (vv - self.cy) / self.fy, np.ones_like(uu)], -1
        )
