"""Stage functions: read artifacts -> pure core -> write artifacts + manifest.

Every stage computes in memory first and writes its outputs only when it has
succeeded, each file atomically, so a failure leaves no half-written output and never
touches results already on disk.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from .camera import Camera
from .config import FilterConfig, IngestConfig, config_to_dict
from .errors import ConfigError, DataError
from .exchange import artifacts
from .exchange.atomic import write_json_atomic
from .exchange.camera_json import read_camera
from .exchange.clouds import read_cloud, write_ply
from .exchange.hulls_json import write_hulls
from .exchange.images import find_frame_files, read_color, read_depth_raw
from .filters import FilterResult, filter_cloud
from .hulls import Hull
from .ingest import Cloud, cloud_from_depth, cloud_from_points, estimate_intrinsics
from .manifest import Manifest

log = logging.getLogger("kinect2hull")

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


def _manifest(command: str, seed: int, inp: FrameInput | None = None) -> Manifest:
    m = Manifest(command=command, seed=seed)
    if inp is not None:
        for role, p in inp.files():
            m.add_input(role, p)
    return m


def _finish_manifest(m: Manifest, out_dir: Path, written: list[Path]) -> Path:
    m.outputs = [p.name for p in written]
    return write_json_atomic(out_dir / "manifest.json", m.to_dict())


# --------------------------------------------------------------------------- stages
def run_ingest(inp: FrameInput, out_dir: Path, icfg: IngestConfig, seed: int) -> dict:
    """Stage `ingest`: frame -> OUT/cloud.npz (+ cloud.ply for viewers) + manifest."""
    m = _manifest("ingest", seed, inp)
    m.config = {"ingest": config_to_dict(icfg)}
    with m.stage("ingest") as rec:
        cloud = load_frame(inp, icfg)
        rec["points"] = len(cloud.points_world)
    written = [
        artifacts.write_cloud(out_dir / "cloud.npz", cloud),
        write_ply(out_dir / "cloud.ply", cloud.points_world, cloud.colors),
    ]
    _finish_manifest(m, out_dir, written)
    return {
        "points": len(cloud.points_world),
        "organised": cloud.depth_m is not None,
        "out": str(out_dir),
        "outputs": [str(p) for p in written],
    }


def _label_colors(n: int) -> np.ndarray:
    """Distinct, deterministic colours for n labels."""
    hues = (np.arange(n) * 0.618033988749895) % 1.0
    import colorsys

    return np.array(
        [[int(255 * c) for c in colorsys.hsv_to_rgb(h, 0.8, 0.95)] for h in hues],
        dtype=np.uint8,
    ).reshape(-1, 3)


def _objects_ply(out_dir: Path, cloud: Cloud, objects: list[np.ndarray]) -> Path:
    idx = np.concatenate(objects)
    cols = np.repeat(_label_colors(len(objects)), [len(o) for o in objects], axis=0)
    return write_ply(out_dir / "objects.ply", cloud.points_world[idx], cols)


def _filter_counts(res: FilterResult) -> dict:
    return {
        "removed": res.removed,
        "objects": len(res.objects),
        "object_points": [len(o) for o in res.objects],
        "support_plane": None
        if res.support_plane is None
        else np.round(res.support_plane, 6).tolist(),
    }


def run_filter(cloud_path: Path, out_dir: Path, fcfg: FilterConfig, seed: int) -> dict:
    """Stage `filter`: cloud.npz -> OUT/objects.npz + objects.ply + manifest."""
    m = _manifest("filter", seed)
    m.add_input("cloud", cloud_path)
    m.config = {"filter": config_to_dict(fcfg)}
    cloud = artifacts.read_cloud_artifact(cloud_path)
    with m.stage("filter") as rec:
        res = filter_cloud(cloud, fcfg, np.random.default_rng(seed))
        rec.update(_filter_counts(res))
    written = [
        artifacts.write_objects(
            out_dir / "objects.npz", cloud, res.objects, res.support_plane
        ),
        _objects_ply(out_dir, cloud, res.objects),
    ]
    _finish_manifest(m, out_dir, written)
    return {
        **_filter_counts(res),
        "out": str(out_dir),
        "outputs": [str(p) for p in written],
    }


def _segment(
    cloud: Cloud, objects: list[np.ndarray], plane: np.ndarray | None, scfg, seed: int
):
    from .segment import ObjectCloud, decompose_objects_labeled

    objs = [
        ObjectCloud(cloud.points_world[o], cloud.pixel_index[o], k)
        for k, o in enumerate(objects)
    ]
    dec = decompose_objects_labeled(
        objs, cloud.camera, cloud.depth_m, plane, scfg, np.random.default_rng(seed)
    )
    if not dec.hulls:
        raise DataError("segmentation produced no hull: " + "; ".join(dec.skipped[:3]))
    return objs, dec


def _write_hull_outputs(
    out_dir: Path,
    cloud: Cloud,
    objs,
    dec,
    scfg,
    preview: bool,
    hulls_name: str = "hulls.json",
) -> list[Path]:
    written = [
        write_hulls(
            out_dir / hulls_name, dec.hulls, method=scfg.method, skipped=dec.skipped
        )
    ]
    if preview:
        from .exchange.preview import write_preview

        labels = None
        if cloud.depth_m is not None:
            labels = dec.label_image(objs, cloud.camera.width, cloud.camera.height)
        pts = np.concatenate([o.points_world for o in objs])
        written.append(
            write_preview(out_dir / "preview.png", cloud.depth_m, labels, pts, dec.hulls)
        )
    return written


def _hull_summary(hulls: list[Hull]) -> list[dict]:
    return [
        {
            "id": h.id,
            "object": h.object,
            "vertices": len(h.vertices),
            "planes": len(h.planes),
            "volume_m3": round(h.volume_m3, 9),
            "n_points": h.n_points,
        }
        for h in hulls
    ]


def run_segment(
    objects_path: Path, out_dir: Path, scfg, seed: int, preview: bool = False
) -> dict:
    """Stage `segment`: objects.npz -> OUT/hulls.json (+ preview.png) + manifest."""
    m = _manifest("segment", seed)
    m.add_input("objects", objects_path)
    m.config = {"segment": config_to_dict(scfg)}
    cloud, objects, plane = artifacts.read_objects(objects_path)
    if not objects:
        raise DataError(f"{objects_path}: holds no objects")
    with m.stage("segment") as rec:
        objs, dec = _segment(cloud, objects, plane, scfg, seed)
        rec.update({"hulls": len(dec.hulls), "skipped": dec.skipped})
    written = _write_hull_outputs(out_dir, cloud, objs, dec, scfg, preview)
    _finish_manifest(m, out_dir, written)
    return {
        "hulls": _hull_summary(dec.hulls),
        "skipped": dec.skipped,
        "out": str(out_dir),
        "outputs": [str(p) for p in written],
    }


def scan_to_hulls(
    inp: FrameInput,
    out_dir: Path,
    icfg: IngestConfig,
    fcfg: FilterConfig,
    scfg,
    seed: int,
    preview: bool = True,
    command: str = "scan-to-hulls",
    objects_ply: bool = True,
    hulls_name: str = "hulls.json",
    extra_manifest: dict | None = None,
) -> dict:
    """All stages in memory: frame -> objects.ply, hulls.json, preview.png, manifest.

    The manifest is written last, so its presence marks a finished result.
    """
    m = _manifest(command, seed, inp)
    m.config = {
        "ingest": config_to_dict(icfg),
        "filter": config_to_dict(fcfg),
        "segment": config_to_dict(scfg),
    }
    with m.stage("ingest") as rec:
        cloud = load_frame(inp, icfg)
        rec["points"] = len(cloud.points_world)
    log.info("ingest: %d points", len(cloud.points_world))
    with m.stage("filter") as rec:
        res = filter_cloud(cloud, fcfg, np.random.default_rng(seed))
        rec.update(_filter_counts(res))
    log.info("filter: %d object(s) %s", len(res.objects), [len(o) for o in res.objects])
    with m.stage("segment") as rec:
        objs, dec = _segment(cloud, res.objects, res.support_plane, scfg, seed)
        rec.update({"hulls": len(dec.hulls), "skipped": dec.skipped})
    log.info("segment: %d hull(s)", len(dec.hulls))
    written = [_objects_ply(out_dir, cloud, res.objects)] if objects_ply else []
    written += _write_hull_outputs(out_dir, cloud, objs, dec, scfg, preview, hulls_name)
    if extra_manifest:
        m.config.update(extra_manifest)
    _finish_manifest(m, out_dir, written)
    return {
        "points": len(cloud.points_world),
        **_filter_counts(res),
        "hulls": _hull_summary(dec.hulls),
        "skipped": dec.skipped,
        "timings_s": {s["name"]: s["seconds"] for s in m.stages},
        "out": str(out_dir),
        "outputs": [str(p) for p in written + [out_dir / "manifest.json"]],
    }


def run_synth(out_dir: Path, cfg, seed: int, frames: int = 1) -> dict:
    """`synth`: render the tabletop scene into frame folder(s) with ground truth.

    frames == 1 writes depth.png, color.png, camera.json, scene.json into `out_dir`;
    frames > 1 writes `out_dir/frame_000/`, ... with independent noise and the camera
    jitter of `cfg` (each frame's camera.json holds its own, known pose).
    """
    from .exchange.camera_json import write_camera
    from .exchange.images import write_color_png, write_depth_png
    from .exchange.scene_json import write_scene
    from .synth import render, tabletop_scene

    scene = tabletop_scene()
    rng = np.random.default_rng(seed)
    written = []
    folders = (
        [out_dir] if frames == 1 else [out_dir / f"frame_{i:03d}" for i in range(frames)]
    )
    renders = [render(scene, cfg, rng) for _ in folders]  # all in memory, then write
    for folder, r in zip(folders, renders, strict=True):
        written += [
            write_depth_png(folder / "depth.png", r.depth_raw),
            write_color_png(folder / "color.png", r.color),
            write_camera(folder / "camera.json", r.camera),
            write_scene(folder / "scene.json", scene, r.camera.camera2world),
        ]
    m = Manifest(command="synth", seed=seed)
    m.config = {"synth": config_to_dict(cfg), "frames": frames}
    _finish_manifest(m, out_dir, [p.relative_to(out_dir) for p in written])
    return {
        "frames": frames,
        "out": str(out_dir),
        "objects": [o.name for o in scene.objects],
        "valid_depth_fraction": [
            round(float(np.mean(r.depth_raw > 0)), 4) for r in renders
        ],
    }
