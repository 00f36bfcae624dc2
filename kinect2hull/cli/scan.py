"""Perception commands: synth, ingest, filter, segment, scan-to-hulls, run."""

from __future__ import annotations

import logging
from pathlib import Path

import click

from .. import pipeline
from ..config import FilterConfig, IngestConfig
from ..errors import ConfigError
from ..exchange.atomic import output_set
from ..exchange.mesh_formats import export_hulls
from ..layouts import LAYOUT_NAMES
from ..segment import SegmentConfig
from ..synth import SynthConfig
from . import emit, main, opts_of, seed_option
from .bag import bag_options, pop_bag_options
from .options import config_from_options, config_options, given_options

log = logging.getLogger("kinect2hull")

_path_in = click.Path(path_type=Path)
_out = click.option(
    "-o",
    "--out",
    "out",
    type=_path_in,
    required=True,
    help="Output folder (created; its previous result is replaced as a whole, and "
    "only when the command succeeds).",
)
_require_objects = click.option(
    "--require-objects",
    is_flag=True,
    help="Fail (exit 1) on an empty scene instead of writing an empty hull set.",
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
@click.option(
    "--layout",
    type=click.Choice(LAYOUT_NAMES),
    default="box-bottle",
    show_default=True,
    help="Tabletop layout: a named test scene, or 'random' (1-5 objects in JACO's "
    "reach, camera on a ring 0.9-1.6 m away, all drawn from --seed). The layout's "
    "camera is used unless --eye-m/--target-m are given.",
)
@config_options(SynthConfig)
@seed_option
@click.pass_context
def synth_cmd(ctx, out: Path, frames: int, layout: str, **kwargs):
    """Render a simulated Kinect v1 scan of a tabletop layout (default: the
    box-and-bottle scene).

    Writes depth.png (uint16 mm), color.png, camera.json and the ground truth
    scene.json (object poses, dimensions, exact meshes and volumes, parts and their
    contacts, table, floor and other surfaces) into OUT.
    """
    own_camera = any(
        kwargs.get(f"SynthConfig__{k}") is not None for k in ("eye_m", "target_m")
    )
    given = given_options(SynthConfig, kwargs)
    cfg = config_from_options(SynthConfig, SynthConfig(), kwargs)
    # sequences jitter the camera by default; an explicit value (0 too) is honoured
    if frames > 1 and not given & {"jitter_pos_m", "jitter_rot_deg"}:
        cfg = SynthConfig(
            **{**cfg.__dict__, "jitter_pos_m": 0.005, "jitter_rot_deg": 0.5}
        )
    s = pipeline.run_synth(
        out, cfg, opts_of(ctx).seed, frames, layout, layout_camera=not own_camera
    )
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
@_require_objects
@config_options(FilterConfig)
@seed_option
@click.pass_context
def filter_cmd(ctx, cloud, out, require_objects, **kwargs):
    """Remove spurious points and the support plane; split the rest into objects.

    CLOUD is the cloud.npz written by `ingest`. Writes OUT/objects.npz and objects.ply.
    """
    fcfg = config_from_options(FilterConfig, FilterConfig(), kwargs)
    s = pipeline.run_filter(cloud, out, fcfg, opts_of(ctx).seed, require_objects)
    emit(ctx, s, f"{s['objects']} object(s) {s['object_points']}; " + _summary_line(s))


@main.command("segment")
@click.argument("objects", type=_path_in)
@_out
@click.option("--preview/--no-preview", default=False, help="Also write preview.png.")
@_require_objects
@config_options(SegmentConfig)
@seed_option
@click.pass_context
def segment_cmd(ctx, objects, out, preview, require_objects, **kwargs):
    """Split each object into convex pieces and write OUT/hulls.json.

    OBJECTS is the objects.npz written by `filter`.
    """
    scfg = config_from_options(SegmentConfig, SegmentConfig(), kwargs)
    s = pipeline.run_segment(
        objects, out, scfg, opts_of(ctx).seed, preview, require_objects
    )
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
@_require_objects
@click.option("--robot", type=click.Choice(("jaco", "ur5")), default=None,
              help="Remove this robot's own pixels (needs --q).")  # fmt: skip
@click.option("--q", "robot_q", default=None, metavar="Q1,...,Q6",
              help="Joint values (rad) of --robot in this frame.")  # fmt: skip
@click.option("--robot-base", "robot_base", default=None, metavar="X,Y,Z",
              help="--robot base position in the world frame (m).")  # fmt: skip
@click.option("--robot-padding-m", type=float, default=0.01, show_default=True,
              help="Self-filter padding added to the robot's link capsules.")  # fmt: skip
@bag_options(with_selector=True)
@config_options(IngestConfig)
@config_options(FilterConfig)
@config_options(SegmentConfig)
@seed_option
@click.pass_context
def scan_to_hulls_cmd(
    ctx, frame, depth, color, camera, out, preview, require_objects, robot, robot_q,
    robot_base, robot_padding_m, **kwargs
):  # fmt: skip
    """Run ingest, filter and segment on one frame: OUT/hulls.json, objects.ply, manifest.

    FRAME is a folder holding depth.png|tif|pgm, camera.json and optionally color.png,
    or a .ply/.pcd cloud (organised PCD keeps its grid), or a ROS bag (.bag, .mcap,
    .db3 or a ROS 2 bag folder) with --topic and --index or --time.
    """
    bag = pop_bag_options(frame, kwargs)
    if bag is not None:
        from ..bag_stage import scan_bag

        if depth or color or camera:
            raise ConfigError("--depth/--color/--camera: not with a ROS bag input")

        s = scan_bag(
            frame, bag[0], out, _ingest_cfg(kwargs),
            config_from_options(FilterConfig, FilterConfig(), kwargs),
            config_from_options(SegmentConfig, SegmentConfig(), kwargs),
            opts_of(ctx).seed, index=bag[1], time_s=bag[2], preview=preview,
            require_objects=require_objects,
        )  # fmt: skip
        return emit(ctx, s, _scan_text(s))
    inp = pipeline.resolve_frame(frame, depth, color, camera)
    icfg = _ingest_cfg(kwargs)
    fcfg = config_from_options(FilterConfig, FilterConfig(), kwargs)
    scfg = config_from_options(SegmentConfig, SegmentConfig(), kwargs)
    s = pipeline.scan_to_hulls(
        inp,
        out,
        icfg,
        fcfg,
        scfg,
        opts_of(ctx).seed,
        preview,
        require_objects=require_objects,
        robot_filter=_robot_filter(robot, robot_q, robot_base, robot_padding_m),
        extra_manifest=None if robot is None else {"robot_filter": {
            "robot": robot, "q": robot_q, "base": robot_base,
            "padding_m": robot_padding_m, "scale": 1.0}},
    )  # fmt: skip
    emit(ctx, s, _scan_text(s))


def _robot_filter(robot, q_text, base_text, padding_m):
    """The self-filter of `scan-to-hulls --robot` (None without --robot)."""
    if robot is None:
        if q_text or base_text:
            raise ConfigError("--q/--robot-base: only meaningful with --robot")
        return None
    import functools

    import numpy as np

    from ..live.selffilter import RobotInView, SelfFilterConfig, remove_robot
    from ..validate import parse_floats

    if not q_text:
        raise ConfigError(f"--q: joint values are required with --robot {robot}")
    base = None
    if base_text:
        base = np.eye(4)
        base[:3, 3] = parse_floats(base_text, 3, "--robot-base")
    rv = RobotInView.named(robot, base)
    q = parse_floats(q_text, rv.model.n_joints, "--q")
    cfg = SelfFilterConfig(padding_m=padding_m)
    return functools.partial(remove_robot, robot=rv, q=np.array(q), cfg=cfg)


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
@_require_objects
@seed_option
@click.pass_context
def run_cmd(ctx, recipe: Path, out: Path | None, require_objects: bool):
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
    # one output set: hulls, exports and the replay swapped in together
    with output_set(out_dir) as tmp:
        s = pipeline.scan_to_hulls(
            inp,
            out_dir,
            r.ingest,
            r.filter,
            r.segment,
            opts_of(ctx).seed,
            r.preview,
            command=f"run {recipe}",
            require_objects=require_objects,
            write_dir=tmp,
        )
        s["exports"] = [
            str(out_dir / export_hulls(tmp / "hulls.json", fmt, tmp).name)
            for fmt in r.formats
        ]
        if "replay" in r.extra:
            s["replay"] = _replay(
                r.extra["replay"], tmp, opts_of(ctx).seed, recipe, final_dir=out_dir
            )
    text = _scan_text(s) + "".join(f"\n  exported {p}" for p in s["exports"])
    if "replay" in s:
        s["replay"] = _retarget(s["replay"], tmp, out_dir)
        text += "\n" + _replay_text(s["replay"], out_dir / "replay")
    emit(ctx, s, text)


def _retarget(obj, tmp: Path, out_dir: Path):
    """Paths into the output set's temporary folder, as they are after the swap."""
    if isinstance(obj, dict):
        return {k: _retarget(v, tmp, out_dir) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_retarget(v, tmp, out_dir) for v in obj]
    if isinstance(obj, str) and obj.startswith(str(tmp)):
        return str(out_dir) + obj[len(str(tmp)) :]
    return obj


_REPLAY_KEYS = ("demo", "controllers", "gifs")


def _replay(
    table: dict, out_dir: Path, seed: int, recipe: Path, final_dir: Path | None = None
) -> dict:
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
    label = None if final_dir is None else final_dir / "hulls.json"
    return run_replay(
        out_dir / "hulls.json", out_dir / "replay", seed=seed, label=label, **kw
    )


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
