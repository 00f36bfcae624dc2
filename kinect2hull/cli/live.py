"""`kinect2hull live SOURCE [--publish tcp://127.0.0.1:5556] [--out DIR]`."""

from __future__ import annotations

import click

from . import emit, main, opts_of

_SCENARIOS = ("box-bottle-moving", "box-bottle-static")  # live.scene.SCENARIOS
_CONTROLLERS = ("sliding", "spring-damper", "servo")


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
@click.option("--self-filter", "sf_geometry", type=click.Choice(("capsules", "meshes")),
              default="capsules", show_default=True,
              help="Self-filter geometry: the link capsules, or the URDF link meshes "
                   "(padded bounding polytopes; robots with URDF meshes).")  # fmt: skip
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
@click.option("--replay", "replay_ctl", type=click.Choice(_CONTROLLERS), default=None,
              help="Closed loop in simulation (--synthetic, --robot jaco): this "
                   "controller at 100 Hz on the live hulls; needs -o.")  # fmt: skip
@click.option("-o", "replay_out", type=click.Path(file_okay=False), default=None,
              help="Closed-loop output folder (trajectory.csv, metrics.json, "
                   "replay.png, arm.gif + arm_gif.json).")  # fmt: skip
@click.option("--no-gif", is_flag=True,
              help="Closed loop: no arm GIF (the slowest output).")  # fmt: skip
@click.option("--latency-ms", type=float, default=100.0, show_default=True,
              help="Closed loop: frame -> hulls latency in simulated time.")  # fmt: skip
@click.option("--max-time", "max_time_s", type=float, default=None,
              help="Closed loop: stop after this much simulated time (s).")  # fmt: skip
@click.option("--short", is_flag=True,
              help="Closed loop: only the first contour.")  # fmt: skip
@click.pass_context
def live_cmd(ctx, source, synthetic, robot, q_text, base_text, padding_m, scale,
             sf_geometry, rate,
             fps, duration_s, max_frames, camera_json, publish, out_dir, inline,
             prerender, replay_ctl, replay_out, no_gif, latency_ms, max_time_s,
             short):  # fmt: skip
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

    if replay_ctl is not None or replay_out is not None:
        return _closed_loop(ctx, synthetic, robot, replay_ctl, replay_out, padding_m,
                            scale, fps, latency_ms, max_time_s, short,
                            gif=not no_gif, geometry=sf_geometry)  # fmt: skip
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
    sf = SelfFilterConfig(padding_m=padding_m, scale=scale, geometry=sf_geometry)
    cfg = LiveConfig(selffilter=sf, seed=seed)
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


def _closed_loop(ctx, synthetic, robot, controller, out, padding_m, scale, fps,
                 latency_ms, max_time_s, short, gif=True,
                 geometry="capsules"):  # fmt: skip
    from ..errors import ConfigError

    if controller is None or out is None:
        raise ConfigError("--replay CONTROLLER and -o OUT go together")
    if synthetic is None or robot != "jaco":
        raise ConfigError("--replay: only with --synthetic NAME --robot jaco")
    from ..live.closed_loop import CLOSED_FINGERS_RAD, ClosedLoopConfig, run_closed_loop
    from ..live.pipeline import LiveConfig
    from ..live.record import write_closed_loop
    from ..live.scene import LiveSceneConfig
    from ..live.selffilter import SelfFilterConfig

    seed = opts_of(ctx).seed
    scene = LiveSceneConfig(scenario=synthetic, fingers_rad=CLOSED_FINGERS_RAD)
    cfg = ClosedLoopConfig(controller=controller, fps=fps, latency_s=latency_ms / 1e3,
                           max_time_s=max_time_s, phases="first" if short else "full",
                           scene=scene)  # fmt: skip
    sf = SelfFilterConfig(padding_m=padding_m, scale=scale, geometry=geometry,
                          fingers_rad=CLOSED_FINGERS_RAD)  # fmt: skip
    live_cfg = LiveConfig(selffilter=sf, seed=seed)
    run = run_closed_loop(cfg, live_cfg, seed)
    written = write_closed_loop(out, run, gif=gif)
    m = run.metrics
    emit(ctx, {**m, "outputs": [str(p) for p in written]},
         f"{m['controller']}: {m['closed_loop_penetrations']} penetrations (objects "
         f"{m['object_penetration_cycles']}, table {m['table_penetration_cycles']} "
         f"cycles), min clearance {m['min_true_clearance_m']} m, "
         f"{m['arm_phantoms']} arm phantoms over {m['published_sets']} hull sets, "
         f"{m['simulated_s']:.1f} s simulated; results in {out}/")  # fmt: skip
