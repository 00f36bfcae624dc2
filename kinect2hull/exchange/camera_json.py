"""camera.json: intrinsics, depth units and camera pose.

Two layouts are accepted:
- ours: {"width", "height", "fx", "fy", "cx", "cy", "depth_scale", "depth_trunc_m",
  "camera_to_world": row-major 4x4}; depth_scale is raw units per metre.
- Open3D's PinholeCameraIntrinsic JSON: {"width", "height", "intrinsic_matrix": 9
  numbers, column-major}; depth_scale/camera_to_world may be added alongside.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from ..camera import Camera
from ..constants import KINECT_V1_MAX_DEPTH_M
from ..errors import ConfigError, DataError
from .atomic import write_json_atomic


def camera_from_dict(d: Any, where: str = "camera.json") -> Camera:
    """Build a Camera from a parsed camera.json document; ConfigError names the field."""
    if not isinstance(d, dict):
        raise ConfigError(f"{where}: expected a JSON object, got {type(d).__name__}")

    def num(key: str, default: Any = None) -> Any:
        if key not in d:
            if default is None:
                raise ConfigError(f"{where}: missing field {key!r}")
            return default
        v = d[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ConfigError(f"{where}: field {key!r} must be a number, got {v!r}")
        return v

    if "intrinsic_matrix" in d:
        k = d["intrinsic_matrix"]
        try:
            kk = np.asarray(k, dtype=np.float64).reshape(3, 3).T  # column-major
        except (TypeError, ValueError):
            raise ConfigError(f"{where}: intrinsic_matrix must be 9 numbers") from None
        fx, fy, cx, cy = kk[0, 0], kk[1, 1], kk[0, 2], kk[1, 2]
    else:
        fx, fy, cx, cy = num("fx"), num("fy"), num("cx"), num("cy")
    width, height = num("width"), num("height")
    for key, v in (("width", width), ("height", height)):
        if not np.isfinite(v) or int(v) != v or v <= 0:
            raise ConfigError(
                f"{where}: field {key!r} must be a positive integer, got {v!r}"
            )
    c2w = d.get("camera_to_world", np.eye(4).tolist())
    try:
        c2w_arr = np.asarray(c2w, dtype=np.float64)
    except (TypeError, ValueError):
        raise ConfigError(
            f"{where}: camera_to_world must be a 4x4 array of numbers"
        ) from None
    try:
        return Camera(
            width=int(width),
            height=int(height),
            fx=float(fx),
            fy=float(fy),
            cx=float(cx),
            cy=float(cy),
            depth_scale=float(num("depth_scale", 1000.0)),
            depth_trunc_m=float(num("depth_trunc_m", KINECT_V1_MAX_DEPTH_M)),
            camera2world=c2w_arr,
        )
    except ConfigError as exc:
        raise ConfigError(f"{where}: {exc}") from None


def read_camera(path: str | Path) -> Camera:
    """Read camera.json (either layout)."""
    path = Path(path)
    if not path.is_file():
        raise DataError(f"{path}: camera file not found")
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ConfigError(f"{path}: not valid JSON ({exc})") from None
    return camera_from_dict(doc, where=str(path))


def camera_to_dict(cam: Camera) -> dict[str, Any]:
    """Our camera.json layout for `cam`."""
    return {
        "width": cam.width,
        "height": cam.height,
        "fx": cam.fx,
        "fy": cam.fy,
        "cx": cam.cx,
        "cy": cam.cy,
        "depth_scale": cam.depth_scale,
        "depth_trunc_m": cam.depth_trunc_m,
        "camera_to_world": np.round(cam.camera2world, 12).tolist(),
    }


def write_camera(path: str | Path, cam: Camera) -> Path:
    """Write our camera.json layout atomically."""
    return write_json_atomic(path, camera_to_dict(cam))
