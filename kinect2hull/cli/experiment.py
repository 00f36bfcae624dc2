"""`kinect2hull experiment ur5 -o OUT [--trials N] [--seed S]`."""

from __future__ import annotations

import time

import click

from . import emit, main, opts_of, seed_option

_TASKS = ("ur5",)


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
    "--trials", type=int, default=None, help="Seeded trials per controller (default 30)."
)
@click.option(
    "--controller",
    "controllers",
    multiple=True,
    help="Only these controllers (repeatable; default: all five).",
)
@click.option("--no-plots", is_flag=True, help="Skip the PNG plots.")
@seed_option
@click.pass_context
def experiment_cmd(ctx, task, out_dir, trials, controllers, no_plots):
    """The thesis's chapter-3 comparison with simulated operators on the UR5: sliding
    options vs spring-damper vs servo (completion time, collisions, limit
    violations, stalls, oscillation, path length)."""
    from ..errors import ConfigError
    from ..exchange.experiment_outputs import write_experiment
    from ..sim import experiment as ex

    defaults = ex.ExperimentConfig()
    n = defaults.trials if trials is None else trials
    if n < 1:
        raise ConfigError(f"--trials: must be >= 1, got {n}")
    names = tuple(controllers) if controllers else defaults.controllers
    bad = [c for c in names if c not in ex.CONTROLLER_NAMES]
    if bad:
        raise ConfigError(
            f"--controller: unknown {bad} (known: {', '.join(ex.CONTROLLER_NAMES)})"
        )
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
