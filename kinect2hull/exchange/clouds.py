"""Point clouds: PLY and PCD (ascii, binary, binary_compressed) in, PLY out.

Organised PCD clouds (HEIGHT > 1) keep their grid: points come back as (h*w, 3) in
row-major pixel order with NaN for invalid pixels, so image-space filters still apply.
ASCII and binary data are decoded by our own readers (`cloud_parse`), which name the
file and line of any bad token; LZF-compressed PCD is decoded by Open3D after its
sizes are checked.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import DataError
from ..validate import check_coordinates
from .atomic import write_atomic
from .cloud_parse import _split_header, pcd_layout, read_pcd_data, read_ply


@dataclass(frozen=True)
class RawCloud:
    """A point cloud as read from disk, in the sensor frame, metres.

    points : (n, 3) float64; NaN rows mark invalid pixels of an organised cloud.
    colors : (n, 3) uint8 RGB or None.
    grid : (height, width) when organised (n == height * width), else None.
    """

    points: np.ndarray
    colors: np.ndarray | None
    grid: tuple[int, int] | None


def _pcd_header(path: Path) -> dict[str, list[str]]:
    head: dict[str, list[str]] = {}
    with open(path, "rb") as fh:
        for _ in range(64):
            raw = fh.readline()
            if not raw:
                break
            line = raw.decode("ascii", errors="replace").strip()
            if not line or line.startswith("#"):
                continue
            key, *vals = line.split()
            head[key.upper()] = vals
            if key.upper() == "DATA":
                break
    return head


def _o3d():
    try:
        import open3d as o3d
    except ImportError as exc:  # pragma: no cover - depends on the machine
        raise DataError(
            f"open3d is needed to read point clouds ({exc}); install it with "
            "'pip install open3d-cpu' (and 'apt-get install libusb-1.0-0')"
        ) from None
    o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Error)
    return o3d


def read_cloud(path: str | Path) -> RawCloud:
    """Read a .ply or .pcd point cloud; DataError naming the file on any problem."""
    path = Path(path)
    if not path.is_file():
        raise DataError(f"{path}: point cloud not found")
    suffix = path.suffix.lower()
    grid: tuple[int, int] | None = None
    if suffix == ".pcd":
        head = _pcd_header(path)
        for key in ("FIELDS", "WIDTH", "HEIGHT", "POINTS", "DATA"):
            if key not in head:
                raise DataError(f"{path}: PCD header lacks {key}")
            if not head[key]:  # e.g. a file cut off right after the keyword
                raise DataError(f"{path}: PCD header line {key} has no value")
        fields = [f.lower() for f in head["FIELDS"]]
        if not {"x", "y", "z"} <= set(fields):
            raise DataError(
                f"{path}: PCD has no x y z fields (fields: {' '.join(fields)})"
            )
        if head["DATA"][0].lower() not in ("ascii", "binary", "binary_compressed"):
            raise DataError(f"{path}: unsupported PCD DATA type {head['DATA'][0]!r}")
        try:
            w, h, npts = (
                int(head["WIDTH"][0]),
                int(head["HEIGHT"][0]),
                int(head["POINTS"][0]),
            )
        except (ValueError, IndexError):
            raise DataError(f"{path}: PCD WIDTH/HEIGHT/POINTS are not integers") from None
        if w < 0 or h < 1:
            raise DataError(f"{path}: PCD WIDTH {w} / HEIGHT {h} must be >= 0 / >= 1")
        if w * h != npts:
            raise DataError(f"{path}: PCD WIDTH*HEIGHT = {w * h} but POINTS = {npts}")
        grid = (h, w) if h > 1 else None
    elif suffix != ".ply":
        raise DataError(
            f"{path}: unsupported point cloud format {suffix!r} (use .ply or .pcd)"
        )
    try:
        if suffix == ".ply":
            pts, colors = read_ply(path)
        elif head["DATA"][0].lower() != "binary_compressed":
            pts, colors = read_pcd_data(path, head, organised=grid is not None)
        else:
            pts, colors = _read_compressed_pcd(path, head, grid)
    except OSError as exc:
        raise DataError(f"{path}: cannot read ({exc})") from None
    except DataError:
        raise
    except (ValueError, TypeError) as exc:  # a layout the checks above did not foresee
        raise DataError(f"{path}: malformed point cloud ({exc})") from None
    if len(pts) == 0:
        raise DataError(f"{path}: the cloud holds no points")
    if grid is not None and not np.isfinite(pts).any():
        raise DataError(f"{path}: every point is NaN")
    check_coordinates(np.nan_to_num(pts), str(path))
    return RawCloud(points=pts, colors=colors, grid=grid)


def _read_compressed_pcd(
    path: Path, head: dict[str, list[str]], grid: tuple[int, int] | None
) -> tuple[np.ndarray, np.ndarray | None]:
    """LZF-compressed PCD through Open3D, after checking its sizes against the header;
    then the same finiteness rules as the own readers."""
    _names, dtype, n = pcd_layout(path, head)
    data = path.read_bytes()
    _header, start = _split_header(path, data, b"DATA")
    if len(data) - start < 8:
        raise DataError(f"{path}: binary_compressed data lacks its size words")
    csize, usize = (int(v) for v in np.frombuffer(data, "<u4", 2, start))
    if usize != n * dtype.itemsize:
        raise DataError(
            f"{path}: compressed data unpacks to {usize} bytes, POINTS {n} x "
            f"{dtype.itemsize}-byte records need {n * dtype.itemsize}"
        )
    if csize > len(data) - start - 8:
        raise DataError(
            f"{path}: compressed data holds {len(data) - start - 8} bytes, its header "
            f"word says {csize} (truncated)"
        )
    o3d = _o3d()
    from .images import _quiet_native_stderr

    with _quiet_native_stderr():
        pc = o3d.io.read_point_cloud(
            str(path), remove_nan_points=False, remove_infinite_points=False
        )
    pts = np.asarray(pc.points, dtype=np.float64)
    if len(pts) != n:
        raise DataError(f"{path}: read {len(pts)} points but the header promises {n}")
    bad = np.isinf(pts).any(axis=1) | (np.isnan(pts).any(axis=1) & (grid is None))
    if bad.any():
        raise DataError(
            f"{path}: point {int(np.flatnonzero(bad)[0])} holds NaN or inf; "
            f"{int(bad.sum())} such point(s) in all"
        )
    colors = None
    if pc.has_colors():
        colors = np.clip(np.asarray(pc.colors) * 255.0 + 0.5, 0, 255).astype(np.uint8)
    return pts, colors


def write_ply(
    path: str | Path, points: np.ndarray, colors: np.ndarray | None = None
) -> Path:
    """Write (n, 3) points (optional (n, 3) uint8 colours) as binary PLY, atomically."""
    pts = np.asarray(points, dtype=np.float32)
    n = len(pts)
    header = ["ply", "format binary_little_endian 1.0", f"element vertex {n}"]
    header += ["property float x", "property float y", "property float z"]
    dtype = [("x", "<f4"), ("y", "<f4"), ("z", "<f4")]
    if colors is not None:
        header += ["property uchar red", "property uchar green", "property uchar blue"]
        dtype += [("r", "u1"), ("g", "u1"), ("b", "u1")]
    header.append("end_header")
    rec = np.zeros(n, dtype=dtype)
    rec["x"], rec["y"], rec["z"] = pts[:, 0], pts[:, 1], pts[:, 2]
    if colors is not None:
        c = np.asarray(colors, dtype=np.uint8)
        rec["r"], rec["g"], rec["b"] = c[:, 0], c[:, 1], c[:, 2]
    data = ("\n".join(header) + "\n").encode("ascii") + rec.tobytes()
    return write_atomic(path, lambda p: p.write_bytes(data))
