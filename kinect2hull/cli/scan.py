"""Perception commands: synth, ingest, filter, segment, scan-to-hulls, run."""

from __future__ import annotations

import logging
from pathlib import Path

import click

from .. import pipeline
from ..config import FilterConfig, IngestConfig
from ..errors import ConfigError
from ..exchange.mesh_formats import export_hulls
from ..segment import SegmentConfig
from ..synth import SynthConfig
from . import emit, main, opts_of, seed_option
from .options import config_from_options, config_options

log = logging.getLogger("kinect2hull")

_path_in = click.Path(path_type=Path)
_out = click.option(
    "-o",
    "--out",
    "out",
    type=_path_in,
    required=True,
    help="Output folder (created; existing files of the same name are "
    "replaced only when the stage succeeds).",
)


def _frame_options(f):
    f = click.option("--depth", type=_path_in, help="Depth image (uint16 PNG/TIFF/PGM).")(
        f
    )
    f = click.option("--color", type=_path_in, help="Colour image (PNG/JPEG/PPM).")(f)
    f = click.option("--camera", type=_path_in, help="camera.json (ours or Open3D's).")(f)
    f = click.argument("frame", required=False, type=_path_in)(f)
    return f


def _ingest_cfg(kwargs) -> IngestConfig:
    return config_from_options(IngestConfig, IngestConfig(), kwargs)


def _summary_line(s: dict) -> str:
    return f"wrote {', '.join(Path(p).name for p in s['outputs'])} to {s['out']}"


@main.command("synth")
@_out
@click.option(
    "--frames",
    type=click.IntRange(1, 1000),
    default=1,
    show_default=True,
    help="Number of frames; >1 writes frame_000/... with camera jitter.",
)
@config_options(SynthConfig)
@seed_option
@click.pass_context
def synth_cmd(ctx, out: Path, frames: int, **kwargs):
    """Render a simulated Kinect v1 scan of the box-and-bottle tabletop scene.

    Writes depth.png (uint16 mm), color.png, camera.json and the ground truth
    scene.json (object poses, dimensions and exact meshes) into OUT.
    """
    cfg = config_from_options(SynthConfig, SynthConfig(), kwargs)
    if frames > 1 and cfg.jitter_pos_m == 0 and cfg.jitter_rot_deg == 0:
        cfg = SynthConfig(
            **{**cfg.__dict__, "jitter_pos_m": 0.005, "jitter_rot_deg": 0.5}
        )
    s = pipeline.run_synth(out, cfg, opts_of(ctx).seed, frames)
    emit(
        ctx, s, f"wrote {frames} simulated frame(s) of {', '.join(s['objects'])} to {out}"
    )


@main.command("ingest")
@_frame_options
@_out
@config_options(IngestConfig)
@seed_option
@click.pass_context
def ingest_cmd(ctx, frame, depth, color, camera, out, **kwargs):
    """Read a frame (folder, PLY/PCD cloud, or --depth/--camera) into world-frame points.

    Writes OUT/cloud.npz (points, pixel index, depth image, camera) and cloud.ply.
    """
    inp = pipeline.resolve_frame(frame, depth, color, camera)
    s = pipeline.run_ingest(inp, out, _ingest_cfg(kwargs), opts_of(ctx).seed)
    emit(ctx, s, f"{s['points']} points; " + _summary_line(s))


@main.command("filter")
@click.argument("cloud", type=_path_in)
@_out
@config_options(FilterConfig)
@seed_option
@click.pass_context
def filter_cmd(ctx, cloud, out, **kwargs):
    """Remove spurious points and the support plane; split the rest into objects.

    CLOUD is the cloud.npz written by `ingest`. Writes OUT/objects.npz and objects.ply.
    """
    fcfg = config_from_options(FilterConfig, FilterConfig(), kwargs)
    s = pipeline.run_filter(cloud, out, fcfg, opts_of(ctx).seed)
    emit(ctx, s, f"{s['objects']} object(s) {s['object_points']}; " + _summary_line(s))


@main.command("segment")
@click.argument("objects", type=_path_in)
@_out
@click.option("--preview/--no-preview", default=False, help="Also write preview.png.")
@config_options(SegmentConfig)
@seed_option
@click.pass_context
def segment_cmd(ctx, objects, out, preview, **kwargs):
    """Split each object into convex pieces and write OUT/hulls.json.

    OBJECTS is the objects.npz written by `filter`.
    """
    scfg = config_from_options(SegmentConfig, SegmentConfig(), kwargs)
    s = pipeline.run_segment(objects, out, scfg, opts_of(ctx).seed, preview)
    emit(ctx, s, f"{len(s['hulls'])} hull(s); " + _summary_line(s))


@main.command("scan-to-hulls")
@_frame_options
@_out
@click.option(
    "--preview/--no-preview",
    default=True,
    show_default=True,
    help="Write preview.png (labels on the depth image and a 3-D view).",
)
@config_options(IngestConfig)
@config_options(FilterConfig)
@config_options(SegmentConfig)
@seed_option
@click.pass_context
def scan_to_hulls_cmd(ctx, frame, depth, color, camera, out, preview, **kwargs):
    """Run ingest, filter and segment on one frame: OUT/hulls.json, objects.ply, manifest.

    FRAME is a folder holding depth.png|tif|pgm, camera.json and optionally color.png,
    or a .ply/.pcd cloud (organised PCD keeps its grid).
    """
    inp = pipeline.resolve_frame(frame, depth, color, camera)
    icfg = _ingest_cfg(kwargs)
    fcfg = config_from_options(FilterConfig, FilterConfig(), kwargs)
    scfg = config_from_options(SegmentConfig, SegmentConfig(), kwargs)
    s = pipeline.scan_to_hulls(inp, out, icfg, fcfg, scfg, opts_of(ctx).seed, preview)
    emit(ctx, s, _scan_text(s))


def _scan_text(s: dict) -> str:
    lines = [
        f"{s['objects']} object(s), {len(s['hulls'])} hull(s) "
        f"(ingest {s['timings_s']['ingest']:.3f} s, "
        f"filter {s['timings_s']['filter']:.3f} s, "
        f"segment {s['timings_s']['segment']:.3f} s)"
    ]
    for h in s["hulls"]:
        lines.append(
            f"  {h['id']:>10}  {h['vertices']:3d} vertices  "
            f"{h['volume_m3'] * 1e6:9.1f} cm^3  from {h['n_points']} points"
        )
    names = ", ".join(Path(p).name for p in s["outputs"])
    lines.append(f"results in {s['out']}/ ({names})")
    return "\n".join(lines)


@main.command("run")
@click.argument("recipe", type=_path_in)
@click.option(
    "-o",
    "--out",
    "out",
    type=_path_in,
    default=None,
    help="Output folder (default: the recipe's [output] dir).",
)
@seed_option
@click.pass_context
def run_cmd(ctx, recipe: Path, out: Path | None):
    """Run a TOML pipeline recipe (see pipelines/): scan-to-hulls, exports and, when the
    recipe has a [replay] table and the replay module is installed, the robot replay."""
    from ..recipe import load_recipe

    r = load_recipe(recipe)
    out_dir = out or r.out_dir
    inp = pipeline.resolve_frame(
        r.input.get("frame") or r.input.get("cloud"),
        r.input.get("depth"),
        r.input.get("color"),
        r.input.get("camera"),
    )
    s = pipeline.scan_to_hulls(
        inp,
        out_dir,
        r.ingest,
        r.filter,
        r.segment,
        opts_of(ctx).seed,
        r.preview,
        command=f"run {recipe}",
    )
    s["exports"] = []
    for fmt in r.formats:
        s["exports"].append(str(export_hulls(out_dir / "hulls.json", fmt, out_dir)))
    text = _scan_text(s) + "".join(f"\n  exported {p}" for p in s["exports"])
    if "replay" in r.extra:
        s["replay"] = _replay(r.extra["replay"], out_dir, opts_of(ctx).seed, recipe)
        text += "\n" + _replay_text(s["replay"], out_dir / "replay")
    emit(ctx, s, text)


_REPLAY_KEYS = ("demo", "controllers", "gifs")


def _replay(table: dict, out_dir: Path, seed: int, recipe: Path) -> dict:
    """The recipe's [replay] table: the robot replay on the hulls just written."""
    if not isinstance(table, dict) or set(table) - set(_REPLAY_KEYS):
        bad = sorted(set(table) - set(_REPLAY_KEYS)) if isinstance(table, dict) else table
        raise ConfigError(
            f"{recipe} [replay]: unknown key(s) {bad}; valid: {', '.join(_REPLAY_KEYS)}"
        )
    from ..replay_stage import run_replay

    kw = {k: table[k] for k in ("demo", "gifs") if k in table}
    if "controllers" in table:
        kw["controllers"] = tuple(table["controllers"])
    log.info("replay: %s", ", ".join(kw.get("controllers", ("all controllers",))))
    return run_replay(out_dir / "hulls.json", out_dir / "replay", seed=seed, **kw)


def _replay_text(rep: dict, where: Path) -> str:
    def num(v, fmt: str, none: str) -> str:
        return none if v is None else format(v, fmt)

    lines = [
        f"replay of the JACO demo in {where}/ (replay.png, metrics.json, "
        "<controller>/trajectory.csv):"
    ]
    for name, m in rep.get("controllers", {}).items():
        lines.append(
            f"  {name:>13}: {m.get('penetrations')} penetrations, min clearance "
            f"{num(m.get('min_clearance_m'), '.4f', '-')} m, contour "
            f"{num(m.get('completion_time_s'), '.1f', 'not completed')}"
            f"{' s' if m.get('completion_time_s') is not None else ''}, tangential speed "
            f"retention {num(m.get('tangential_speed_retention'), '.3f', '-')}, "
            f"oscillation {num(m.get('oscillation_per_s'), '.2f', '-')}/s"
        )
    return "\n".join(lines)
