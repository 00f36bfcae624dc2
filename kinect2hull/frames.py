"""Where a frame's files are (`FrameInput`), how a command line names them
(`resolve_frame`: a frame folder, a .ply/.pcd cloud, or explicit files) and how they
load into a world-frame `Cloud` (`load_frame`). Used by every stage that starts from a
frame (pipeline, batch, live); missing or misnamed files are one-line errors here,
before any work."""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from .camera import Camera
from .config import IngestConfig
from .errors import ConfigError, DataError
from .exchange.camera_json import read_camera
from .exchange.clouds import read_cloud
from .exchange.images import find_frame_files, read_color, read_depth_raw
from .ingest import Cloud, cloud_from_depth, cloud_from_points, estimate_intrinsics

CLOUD_SUFFIXES = (".ply", ".pcd")


@dataclass(frozen=True)
class FrameInput:
    """Where a frame's files are. Either `depth` (+ optional `color`) with `camera`, or
    `cloud` (PLY/PCD) with an optional `camera`."""

    depth: Path | None = None
    color: Path | None = None
    camera: Path | None = None
    cloud: Path | None = None
    camera_doc: dict | None = None  # used when `camera` is None (e.g. TUM defaults)

    def files(self) -> list[tuple[str, Path]]:
        return [
            (r, p)
            for r, p in (
                ("depth", self.depth),
                ("color", self.color),
                ("camera", self.camera),
                ("cloud", self.cloud),
            )
            if p
        ]


def resolve_frame(
    frame: str | Path | None = None,
    depth: str | Path | None = None,
    color: str | Path | None = None,
    camera: str | Path | None = None,
) -> FrameInput:
    """Resolve a frame folder, a cloud file, or explicit files into a FrameInput.

    Explicit --depth/--color/--camera override what the folder holds.
    """
    d = Path(depth) if depth else None
    c = Path(color) if color else None
    k = Path(camera) if camera else None
    cl = None
    if frame is not None:
        f = Path(frame)
        if f.is_file() and f.suffix.lower() in CLOUD_SUFFIXES:
            cl = f
            if k is None and (f.parent / "camera.json").is_file():
                k = f.parent / "camera.json"
        elif f.is_dir():
            fd, fc, fk = find_frame_files(f)
            d, c, k = d or fd, c or fc, k or fk
        elif f.exists():
            raise DataError(f"{f}: not a frame folder or a .ply/.pcd cloud")
        else:
            raise DataError(f"{f}: no such frame folder or file")
    for opt, p in (("--depth", d), ("--color", c), ("--camera", k)):
        if p is not None and not p.is_file():
            what = "is a folder, not a file" if p.is_dir() else "file not found"
            raise DataError(f"{p}: {what} ({opt})")
    if cl is None and d is None:
        raise ConfigError("no input: give a FRAME folder, a .ply/.pcd cloud, or --depth")
    if cl is None and k is None:
        raise ConfigError(f"{d}: no camera file; give --camera camera.json")
    return FrameInput(depth=d, color=c, camera=k, cloud=cl)


def _camera_of(inp: FrameInput, icfg: IngestConfig) -> Camera:
    if inp.camera is not None:
        return _apply_overrides(read_camera(inp.camera), icfg)
    if inp.camera_doc is not None:
        from .exchange.camera_json import camera_from_dict

        return _apply_overrides(camera_from_dict(inp.camera_doc, "default camera"), icfg)
    raise ConfigError(f"{inp.depth}: no camera file; give --camera camera.json")


def _apply_overrides(cam: Camera, icfg: IngestConfig) -> Camera:
    kw: dict[str, Any] = {}
    if icfg.depth_scale is not None:
        kw["depth_scale"] = icfg.depth_scale
    if icfg.intrinsics is not None:
        kw.update(zip(("fx", "fy", "cx", "cy"), icfg.intrinsics, strict=True))
    return replace(cam, **kw) if kw else cam


def load_frame(inp: FrameInput, icfg: IngestConfig) -> Cloud:
    """Read a frame's files and back-project it into a world-frame Cloud."""
    if inp.cloud is not None:
        raw = read_cloud(inp.cloud)
        if inp.camera is not None:
            cam = _apply_overrides(read_camera(inp.camera), icfg)
        elif raw.grid is not None:
            h, w = raw.grid
            if icfg.intrinsics is not None:
                fx, fy, cx, cy = icfg.intrinsics
            else:  # an organised cloud carries its own projection
                fx, fy, cx, cy = estimate_intrinsics(raw.points.reshape(h, w, 3))
            cam = Camera(w, h, fx, fy, cx, cy)
        else:
            # unorganised and no camera: only the optical centre (origin) is used
            cam = Camera(1, 1, 1.0, 1.0, 0.0, 0.0)
        try:
            return cloud_from_points(raw.points, raw.grid, cam, raw.colors)
        except DataError as exc:
            raise DataError(f"{inp.cloud}: {exc}") from None
    cam = _camera_of(inp, icfg)
    depth_raw = read_depth_raw(inp.depth)
    color = read_color(inp.color) if inp.color is not None else None
    try:
        return cloud_from_depth(depth_raw, cam, color)
    except DataError as exc:
        raise DataError(f"{inp.depth}: {exc}") from None
