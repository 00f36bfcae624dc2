"""`kinect2hull twin-arms`: Borgolte's two-robot example and a random path matrix."""

from __future__ import annotations

from pathlib import Path

import click

from ..errors import ConfigError
from . import emit, main, opts_of, seed_option

SCENARIOS = ("paper", "random")

#: Default size of the random matrix (the issue asks for >= 200).
DEFAULT_RUNS = 200


@main.command("twin-arms")
@click.option(
    "-o",
    "--out",
    "out",
    type=click.Path(path_type=Path),
    required=True,
    help="Output folder (metrics.json, trajectory.csv, PNG figures).",
)
@click.option(
    "--scenario",
    type=click.Choice(SCENARIOS),
    default="paper",
    show_default=True,
    help="paper: the seed's example; random: the seeded random matrix.",
)
@click.option(
    "--runs",
    type=click.IntRange(min=1),
    default=DEFAULT_RUNS,
    show_default=True,
    help="Number of random programmed paths (random scenario).",
)
@click.option(
    "--no-vhr", is_flag=True, help="Show the run(s) without collision avoidance."
)
@seed_option
@click.pass_context
def twin_arms(ctx: click.Context, out: Path, scenario: str, runs: int,
              no_vhr: bool) -> None:  # fmt: skip
    """Two cylindrical robots with the Virtual Hindrance Robot (Borgolte 1994)."""
    if out.exists() and not out.is_dir():
        raise ConfigError(f"-o {out}: exists and is not a folder")
    from ..exchange import vhr_outputs

    if scenario == "paper":
        m = vhr_outputs.write_paper(out, use_vhr=not no_vhr)
        human = (
            f"paper example {'with' if not no_vhr else 'without'} VHR: min distance "
            f"{m['min_distance_m']:.3f} m (safety {m['safety_distance_m']:.2f} m), "
            f"robot 2 z passes robot 1's height {m['delay']['z2_pass_delay_s']:.2f} s "
            f"later; outputs in {out}"
        )
    elif scenario == "random":
        m = vhr_outputs.write_random(out, runs, opts_of(ctx).seed, use_vhr=not no_vhr)
        s = m["summary"]
        human = (
            f"random matrix, {runs} runs, seed {m['seed']}: with VHR "
            f"{s['with_vhr']['n_below_safety']} below the safety distance (min "
            f"{s['with_vhr']['min_distance_m']:.3f} m), goal reached in "
            f"{s['with_vhr']['n_goal_reached']}; without VHR "
            f"{s['without_vhr']['n_below_safety']} below, "
            f"{s['without_vhr']['n_capsule_contact']} capsule contacts; outputs in {out}"
        )
    else:  # pragma: no cover - click.Choice refused it
        raise ConfigError(f"--scenario: unknown {scenario!r}")
    emit(ctx, m, human)
