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
@click.pass_context
def replay_cmd(ctx, hulls, demo, out_dir, controller, short):
    """Replay the contour-following demo on a hull set with the simulated JACO."""
    from ..replay_stage import run_replay

    names = (
        ("sliding", "spring-damper", "servo") if controller == "all" else (controller,)
    )
    phases = "first" if short else "full"
    summary = run_replay(hulls, out_dir, demo=demo, controllers=names,
                         seed=opts_of(ctx).seed, phases=phases)  # fmt: skip
    lines = [f"{'controller':<14} {'pen':>4} {'min_clear_m':>11} {'tan_ret':>8} "
             f"{'complete_s':>10} {'osc/s':>6}"]  # fmt: skip
    for n, m in summary["controllers"].items():
        ret = m["tangential_speed_retention"]
        ct = m["completion_time_s"]
        lines.append(
            f"{n:<14} {m['penetrations']:>4} {m['min_clearance_m']:>11.4f} "
            f"{(f'{ret:.3f}' if ret is not None else '-'):>8} "
            f"{(f'{ct:.2f}' if ct is not None else 'stalled'):>10} "
            f"{m['oscillation_per_s']:>6.2f}"
        )
    for s in summary["skipped"]:
        lines.append(f"skipped object {s['object']}: {s['reason']}")
    lines.append(
        f"results in {summary['out']}/ (metrics.json, replay.png, */trajectory.csv)"
    )
    emit(ctx, summary, "\n".join(lines))
