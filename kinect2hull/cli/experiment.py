"""`kinect2hull experiment ur5 -o OUT [--trials N] [--seed S]`."""

from __future__ import annotations

import time

import click

from . import emit, main, opts_of, seed_option

_TASKS = ("ur5",)


class _ControllerChoice(click.Choice):
    """click.Choice of `sim.experiment.CONTROLLER_NAMES`, read when first needed (the
    module loads the robot models; `kinect2hull --help` must not)."""

    def __init__(self) -> None:
        super().__init__((), case_sensitive=True)

    @property
    def choices(self):
        from ..sim.experiment import CONTROLLER_NAMES

        return tuple(CONTROLLER_NAMES)

    @choices.setter
    def choices(self, _value) -> None:  # click.Choice.__init__ assigns it
        pass


@main.command("experiment")
@click.argument("task", type=click.Choice(_TASKS))
@click.option(
    "-o",
    "--out",
    "out_dir",
    required=True,
    type=click.Path(file_okay=False),
    help="Output folder (results.json/.md, trials.json, plots).",
)
@click.option(
    "--trials",
    type=click.IntRange(min=1),
    default=None,
    metavar="N",
    help="Seeded trials per controller (default 30).",
)
@click.option(
    "--controller",
    "controllers",
    multiple=True,
    type=_ControllerChoice(),
    help="Only these controllers (repeatable; default: all five).",
)
@click.option("--no-plots", is_flag=True, help="Skip the PNG plots.")
@seed_option
@click.pass_context
def experiment_cmd(ctx, task, out_dir, trials, controllers, no_plots):
    """The thesis's chapter-3 comparison with simulated operators on the UR5: sliding
    options vs spring-damper vs servo (completion time, collisions, limit
    violations, stalls, oscillation, path length)."""
    from ..exchange.experiment_outputs import write_experiment
    from ..sim import experiment as ex

    defaults = ex.ExperimentConfig()
    n = defaults.trials if trials is None else trials  # >= 1: click.IntRange
    names = tuple(controllers) if controllers else defaults.controllers
    cfg = ex.ExperimentConfig(trials=n, seed=opts_of(ctx).seed, controllers=names)
    t0 = time.perf_counter()
    result = ex.run_experiment(cfg)
    result.summary["runtime_s"] = round(time.perf_counter() - t0, 2)
    write_experiment(out_dir, result, plots=not no_plots)
    summary = dict(result.summary, out=str(out_dir))
    lines = [
        f"{'controller':<18} {'done':>6} {'t_med_s':>8} {'coll':>5} {'viol':>5} "
        f"{'stalls':>6} {'osc/s':>6}"
    ]
    for name, a in result.summary["controllers"].items():
        tm = a["completion_time_s_median"]
        lines.append(
            f"{name:<18} {a['completed']:>3}/{a['trials']:<2} "
            f"{(f'{tm:.2f}' if tm is not None else '-'):>8} {a['collisions']:>5} "
            f"{a['limit_violations']:>5} {a['stalls']:>6} "
            f"{a['oscillation_per_s_median']:>6.2f}"
        )
    lines.append(f"runtime {result.summary['runtime_s']:.1f} s; results in {out_dir}/")
    emit(ctx, summary, "\n".join(lines))
