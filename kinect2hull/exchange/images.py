"""Depth and colour images: PNG/TIFF/PGM (uint16 depth), PNG/JPEG/PPM colour."""

from __future__ import annotations

import contextlib
import os
from pathlib import Path

import cv2
import numpy as np

from ..errors import DataError
from .atomic import write_atomic


@contextlib.contextmanager
def _quiet_native_stderr():
    """Silence libpng/libtiff messages written straight to fd 2 while decoding: the
    caller turns a failed decode into one clear error line of its own."""
    try:
        saved = os.dup(2)
    except OSError:  # no fd 2 (embedded use): nothing to silence
        yield
        return
    try:
        with open(os.devnull, "wb") as null:
            os.dup2(null.fileno(), 2)
            yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)


# OpenCV >= 4.10 decodes straight to RGB (no BGR->RGB pass afterwards)
_IMREAD_RGB = getattr(cv2, "IMREAD_COLOR_RGB", 0)

DEPTH_NAMES = ("depth.png", "depth.tif", "depth.tiff", "depth.pgm")
COLOR_NAMES = ("color.png", "color.jpg", "color.jpeg", "color.ppm")


def read_depth_raw(path: str | Path) -> np.ndarray:
    """Read a single-channel uint16 depth image as (h, w) uint16 raw units.

    Raises DataError naming the file when it is missing, unreadable/truncated, not
    single-channel, or not 16-bit (an 8-bit image cannot hold metric depth).
    """
    path = Path(path)
    if not path.is_file():
        raise DataError(f"{path}: depth image not found")
    data = np.fromfile(path, dtype=np.uint8)
    if data.size == 0:
        raise DataError(f"{path}: depth image is empty (0 bytes)")
    with _quiet_native_stderr():
        img = cv2.imdecode(data, cv2.IMREAD_UNCHANGED)
    if img is None:
        raise DataError(f"{path}: cannot decode depth image (truncated or not an image)")
    if img.ndim != 2:
        raise DataError(
            f"{path}: depth image must be single-channel, got {img.shape[2]} channels"
        )
    if img.dtype != np.uint16:
        raise DataError(f"{path}: depth image must be 16-bit unsigned, got {img.dtype}")
    return img


def read_color(path: str | Path) -> np.ndarray:
    """Read a colour image as (h, w, 3) uint8 RGB; DataError if unreadable."""
    path = Path(path)
    if not path.is_file():
        raise DataError(f"{path}: colour image not found")
    data = np.fromfile(path, dtype=np.uint8)
    with _quiet_native_stderr():
        img = cv2.imdecode(data, _IMREAD_RGB or cv2.IMREAD_COLOR) if data.size else None
    if img is None:
        raise DataError(f"{path}: cannot decode colour image (truncated or not an image)")
    return img if _IMREAD_RGB else cv2.cvtColor(img, cv2.COLOR_BGR2RGB)


def write_depth_png(path: str | Path, depth_raw: np.ndarray) -> Path:
    """Write (h, w) uint16 raw depth as a 16-bit PNG, atomically."""
    arr = np.asarray(depth_raw)
    if arr.dtype != np.uint16 or arr.ndim != 2:
        raise ValueError(f"depth must be (h, w) uint16, got {arr.shape} {arr.dtype}")
    ok, buf = cv2.imencode(".png", arr)
    if not ok:
        raise DataError(f"{path}: PNG encoding failed")
    return write_atomic(path, lambda p: p.write_bytes(buf.tobytes()))


def write_color_png(path: str | Path, rgb: np.ndarray) -> Path:
    """Write (h, w, 3) uint8 RGB as PNG, atomically."""
    arr = np.asarray(rgb, dtype=np.uint8)
    ok, buf = cv2.imencode(".png", cv2.cvtColor(arr, cv2.COLOR_RGB2BGR))
    if not ok:
        raise DataError(f"{path}: PNG encoding failed")
    return write_atomic(path, lambda p: p.write_bytes(buf.tobytes()))


def find_frame_files(folder: str | Path) -> tuple[Path, Path | None, Path]:
    """Locate depth, optional colour and camera.json in a frame folder."""
    folder = Path(folder)
    if not folder.is_dir():
        raise DataError(f"{folder}: frame folder not found")
    depth = next((folder / n for n in DEPTH_NAMES if (folder / n).is_file()), None)
    if depth is None:
        raise DataError(f"{folder}: no depth image ({', '.join(DEPTH_NAMES)})")
    color = next((folder / n for n in COLOR_NAMES if (folder / n).is_file()), None)
    camera = folder / "camera.json"
    if not camera.is_file():
        raise DataError(f"{folder}: camera.json not found")
    return depth, color, camera
