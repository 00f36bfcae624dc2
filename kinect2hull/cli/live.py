"""`kinect2hull live SOURCE [--publish tcp://127.0.0.1:5556] [--out DIR]`."""

from __future__ import annotations

import click

from . import emit, main, opts_of

_SCENARIOS = ("box-bottle-moving", "box-bottle-static")  # live.scene.SCENARIOS


@main.command("live")
@click.argument("source", required=False)
@click.option("--synthetic", type=click.Choice(_SCENARIOS), default=None,
              help="Synthetic live scene instead of SOURCE.")  # fmt: skip
@click.option("--robot", type=click.Choice(("jaco", "ur5")), default=None,
              help="Robot in view: its pixels are removed (self-filter).")  # fmt: skip
@click.option("--q", "q_text", default=None, metavar="Q1,...,Q6",
              help="Fixed joint values (rad) when the source has no joint states "
                   "(synthetic default: the robot's home).")  # fmt: skip
@click.option("--robot-base", "base_text", default=None, metavar="X,Y,Z",
              help="Robot base position in the world frame (m).")  # fmt: skip
@click.option("--padding-m", type=float, default=0.01, show_default=True,
              help="Self-filter padding (MoveIt's default).")  # fmt: skip
@click.option("--scale", type=float, default=1.0, show_default=True,
              help="Self-filter scale (MoveIt's default).")  # fmt: skip
@click.option("--rate", type=float, default=1.0, show_default=True,
              help="Playback speed of recordings (2 = twice real time, 0 = no "
                   "waiting).")  # fmt: skip
@click.option("--fps", type=float, default=30.0, show_default=True,
              help="Frame rate of synthetic scenes and of recordings without "
                   "timestamps.")  # fmt: skip
@click.option("--duration", "duration_s", type=float, default=10.0, show_default=True,
              help="Seconds of synthetic stream.")  # fmt: skip
@click.option("--frames", "max_frames", type=int, default=None,
              help="Stop after this many frames.")  # fmt: skip
@click.option("--camera", "camera_json", type=click.Path(dir_okay=False), default=None,
              help="camera.json overriding intrinsics and pose.")  # fmt: skip
@click.option("--publish", default=None, metavar="tcp://127.0.0.1:PORT",
              help="Publish every hull set over ZeroMQ (loopback only).")  # fmt: skip
@click.option("--out", "out_dir", type=click.Path(file_okay=False), default=None,
              help="Record what was published (stream.k2hs, frames.csv, hulls.json, "
                   "summary.json).")  # fmt: skip
@click.option("--inline", is_flag=True,
              help="One process, stage after stage (no pipelining).")  # fmt: skip
@click.option("--prerender", is_flag=True,
              help="Synthetic: render all frames, then play them.")  # fmt: skip
@click.pass_context
def live_cmd(ctx, source, synthetic, robot, q_text, base_text, padding_m, scale, rate,
             fps, duration_s, max_frames, camera_json, publish, out_dir, inline,
             prerender):  # fmt: skip
    """Depth stream -> robot self-filter -> incremental hulls -> ZeroMQ, at camera rate.

    SOURCE is a recorded sequence folder (frame folders, numbered pairs or TUM; played
    at its timestamps) or camera:KIND with KIND one of realsense, kinect1,
    azure-kinect, o3d-realsense (each needs its library). Or give --synthetic NAME.
    """
    from ..errors import ConfigError
    from ..live.pipeline import LiveConfig
    from ..live.run import SourceSpec, run_live
    from ..live.selffilter import SelfFilterConfig
    from ..validate import parse_floats

    if (source is None) == (synthetic is None):
        raise ConfigError("live: give a SOURCE or --synthetic NAME (one of them)")
    if source is not None and source.startswith("camera:"):
        kind, path = "camera", source.split(":", 1)[1]
    elif source is not None:
        kind, path = "recorded", source
    else:
        kind, path = "synthetic", None
    if prerender and kind != "synthetic":
        raise ConfigError("--prerender: only with --synthetic")
    q = parse_floats(q_text, 6, "--q") if q_text else None
    if q is not None and robot is None:
        raise ConfigError("--q: only meaningful with --robot")
    base = parse_floats(base_text, 3, "--robot-base") if base_text else None
    seed = opts_of(ctx).seed
    spec = SourceSpec(kind=kind, path=path, scenario=synthetic or "box-bottle-moving",
                      rate=rate, fps=fps, duration_s=duration_s, max_frames=max_frames,
                      q=q, robot=robot, base_xyz=base, camera_json=camera_json,
                      seed=seed, prerender=prerender)  # fmt: skip
    cfg = LiveConfig(selffilter=SelfFilterConfig(padding_m=padding_m, scale=scale),
                     seed=seed)  # fmt: skip
    summary = run_live(spec, cfg, publish=publish, out_dir=out_dir,
                       processes=not inline)  # fmt: skip
    if summary["errors"]:
        raise click.ClickException("; ".join(summary["errors"])[:400])
    lat = summary["latency_median_ms"]
    human = (
        f"{summary['published']} hull sets published from {summary['frames_in']} "
        f"frames ({summary['dropped']} dropped: {summary['dropped_late']} late, "
        f"{summary['dropped_segment_busy']} while segmenting); "
        f"{summary['fps'] or 0:.1f} frames/s, latency median "
        f"{lat if lat is not None else float('nan'):.1f} ms, p99 "
        f"{summary['latency_p99_ms'] or float('nan'):.1f} ms"
        + (f"; recorded in {out_dir}/" if out_dir else "")
    )
    emit(ctx, summary, human)
