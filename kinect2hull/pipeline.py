"""Stage functions: read artifacts -> pure core -> write artifacts + manifest.

Every stage checks its output folder first, computes in memory, and writes its whole
output set through `exchange.atomic.output_set`: into a temporary sibling folder that
is swapped in by rename when the stage has succeeded. A failure or an interruption
(Ctrl-C, SIGKILL) at any instant leaves either the complete old set or the complete new
set, never a mixture. The staged commands (ingest, filter, segment) share a folder, so
each adds its files to the set already there (`merge=True`); scan-to-hulls and run
replace the folder's set.

An empty scene (nothing above the support plane) is a result: an empty hull set with a
warning on stderr and the reason recorded in hulls.json and the manifest, so a
controller never keeps stale hulls; `require_objects=True` makes it an error again.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import numpy as np

from .config import FilterConfig, IngestConfig, config_to_dict
from .errors import DataError, NoObjectsError
from .exchange import artifacts
from .exchange.atomic import output_set, write_json_atomic
from .exchange.clouds import write_ply
from .exchange.hulls_json import write_hulls
from .filters import FilterResult, filter_cloud
from .frames import (  # noqa: F401 (re-exported: the stages' inputs)
    CLOUD_SUFFIXES,
    FrameInput,
    _apply_overrides,
    _camera_of,
    load_frame,
    resolve_frame,
)
from .hulls import Hull
from .ingest import Cloud
from .manifest import Manifest

log = logging.getLogger("kinect2hull")


def _manifest(command: str, seed: int, inp: FrameInput | None = None) -> Manifest:
    m = Manifest(command=command, seed=seed)
    if inp is not None:
        for role, p in inp.files():
            m.add_input(role, p)
    return m


def _finish_manifest(m: Manifest, out_dir: Path, written: list[Path]) -> Path:
    m.outputs = [p.name for p in written]
    return write_json_atomic(out_dir / "manifest.json", m.to_dict())


def _empty_scene(where: Any, exc: NoObjectsError, require_objects: bool) -> str:
    """The warning for an empty scene, or the error when objects are required."""
    if require_objects:
        raise DataError(f"{where}: empty scene, {exc} (--require-objects)") from None
    msg = f"{where}: empty scene, {exc}; writing an empty hull set"
    log.warning("warning: %s", msg)
    return msg


def _final(paths: list[Path], out_dir: Path) -> list[str]:
    """Where files written into an output set's temporary folder end up."""
    return [str(out_dir / Path(p).name) for p in paths]


# --------------------------------------------------------------------------- stages
def run_ingest(inp: FrameInput, out_dir: Path, icfg: IngestConfig, seed: int) -> dict:
    """Stage `ingest`: frame -> OUT/cloud.npz (+ cloud.ply for viewers) + manifest."""
    m = _manifest("ingest", seed, inp)
    m.config = {"ingest": config_to_dict(icfg)}
    with output_set(out_dir, merge=True) as tmp:
        with m.stage("ingest") as rec:
            cloud = load_frame(inp, icfg)
            rec["points"] = len(cloud.points_world)
        written = [
            artifacts.write_cloud(tmp / "cloud.npz", cloud),
            write_ply(tmp / "cloud.ply", cloud.points_world, cloud.colors),
        ]
        _finish_manifest(m, tmp, written)
    return {
        "points": len(cloud.points_world),
        "organised": cloud.depth_m is not None,
        "out": str(out_dir),
        "outputs": _final(written, out_dir),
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
    idx = np.concatenate(objects) if objects else np.zeros(0, np.int64)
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
        "support_kind": res.support_kind,
        "planes": [
            {"id": p.id, "kind": p.kind, "n_points": p.n_points, **p.meta}
            for p in res.planes
        ],
        "plane_choice": res.plane_choice,
        "plane_warnings": list(res.warnings),
    }


def _plane_warnings(res: FilterResult, where: Any) -> list[str]:
    """The filter's uncertain plane choices, said on stderr; returned for the record."""
    out = [f"{where}: {w}" for w in res.warnings]
    for msg in out:
        log.warning("warning: %s", msg)
    return out


def run_filter(
    cloud_path: Path,
    out_dir: Path,
    fcfg: FilterConfig,
    seed: int,
    require_objects: bool = False,
) -> dict:
    """Stage `filter`: cloud.npz -> OUT/objects.npz + objects.ply + manifest (an empty
    scene gives zero objects and a warning unless `require_objects`)."""
    with output_set(out_dir, merge=True) as tmp:
        cloud = artifacts.read_cloud_artifact(cloud_path)
        m = _manifest("filter", seed)
        m.add_input("cloud", cloud_path)
        m.config = {"filter": config_to_dict(fcfg)}
        warnings = []
        with m.stage("filter") as rec:
            try:
                res = filter_cloud(cloud, fcfg, np.random.default_rng(seed))
            except NoObjectsError as exc:
                warnings.append(_empty_scene(cloud_path, exc, require_objects))
                res = FilterResult(objects=[], support_plane=None, removed={})
            warnings.extend(_plane_warnings(res, cloud_path))
            rec.update(_filter_counts(res))
            if warnings:
                rec["warnings"] = warnings
        written = [
            artifacts.write_objects(
                tmp / "objects.npz", cloud, res.objects, res.support_plane,
                tuple(getattr(res, "planes", ()) or ()),
            ),  # fmt: skip
            _objects_ply(tmp, cloud, res.objects),
        ]
        _finish_manifest(m, tmp, written)
    return {
        **_filter_counts(res),
        "warnings": warnings,
        "out": str(out_dir),
        "outputs": _final(written, out_dir),
    }


def _segment(
    cloud: Cloud, objects: list[np.ndarray], plane: np.ndarray | None, scfg, seed: int
):
    from .segment import ObjectCloud, decompose_objects_labeled

    if not objects:  # an empty scene: an empty hull set (the caller has warned)
        from .segment import Decomposition

        return [], Decomposition(hulls=[], labels={})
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
    warnings: list[str] | None = None,
    planes: tuple = (),
) -> list[Path]:
    extra: dict[str, Any] = {"method": scfg.method, "skipped": dec.skipped}
    if warnings:
        extra["warnings"] = warnings
    written = [write_hulls(out_dir / hulls_name, dec.hulls, planes, **extra)]
    if preview:
        from .exchange.preview import write_preview

        labels = None
        if cloud.depth_m is not None and objs:
            labels = dec.label_image(objs, cloud.camera.width, cloud.camera.height)
        pts = np.concatenate([o.points_world for o in objs]) if objs else None
        written.append(
            write_preview(
                out_dir / "preview.png", cloud.depth_m, labels, pts, dec.hulls, planes
            )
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
    objects_path: Path,
    out_dir: Path,
    scfg,
    seed: int,
    preview: bool = False,
    require_objects: bool = False,
) -> dict:
    """Stage `segment`: objects.npz -> OUT/hulls.json (+ preview.png) + manifest. An
    objects.npz of an empty scene gives an empty hull set and a warning, unless
    `require_objects`."""
    with output_set(out_dir, merge=True) as tmp:
        cloud, objects, plane = artifacts.read_objects(objects_path)
        planes = artifacts.read_object_planes(objects_path)  # walls, floor, table
        m = _manifest("segment", seed)
        m.add_input("objects", objects_path)
        m.config = {"segment": config_to_dict(scfg)}
        warnings = []
        if not objects:
            exc = NoObjectsError("the objects file holds no object")
            warnings.append(_empty_scene(objects_path, exc, require_objects))
        with m.stage("segment") as rec:
            objs, dec = _segment(cloud, objects, plane, scfg, seed)
            rec.update({"hulls": len(dec.hulls), "skipped": dec.skipped})
            if warnings:
                rec["warnings"] = warnings
        written = _write_hull_outputs(
            tmp, cloud, objs, dec, scfg, preview, warnings=warnings, planes=planes
        )
        _finish_manifest(m, tmp, written)
    return {
        "hulls": _hull_summary(dec.hulls),
        "skipped": dec.skipped,
        "warnings": warnings,
        "out": str(out_dir),
        "outputs": _final(written, out_dir),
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
    require_objects: bool = False,
    write_dir: Path | None = None,
    robot_filter=None,
) -> dict:
    """All stages in memory: frame -> objects.ply, hulls.json, preview.png, manifest.

    `robot_filter` (Cloud -> (Cloud, n removed), e.g. a partial of
    `live.selffilter.remove_robot`) removes the robot's own points after ingest.

    The files go into `write_dir` when given (the caller owns the output set and will
    swap it in as `out_dir`), else into an `output_set(out_dir)` of their own. The
    manifest is written last. An empty scene gives an empty hull set and a warning
    unless `require_objects`.
    """
    if write_dir is None:
        with output_set(out_dir) as tmp:
            return scan_to_hulls(
                inp,
                out_dir,
                icfg,
                fcfg,
                scfg,
                seed,
                preview,
                command,
                objects_ply,
                hulls_name,
                extra_manifest,
                require_objects,
                write_dir=tmp,
                robot_filter=robot_filter,
            )
    m = _manifest(command, seed, inp)
    m.config = {
        "ingest": config_to_dict(icfg),
        "filter": config_to_dict(fcfg),
        "segment": config_to_dict(scfg),
    }
    warnings: list[str] = []
    with m.stage("ingest") as rec:
        cloud = load_frame(inp, icfg)
        rec["points"] = len(cloud.points_world)
        if robot_filter is not None:
            cloud, rec["robot_points_removed"] = robot_filter(cloud)
    n_pts, t_s = len(cloud.points_world), m.stages[-1]["seconds"]
    log.info("ingest: %d points (%.3f s)", n_pts, t_s)
    with m.stage("filter") as rec:
        try:
            res = filter_cloud(cloud, fcfg, np.random.default_rng(seed))
        except NoObjectsError as exc:
            where = inp.cloud or inp.depth
            warnings.append(_empty_scene(where, exc, require_objects))
            res = FilterResult(objects=[], support_plane=None, removed={})
            rec["warnings"] = warnings
        warnings.extend(_plane_warnings(res, inp.cloud or inp.depth))
        rec.update(_filter_counts(res))
    log.info(
        "filter: %d object(s) %s, removed %s (%.3f s)",
        len(res.objects),
        [len(o) for o in res.objects],
        res.removed,
        m.stages[-1]["seconds"],
    )
    with m.stage("segment") as rec:
        objs, dec = _segment(cloud, res.objects, res.support_plane, scfg, seed)
        rec.update({"hulls": len(dec.hulls), "skipped": dec.skipped})
    log.info("segment: %d hull(s) (%.3f s)", len(dec.hulls), m.stages[-1]["seconds"])
    for line in dec.skipped:
        log.info("segment: skipped %s", line)
    wd = write_dir
    written = [_objects_ply(wd, cloud, res.objects)] if objects_ply else []
    written += _write_hull_outputs(
        wd, cloud, objs, dec, scfg, preview, hulls_name, warnings, res.planes
    )
    if extra_manifest:
        m.config.update(extra_manifest)
    _finish_manifest(m, wd, written)
    return {
        "points": len(cloud.points_world),
        **_filter_counts(res),
        "hulls": _hull_summary(dec.hulls),
        "skipped": dec.skipped,
        "warnings": warnings,
        "timings_s": {s["name"]: s["seconds"] for s in m.stages},
        "out": str(out_dir),
        "outputs": _final(written + [wd / "manifest.json"], out_dir),
    }


def run_synth(
    out_dir: Path,
    cfg,
    seed: int,
    frames: int = 1,
    layout: str = "box-bottle",
    layout_camera: bool = True,
) -> dict:
    """`synth`: render a tabletop layout into frame folder(s) with ground truth.

    frames == 1 writes depth.png, color.png, camera.json, scene.json into `out_dir`;
    frames > 1 writes `out_dir/frame_000/`, ... with independent noise and the camera
    jitter of `cfg` (each frame's camera.json holds its own, known pose). `layout` is
    a name of `layouts.LAYOUT_NAMES` ("random" draws the scene and the camera from
    `seed` before the noise); with `layout_camera` the layout's camera replaces
    `cfg.eye_m` / `cfg.target_m`.
    """
    import dataclasses

    from .exchange.camera_json import write_camera
    from .exchange.images import write_color_png, write_depth_png
    from .exchange.scene_json import write_scene
    from .layouts import layout_for
    from .synth import render

    rng = np.random.default_rng(seed)
    lay = layout_for(layout, rng)
    scene = lay.scene
    if layout_camera:
        cfg = dataclasses.replace(cfg, eye_m=lay.eye_m, target_m=lay.target_m)
    written = []
    folders = (
        [out_dir] if frames == 1 else [out_dir / f"frame_{i:03d}" for i in range(frames)]
    )
    from . import progress

    renders = []  # all in memory, then write
    with progress.task("synth", total=len(folders), unit="frame") as bar:
        for _ in folders:
            renders.append(render(scene, cfg, rng))
            bar.update(1)
    for folder, r in zip(folders, renders, strict=True):
        written += [
            write_depth_png(folder / "depth.png", r.depth_raw),
            write_color_png(folder / "color.png", r.color),
            write_camera(folder / "camera.json", r.camera),
            write_scene(folder / "scene.json", scene, r.camera.camera2world, layout),
        ]
    m = Manifest(command="synth", seed=seed)
    m.config = {"synth": config_to_dict(cfg), "frames": frames, "layout": layout}
    _finish_manifest(m, out_dir, [p.relative_to(out_dir) for p in written])
    return {
        "frames": frames,
        "out": str(out_dir),
        "layout": layout,
        "objects": [o.name for o in scene.objects],
        "valid_depth_fraction": [
            round(float(np.mean(r.depth_raw > 0)), 4) for r in renders
        ],
    }
