"""Write the outputs of `kinect2hull twin-arms`: metrics JSON, trajectory CSV, figures.

Layout of OUT:

* ``metrics.json`` - at least ``min_distance_m``, ``safety_distance_m`` and the
  independent capsule check (``validation``: python-fcl, and the project's GJK when
  available);
* ``trajectory.csv`` - the run shown in the figures (see `vhr_trajectory`);
* ``fig4_paths_xy.png``, ``fig5_distance.png``, ``fig6_z_robot2.png`` - after the
  seed's figs. 4-6;
* random scenario only: ``runs.csv`` (one row per run) and ``min_distance_hist.png``;
  the figures and trajectory then show the run with the smallest distance under VHR.
"""

from __future__ import annotations

import math
from pathlib import Path

from ..sim import twin_arms as ta
from .atomic import write_json_atomic
from .vhr_plots import plot_distance, plot_matrix, plot_paths_xy, plot_z
from .vhr_trajectory import write_rows_csv, write_trajectory_csv


def _figures(out: Path, scenario, shown, other, label: str) -> list[str]:
    cross = ta.crossing_interval_s(shown)
    plot_paths_xy(out / "fig4_paths_xy.png", scenario, shown, title=label)
    plot_distance(out / "fig5_distance.png", scenario, shown, other)
    plot_z(out / "fig6_z_robot2.png", scenario, shown, 1, other, cross)
    return ["fig4_paths_xy.png", "fig5_distance.png", "fig6_z_robot2.png"]


def write_paper(out: str | Path, use_vhr: bool = True) -> dict:
    """Run the seed's example and write its outputs to `out`; returns the metrics."""
    out = Path(out)
    res = ta.run_paper(validate_stride=1)
    m = dict(res.metrics)
    shown, other = (res.with_vhr, res.without_vhr) if use_vhr else (res.without_vhr, None)
    if not use_vhr:
        m["min_distance_m"] = m["without_vhr"]["min_distance_m"]
        m["validation"] = {"fcl": ta.validate_fcl(res.scenario, shown, 1)}
        g = ta.validate_gjk(res.scenario, shown, 1)
        if g is not None:
            m["validation"]["gjk"] = g
    m["vhr"] = bool(use_vhr)
    label = "paper example, " + ("with VHR" if use_vhr else "without VHR")
    files = _figures(out, res.scenario, shown, other, label)
    write_trajectory_csv(out / "trajectory.csv", shown)
    m["files"] = sorted(files + ["trajectory.csv", "metrics.json"])
    m = _finite(m)
    write_json_atomic(out / "metrics.json", m)
    return m


def write_random(out: str | Path, runs: int, seed: int, use_vhr: bool = True) -> dict:
    """Run the random matrix (each run with and without VHR) and write its outputs."""
    out = Path(out)
    mat = ta.random_matrix(runs, seed)
    s = mat["summary"]
    key = "with_vhr" if use_vhr else "without_vhr"
    col = "min_distance_m_with_vhr" if use_vhr else "min_distance_m_without_vhr"
    worst = min(mat["runs"], key=lambda r: r[col])
    sc = ta.random_scenario(seed, worst["index"])
    shown = ta.simulate(sc, use_vhr=use_vhr)
    other = ta.simulate(sc, use_vhr=False) if use_vhr else None
    validation = {"fcl": ta.validate_fcl(sc, shown, 1)}
    g = ta.validate_gjk(sc, shown, 1)
    if g is not None:
        validation["gjk"] = g
    m = {
        "scenario": "random",
        "vhr": bool(use_vhr),
        "seed": int(seed),
        "runs": int(runs),
        "min_distance_m": s[key]["min_distance_m"],
        "safety_distance_m": ta.PAPER_SAFETY_DISTANCE_M,
        "summary": s,
        "shown_run": {"index": worst["index"], "metrics": ta.run_metrics(sc, shown)},
        "validation": validation,
        "validation_note": (
            "validation: every cycle of the shown run; summary.with_vhr.fcl_*/gjk_*: "
            "every 10th cycle and the minimum of every run"
        ),
    }
    files = _figures(out, sc, shown, other, f"random run {worst['index']} (seed {seed})")
    write_trajectory_csv(out / "trajectory.csv", shown)
    write_rows_csv(out / "runs.csv", mat["runs"])
    plot_matrix(out / "min_distance_hist.png", mat["runs"], ta.PAPER_SAFETY_DISTANCE_M)
    m["files"] = sorted(
        files + ["trajectory.csv", "runs.csv", "min_distance_hist.png", "metrics.json"]
    )
    m = _finite(m)
    write_json_atomic(out / "metrics.json", m)
    return m


def _finite(obj):
    """NaN/inf become None so metrics.json is strict JSON."""
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_finite(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj
