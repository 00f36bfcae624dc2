"""The replay stage: hulls.json in → trajectories, metrics, pictures out.

`run_replay(hulls_path, out_dir, demo="box-bottle", controllers=(...), seed=0)`
reads the hull set, builds the operator script from the objects it finds
(`sim.replay_script`: reachable arcs of every contour by IK with the hand down within
a 25° tilt cone; unreachable arcs are skipped, each logged as one warning line and
listed with its length and reason), replays every controller on the simulated JACO
(closed hand) at 100 Hz and writes, as one output set,

- OUT/<controller>/trajectory.csv (exchange.trajectory_csv),
- OUT/metrics.json {"controllers": {name: {...}}, "script", "skipped": [{object,
  contour, arc_m, reason}], "contours_attempted", "tool_radius_m", ...},
- OUT/replay.png and OUT/<controller>/arm.gif (exchange.replay_plots; the GIF only
  for the sliding filter unless `gifs="all"`).

Metrics per controller: see `sim.replay_metrics` (status incl. "stopped at contact",
penetrations of hulls/table, start_clearance_m apart from min_clearance_m, contour
error at the tool point, contours_attempted/completed, fraction_of_contour_followed,
tangential speed retention, oscillation, completion time).
The scene is deterministic (no randomness); `seed` is recorded for the manifest.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from . import progress as _progress
from .control import CONTROLLERS, make_params
from .errors import ConfigError, DataError
from .exchange.atomic import check_output_dir, output_set, write_json_atomic
from .exchange.hulls_json import planes_from_doc, read_hulls
from .exchange.replay_plots import write_arm_gif, write_replay_png
from .exchange.trajectory_csv import write_trajectory_csv
from .sim import replay as sim

DEMOS = ("box-bottle",)

log = logging.getLogger("kinect2hull")


def replay_runs(
    hulls: Sequence,
    controllers: Sequence[str] = tuple(CONTROLLERS),
    phases: str = "full",
    cfg: sim.ReplayConfig | None = None,
    max_time_s: float | None = None,
    progress: Callable[[str, float, float], None] | None = None,
    script: sim.Script | None = None,
    planes: Sequence = (),
) -> tuple[sim.Script, dict[str, sim.Run], dict[str, dict[str, Any]]]:
    """Pure part: script (built unless given), runs and metrics for every controller.

    progress : optional progress(controller, t_s, t_expected_s) callback; a
    `kinect2hull.progress` task per controller is advanced in any case (the CLI shows
    it as a bar with ETA on stderr).
    planes : the hull file's planar obstacles (`hulls.PlanarObstacle`), obeyed by the
    script and the controllers like the hulls (the table z = 0 always is).
    """
    half = sim.obstacle_planes(planes)
    cfg = sim.ReplayConfig() if cfg is None else cfg
    model = sim.demo_model(cfg)
    clearance = make_params("sliding", model).config.limits.clearance_m
    if script is None:
        script = _script(model, hulls, phases, cfg, clearance, half)
    runs, mets = {}, {}
    budget = sum(p.nominal_s for p in script.phases)
    if max_time_s is not None:
        budget = min(budget, max_time_s)
    for name in controllers:
        params = make_params(name, model)
        t0 = time.perf_counter()
        # a bar per controller in simulated seconds of the script's nominal duration
        with _progress.task(f"replay {name}", total=round(budget), unit="sim s") as bar:
            shown = [0]

            def advance(t_s: float, _total: float, name=name, bar=bar, shown=shown):
                step = int(t_s) - shown[0]
                if step > 0:
                    bar.update(step)
                    shown[0] += step
                if progress is not None:
                    progress(name, t_s, _total)

            run = sim.run(model, hulls, name, script, cfg, params, max_time_s=max_time_s,
                          progress=advance, planes=half)  # fmt: skip
        m = sim.metrics(run, model, params.config.limits.clearance_m, cfg, script)
        m["wall_time_s"] = round(time.perf_counter() - t0, 3)
        runs[name], mets[name] = run, m
    return script, runs, mets


def run_replay(
    hulls_path: str | Path,
    out_dir: str | Path,
    demo: str = "box-bottle",
    controllers: Sequence[str] = ("sliding", "spring-damper", "servo"),
    seed: int = 0,
    gifs: str = "sliding",
    phases: str = "full",
    cfg: sim.ReplayConfig | None = None,
    progress: Callable[[str, float, float], None] | None = None,
    label: str | Path | None = None,
) -> dict[str, Any]:
    """Replay the demo on `hulls_path`, write OUT (see module doc); summary dict.

    Every arc or object the script does not follow is logged as a warning (one line
    on stderr from the CLI) and listed in metrics.json "skipped". OUT is written as
    one output set (`exchange.atomic.output_set`): all files or the old ones.
    """
    if demo not in DEMOS:
        raise ConfigError(f"--demo: unknown demo {demo!r} (known: {', '.join(DEMOS)})")
    for c in controllers:
        if c not in CONTROLLERS:
            raise ConfigError(
                f"--controller: unknown {c!r} (known: {', '.join(CONTROLLERS)})"
            )
    cfg = sim.ReplayConfig() if cfg is None else cfg
    name_in_messages = hulls_path if label is None else label  # a temp set's final name
    hulls, meta = read_hulls(hulls_path)
    planes = planes_from_doc(meta, str(hulls_path))
    if not hulls:
        raise DataError(f"{hulls_path}: the hull set is empty")
    out = Path(out_dir)
    check_output_dir(out)
    model = sim.demo_model(cfg)
    clearance = make_params("sliding", model).config.limits.clearance_m
    script = _script(model, hulls, phases, cfg, clearance, sim.obstacle_planes(planes))
    for sk in script.skipped:
        what = (
            f"object {sk['object']}'s contour"
            if sk["object"] >= 0
            else "the combined contour"
        )
        log.warning(
            "replay: %s: skipped %.2f m of %s: %s",
            name_in_messages,
            sk["arc_m"],
            what,
            sk["reason"],
        )
    _, runs, mets = replay_runs(
        hulls,
        controllers,
        phases=phases,
        cfg=cfg,
        progress=progress,
        script=script,
        planes=planes,
    )
    for name, m in mets.items():
        if m["status"] != "completed":
            log.warning(
                "replay: %s: %s %s (%d of %d contours completed)",
                name_in_messages,
                name,
                m["status"],
                m["contours_completed"],
                m["contours_attempted"],
            )
    doc = {
        "demo": demo,
        "hulls": str(name_in_messages),
        "robot": "jaco",
        "hand": cfg.tool.hand,
        "seed": seed,
        "dt_s": cfg.dt_s,
        "clearance_m": clearance,
        "tool_point_m": list(cfg.tool.point_m),
        "tool_radius_m": sim.tool_radius(model, cfg),
        "contour_offset_m": script.offset_m,
        "tilt_cone_deg": cfg.reach.tilt_cone_deg,
        "start_clearance_m": script.start_clearance_m,
        "script": [
            {"name": p.name, "kind": p.kind, "nominal_s": round(p.nominal_s, 3)}
            for p in script.phases
        ],
        "objects": [o.object for o in script.objects],
        "planes": [p.id for p in planes],
        "contours_attempted": len(script.contours),
        "contours": list(script.contours),
        "reachable_contour_m": {k: round(v, 4) for k, v in script.reachable_m.items()},
        "skipped": list(script.skipped),
        "controllers": mets,
    }
    with output_set(out) as tmp:
        for name, run in runs.items():
            write_trajectory_csv(tmp / name / "trajectory.csv", run)
            if gifs == "all" or name == gifs:
                write_arm_gif(tmp / name / "arm.gif", model, hulls, run)
        write_replay_png(tmp / "replay.png", hulls, runs, clearance)
        write_json_atomic(tmp / "metrics.json", doc)
    keys = (
        "status",
        "penetrations",
        "start_clearance_m",
        "min_clearance_m",
        "tangential_speed_retention",
        "completion_time_s",
        "oscillation_per_s",
        "contours_attempted",
        "contours_completed",
        "fraction_of_contour_followed",
        "contour_error_median_m",
    )
    return {
        "out": str(out),
        "skipped": doc["skipped"],
        "controllers": {n: {k: m[k] for k in keys} for n, m in mets.items()},
    }


def _script(model, hulls, phases, cfg: sim.ReplayConfig, clearance: float, planes=()):
    try:
        return sim.build_script(
            model, hulls, phases=phases, cfg=cfg, clearance_m=clearance, planes=planes
        )
    except ValueError as exc:
        raise DataError(f"replay: {exc}") from None
