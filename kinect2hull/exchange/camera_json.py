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
from ..validate import check_known_keys
from .atomic import write_json_atomic

OURS = ("width", "height", "fx", "fy", "cx", "cy", "depth_scale", "depth_trunc_m",
        "camera_to_world")  # fmt: skip
OPEN3D = ("width", "height", "intrinsic_matrix", "depth_scale", "depth_trunc_m",
          "camera_to_world")  # fmt: skip


def _intrinsics_from_matrix(k: Any, where: str) -> tuple[float, float, float, float]:
    """(fx, fy, cx, cy) of Open3D's column-major `intrinsic_matrix` (9 numbers).

    Column-major means the file reads [fx, 0, 0, 0, fy, 0, cx, cy, 1]. A row-major
    matrix ([fx, 0, cx, 0, fy, cy, 0, 0, 1]) read column-major would give cx = cy = 0,
    so it is refused with the fix; anything else that is not a pinhole matrix too."""
    bad = f"{where}: intrinsic_matrix must be a flat list of 9 numbers (column-major)"
    nums = isinstance(k, list) and all(
        isinstance(x, (int, float)) and not isinstance(x, bool) for x in k
    )
    if not nums or len(k) != 9:
        raise ConfigError(f"{bad}, got {k!r}")
    m = np.asarray(k, dtype=np.float64).reshape(3, 3)  # m = K^T when column-major
    if not np.all(np.isfinite(m)):
        raise ConfigError(f"{bad}; got NaN or inf")
    col_major = m[0, 2] == 0 and m[1, 2] == 0 and m[2, 2] == 1
    row_major = m[2, 0] == 0 and m[2, 1] == 0 and m[2, 2] == 1
    if not col_major and row_major:
        raise ConfigError(
            f"{where}: intrinsic_matrix is row-major (cx, cy = {m[0, 2]:g}, {m[1, 2]:g} "
            "in the third column); Open3D's layout is column-major "
            "[fx, 0, 0, 0, fy, 0, cx, cy, 1]: transpose it, or give fx, fy, cx, cy"
        )
    if not col_major or m[0, 1] != 0 or m[1, 0] != 0:
        raise ConfigError(
            f"{where}: intrinsic_matrix is not a pinhole matrix "
            f"[fx, 0, 0, 0, fy, 0, cx, cy, 1], got {k!r}"
        )
    return float(m[0, 0]), float(m[1, 1]), float(m[2, 0]), float(m[2, 1])


def camera_from_dict(d: Any, where: str = "camera.json") -> Camera:
    """Build a Camera from a parsed camera.json document; ConfigError names the field.

    Unknown keys are errors (with the closest known key), so a misspelt optional key
    such as `camera_to_wrld` never silently means an identity pose."""
    if not isinstance(d, dict):
        raise ConfigError(f"{where}: expected a JSON object, got {type(d).__name__}")
    check_known_keys(d, OPEN3D if "intrinsic_matrix" in d else OURS, where)

    def num(key: str, default: Any = None) -> Any:
        if key not in d:
            if default is None:
                raise ConfigError(f"{where}: missing field {key!r}")
            return default
        v = d[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ConfigError(f"{where}: field {key!r} must be a number, got {v!r}")
        if not np.isfinite(v):
            raise ConfigError(f"{where}: field {key!r} must be finite, got {v!r}")
        return v

    if "intrinsic_matrix" in d:
        fx, fy, cx, cy = _intrinsics_from_matrix(d["intrinsic_matrix"], where)
    else:
        fx, fy, cx, cy = num("fx"), num("fy"), num("cx"), num("cy")
    width, height = num("width"), num("height")
    for key, v in (("width", width), ("height", height)):
        if int(v) != v or v <= 0 or v > _MAX_IMAGE_PX:
            raise ConfigError(
                f"{where}: field {key!r} must be a positive integer <= {_MAX_IMAGE_PX},"
                f" got {v!r}"
            )
    for key, v, lim in (("cx", cx, width), ("cy", cy, height)):
        if not 0 <= v <= lim:
            raise ConfigError(
                f"{where}: field {key!r} (principal point) must be within the image "
                f"[0, {lim:g}] px, got {v!r}"
            )
    for key, v in (("fx", fx), ("fy", fy)):
        if not v > 0:
            raise ConfigError(f"{where}: field {key!r} must be > 0 px, got {v!r}")
    c2w = d.get("camera_to_world", np.eye(4).tolist())
    rows_ok = (
        isinstance(c2w, list)
        and len(c2w) == 4
        and all(isinstance(r, list) and len(r) == 4 for r in c2w)
    )
    if not rows_ok or any(
        isinstance(x, bool) or not isinstance(x, (int, float)) for r in c2w for x in r
    ):
        raise ConfigError(
            f"{where}: camera_to_world must be a 4x4 array of numbers (row-major)"
        )
    c2w_arr = np.asarray(c2w, dtype=np.float64)
    depth_scale = float(num("depth_scale", 1000.0))
    depth_trunc_m = float(num("depth_trunc_m", KINECT_V1_MAX_DEPTH_M))
    try:
        return Camera(
            width=int(width),
            height=int(height),
            fx=float(fx),
            fy=float(fy),
            cx=float(cx),
            cy=float(cy),
            depth_scale=depth_scale,
            depth_trunc_m=depth_trunc_m,
            camera2world=c2w_arr,
        )
    except ConfigError as exc:
        raise ConfigError(f"{where}: {exc}") from None


#: Largest image side accepted (pixels): above any depth camera, and it keeps a
#: mistyped size from allocating gigabytes before the depth image is read.
_MAX_IMAGE_PX = 16384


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
