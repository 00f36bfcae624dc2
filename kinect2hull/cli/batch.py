"""`kinect2hull batch`: hulls for every frame of a recorded sequence."""

from __future__ import annotations

import logging
from pathlib import Path

import click

from ..batch import ENGINES, BatchConfig, run_batch
from ..config import FilterConfig, IngestConfig
from ..errors import ConfigError, DataError
from ..segment import SegmentConfig
from . import emit, main, opts_of, seed_option
from .bag import bag_options, pop_bag_options
from .options import config_from_options, config_options

log = logging.getLogger("kinect2hull")


def _frame_line(done: int, total: int, r: dict) -> None:
    """-v: one log line per finished frame (the progress bar is the default view)."""
    status = r.get("status", "")
    extra = f" ({r['error']})" if status == "failed" else ""
    secs = f" {r['seconds']:.2f} s" if isinstance(r.get("seconds"), float) else ""
    log.info("%d/%d %s: %s%s%s", done, total, r.get("frame_id", ""), status, secs, extra)


def _table(summary: dict) -> str:
    lines = [
        f"{'frame':>20}  {'status':>7}  {'objects':>7}  {'hulls':>5}  {'seconds':>7}"
    ]
    for r in summary["frames"]:
        lines.append(
            f"{r['frame_id']:>20}  {r['status']:>7}  {r.get('objects', ''):>7}  "
            f"{r.get('hulls', ''):>5}  {r.get('seconds', ''):>7}"
            + (f"  {r['error']}" if r.get("error") else "")
        )
    lines.append(
        f"{summary['n_ok']} ok, {summary['n_cached']} cached, {summary['n_failed']} "
        f"failed of {summary['n_frames']}; {summary['n_tracks']} object track(s); "
        f"{summary['wall_s']:.1f} s"
    )
    return "\n".join(lines)


@main.command("batch")
@click.argument("input_dir", metavar="INPUT", type=click.Path(path_type=Path))
@click.option(
    "-o",
    "--out",
    "out",
    type=click.Path(path_type=Path),
    required=True,
    help="Output folder: frames/<frame-id>/hulls.json + manifest, summary.json.",
)
@click.option(
    "--workers",
    type=click.IntRange(1, 256),
    default=BatchConfig.workers,
    show_default=True,
    help="Worker processes (local pool or LocalCluster).",
)
@click.option(
    "--engine",
    type=click.Choice(ENGINES),
    default=BatchConfig.engine,
    show_default=True,
    help="Local process pool or Dask.",
)
@click.option(
    "--scheduler",
    default=None,
    metavar="tcp://HOST:PORT",
    help="Dask scheduler of an existing cluster (default: start a LocalCluster).",
)
@click.option("--force", is_flag=True, help="Recompute frames that already have results.")
@click.option("--fail-fast", is_flag=True, help="Stop at the first failed frame.")
@click.option("--robot", type=click.Choice(("jaco", "ur5")), default=None,
              help="Remove this robot's own pixels from every frame, at the frame's "
                   "joint state from INPUT/joint_states.csv.")  # fmt: skip
@click.option("--robot-base", "robot_base", default=None, metavar="X,Y,Z",
              help="--robot base position in the world frame (m).")  # fmt: skip
@click.option("--robot-padding-m", type=float, default=0.01, show_default=True,
              help="Self-filter padding added to the robot's link capsules.")  # fmt: skip
@click.option("--joint-states", "joint_states", default=None,
              type=click.Path(dir_okay=False, path_type=Path),
              help="Joint-state file (default INPUT/joint_states.csv): header "
                   "t,q1,...,qn (s, rad) or frame_id,q1,...,qn.")  # fmt: skip
@click.option("--fps", type=float, default=30.0, show_default=True,
              help="Frame rate giving frame times for a t column (sequences "
                   "without timestamps; TUM frames have their own).")  # fmt: skip
@bag_options(with_selector=False)
@config_options(IngestConfig)
@config_options(FilterConfig)
@config_options(SegmentConfig)
@seed_option
@click.pass_context
def batch_cmd(
    ctx, input_dir, out, workers, engine, scheduler, force, fail_fast, robot,
    robot_base, robot_padding_m, joint_states, fps, **kwargs
):  # fmt: skip
    """Convex hulls for every frame of a recorded depth sequence.

    INPUT is a folder of frame folders, numbered depth/colour images with one
    camera.json, or a TUM RGB-D sequence (depth.txt/rgb.txt or an associations file;
    depth scale 5000). Finished frames (same inputs, config and version) are skipped
    unless --force; a bad frame is recorded as failed and the rest go on. Object ids are
    kept stable across frames. Exit code 1 when any frame failed.

    INPUT may be a ROS bag (.bag, .mcap, .db3 or a ROS 2 bag folder) with --topic:
    its frames are written to OUT/bag_frames/ and processed as a frame sequence.

    With --robot, each frame's joint state (a joint_states.csv row, by frame id or
    interpolated at the frame's time) removes the arm's pixels before filtering, as
    scan-to-hulls --robot --q does; a frame without one fails.
    """
    bag = pop_bag_options(input_dir, kwargs)
    rcfg = _batch_robot(robot, robot_base, robot_padding_m, joint_states, fps)
    if rcfg is not None and bag is not None:
        raise ConfigError("--robot: not with a ROS bag input (give a frame sequence "
                          "with a joint_states.csv)")  # fmt: skip
    icfg = config_from_options(IngestConfig, IngestConfig(), kwargs)
    fcfg = config_from_options(FilterConfig, FilterConfig(), kwargs)
    scfg = config_from_options(SegmentConfig, SegmentConfig(), kwargs)
    bcfg = BatchConfig(
        workers=workers,
        engine=engine,
        scheduler=scheduler,
        force=force,
        fail_fast=fail_fast,
    )
    opts = opts_of(ctx)
    if bag is not None:
        from ..bag_stage import batch_bag

        summary = batch_bag(
            input_dir, bag[0], out, icfg, fcfg, scfg, opts.seed, bcfg, _frame_line
        )
    else:
        summary = run_batch(
            input_dir, out, icfg, fcfg, scfg, opts.seed, bcfg, progress=_frame_line,
            robot=rcfg,
        )  # fmt: skip
    if not opts.quiet and not opts.json:  # the table is for people
        click.echo(_table(summary), err=True)
    emit(ctx, summary, f"summary in {out / 'summary.json'}")
    if summary["n_failed"]:
        first = next(r for r in summary["frames"] if r["status"] == "failed")
        raise DataError(
            f"{summary['n_failed']} of {summary['n_frames']} frame(s) failed "
            f"(first: {first['frame_id']}: {first['error']}); see "
            f"{out / 'summary.json'}"
        )


def _batch_robot(robot, base_text, padding_m, joint_states, fps):
    """The `--robot` options as a BatchRobot (None without --robot)."""
    if robot is None:
        if base_text or joint_states:
            raise ConfigError("--robot-base/--joint-states: only meaningful with --robot")
        return None
    from ..batch_robot import BatchRobot
    from ..validate import parse_floats

    base = tuple(parse_floats(base_text, 3, "--robot-base")) if base_text else None
    js = str(joint_states) if joint_states else None
    return BatchRobot(
        robot=robot, base_xyz=base, padding_m=padding_m, joint_states=js, fps=fps
    )
