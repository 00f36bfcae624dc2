"""The replay stage: hulls.json in → trajectories, metrics, pictures out.

`run_replay(hulls_path, out_dir, demo="box-bottle", controllers=(...), seed=0)`
reads the hull set, builds the operator script from the objects it finds (objects
out of reach are reported and skipped), replays every controller on the simulated
JACO at 100 Hz and writes

- OUT/<controller>/trajectory.csv (exchange.trajectory_csv),
- OUT/metrics.json {"controllers": {name: {...}}, "script": ..., "skipped": ...},
- OUT/replay.png and OUT/<controller>/arm.gif (exchange.replay_plots; the GIF only
  for the sliding filter unless `gifs="all"`).

Metrics per controller (sim.replay.metrics): penetrations (entries into d < 0),
min_clearance_m (hulls and table), min_clearance_per_link_m,
tangential_speed_retention (executed / commanded tool speed tangent to every contact
normal, summed over cycles within clearance + 5 mm), completion_time_s (None when a
phase was abandoned), oscillation_per_s (sign changes of ḋ, 2 mm/s deadband, per
second in contact), time_sliding_s, contour_error_rms/max_m (distance − clearance in
contact), joint_limit_margin_rad, min_singular_value (scaled Jacobian), stall_time_s.
The scene is deterministic (no randomness); `seed` is recorded for the manifest.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from .control import CONTROLLERS, make_params
from .errors import ConfigError, DataError
from .exchange.atomic import write_json_atomic
from .exchange.hulls_json import read_hulls
from .exchange.replay_plots import write_arm_gif, write_replay_png
from .exchange.trajectory_csv import write_trajectory_csv
from .robots import get_robot
from .sim import replay as sim

DEMOS = ("box-bottle",)


def replay_runs(
    hulls: Sequence,
    controllers: Sequence[str] = tuple(CONTROLLERS),
    phases: str = "full",
    cfg: sim.ReplayConfig | None = None,
    max_time_s: float | None = None,
) -> tuple[sim.Script, dict[str, sim.Run], dict[str, dict[str, Any]]]:
    """Pure part: script, runs and metrics for every controller."""
    cfg = sim.ReplayConfig() if cfg is None else cfg
    model = get_robot("jaco")
    try:
        script = sim.build_script(model, hulls, cfg.operator, phases=phases)
    except ValueError as exc:
        raise DataError(f"replay: {exc}") from None
    runs, mets = {}, {}
    for name in controllers:
        params = make_params(name, model)
        t0 = time.perf_counter()
        run = sim.run(model, hulls, name, script, cfg, params, max_time_s=max_time_s)
        m = sim.metrics(run, model, params.config.limits.clearance_m, cfg)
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
) -> dict[str, Any]:
    """Replay the demo on `hulls_path`, write OUT (see module doc); summary dict."""
    if demo not in DEMOS:
        raise ConfigError(f"--demo: unknown demo {demo!r} (known: {', '.join(DEMOS)})")
    for c in controllers:
        if c not in CONTROLLERS:
            raise ConfigError(
                f"--controller: unknown {c!r} (known: {', '.join(CONTROLLERS)})"
            )
    hulls, _meta = read_hulls(hulls_path)
    if not hulls:
        raise DataError(f"{hulls_path}: the hull set is empty")
    out = Path(out_dir)
    script, runs, mets = replay_runs(hulls, controllers, phases=phases)
    model = get_robot("jaco")
    clearance = make_params("sliding", model).config.limits.clearance_m
    for name, run in runs.items():
        write_trajectory_csv(out / name / "trajectory.csv", run)
        if gifs == "all" or name == gifs:
            write_arm_gif(out / name / "arm.gif", model, hulls, run)
    write_replay_png(out / "replay.png", hulls, runs, clearance)
    doc = {
        "demo": demo,
        "hulls": str(hulls_path),
        "robot": "jaco",
        "seed": seed,
        "dt_s": sim.ReplayConfig().dt_s,
        "clearance_m": clearance,
        "script": [
            {"name": p.name, "kind": p.kind, "nominal_s": round(p.nominal_s, 3)}
            for p in script.phases
        ],
        "objects": [o.object for o in script.objects],
        "skipped": [{"object": o, "reason": why} for o, why in script.skipped],
        "controllers": mets,
    }
    write_json_atomic(out / "metrics.json", doc)
    keys = ("penetrations", "min_clearance_m", "tangential_speed_retention",
            "completion_time_s", "oscillation_per_s")  # fmt: skip
    return {
        "out": str(out),
        "skipped": doc["skipped"],
        "controllers": {n: {k: m[k] for k in keys} for n, m in mets.items()},
    }
