"""`kinect2hull replay HULLS --demo box-bottle -o OUT [--controller ...]`."""

from __future__ import annotations

import click

from . import emit, main, opts_of

_CHOICES = ("all", "sliding", "spring-damper", "servo")


@main.command("replay")
@click.argument("hulls", type=click.Path(dir_okay=False))
@click.option(
    "--demo", default="box-bottle", show_default=True, help="Scripted demo to replay."
)
@click.option("-o", "--out", "out_dir", required=True, type=click.Path(file_okay=False),
              help="Output folder.")  # fmt: skip
@click.option("--controller", type=click.Choice(_CHOICES), default="all",
              show_default=True, help="Controller(s) to replay.")  # fmt: skip
@click.option(
    "--short", is_flag=True, help="Only the first object's contour (quick check)."
)
@click.option("--tilt-cone-deg", type=click.FloatRange(0.0, 89.0), default=None,
              help="Largest tilt of the hand from straight down that reachability "
                   "may use (default 25).")  # fmt: skip
@click.option("--hand", type=click.Choice(("closed", "envelope")), default=None,
              help="Closed hand (default) or every finger state's envelope.")  # fmt: skip
@click.option("--gif/--no-gif", default=True, show_default=True,
              help="Write sliding/arm.gif (the slowest output).")  # fmt: skip
@click.pass_context
def replay_cmd(ctx, hulls, demo, out_dir, controller, short, tilt_cone_deg, hand,
               gif):  # fmt: skip
    """Replay the contour-following demo on a hull set with the simulated JACO."""
    import dataclasses

    from ..replay_stage import run_replay
    from ..sim.replay import ReplayConfig

    names = (
        ("sliding", "spring-damper", "servo") if controller == "all" else (controller,)
    )
    phases = "first" if short else "full"
    cfg = ReplayConfig()
    if tilt_cone_deg is not None:
        cfg = dataclasses.replace(
            cfg, reach=dataclasses.replace(cfg.reach, tilt_cone_deg=tilt_cone_deg)
        )
    if hand is not None:
        cfg = dataclasses.replace(cfg, tool=dataclasses.replace(cfg.tool, hand=hand))
    summary = run_replay(hulls, out_dir, demo=demo, controllers=names,
                         seed=opts_of(ctx).seed, phases=phases, cfg=cfg,
                         gifs="sliding" if gif else "none")  # fmt: skip
    lines = [f"{'controller':<14} {'pen':>4} {'start_m':>8} {'min_clear_m':>11} "
             f"{'followed':>8} {'err_mm':>6} {'complete_s':>10}  status"]  # fmt: skip
    for n, m in summary["controllers"].items():
        ct = m["completion_time_s"]
        fol = m["fraction_of_contour_followed"]
        err = m["contour_error_median_m"]
        lines.append(
            f"{n:<14} {m['penetrations']:>4} {m['start_clearance_m']:>8.4f} "
            f"{m['min_clearance_m']:>11.4f} "
            f"{(f'{fol:.3f}' if fol is not None else '-'):>8} "
            f"{(f'{err * 1e3:.1f}' if err is not None else '-'):>6} "
            f"{(f'{ct:.2f}' if ct is not None else '-'):>10}  {m['status']} "
            f"({m['contours_completed']}/{m['contours_attempted']} contours)"
        )
    if summary["skipped"]:
        total = sum(s["arc_m"] for s in summary["skipped"])
        lines.append(f"{len(summary['skipped'])} arc(s), {total:.2f} m of contour not "
                     "followed (reasons on stderr and in metrics.json)")  # fmt: skip
    lines.append(
        f"results in {summary['out']}/ (metrics.json, replay.png, */trajectory.csv)"
    )
    emit(ctx, summary, "\n".join(lines))
