"""Median time of one full sliding-filter cycle on the demo hull set.

One cycle = FK, Jacobian + SVD/DLS, all distances (capsules vs hulls, table plane),
point Jacobians, joint limits and singularities, constraint transfer, exact QP,
joint velocities. Measured at configurations along a sliding replay (so constraints
are active), with the own GJK and with python-fcl. Prints JSON.

    OMP_NUM_THREADS=1 .venv/bin/python bench/sliding.py --json [--hulls PATH]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from kinect2hull.collision import HullSet
from kinect2hull.control import ControlInputs, Environment, sliding, table
from kinect2hull.exchange.hulls_json import read_hulls
from kinect2hull.robots import get_robot
from kinect2hull.sim import replay as sim


def _cycle_times(params, env, qs, cmds, repeats):
    st = sliding.SlidingState()
    times = []
    for _ in range(repeats):
        for q, c in zip(qs, cmds, strict=True):
            t0 = time.perf_counter()
            sliding.step(params, st, ControlInputs(q, c, env))
            times.append(time.perf_counter() - t0)
    return np.array(times)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--hulls", default=None)
    ap.add_argument("--repeats", type=int, default=3)
    a = ap.parse_args()
    if a.hulls is None:
        tmp = tempfile.mkdtemp()
        subprocess.run([sys.executable, "-m", "kinect2hull", "scan-to-hulls",
                        "data/sample_scans/box_bottle", "-o", tmp, "--support-up",
                        "0,0,1", "--no-preview"], check=True, capture_output=True)  # fmt: skip
        a.hulls = str(Path(tmp) / "hulls.json")
    hulls, _ = read_hulls(a.hulls)
    model = get_robot("jaco")
    script = sim.build_script(model, hulls, phases="first")
    run = sim.run(model, hulls, "sliding", script, max_time_s=20.0)
    idx = np.arange(0, len(run.t_s), 10)
    qs, cmds = run.q[idx], run.twist_cmd[idx]
    env = Environment(HullSet.from_hulls(hulls), (table(),))
    p_gjk = sliding.SlidingParams(model)
    p_fcl = sliding.SlidingParams(model, sliding.SlidingConfig(backend="fcl"))
    _cycle_times(p_gjk, env, qs[:20], cmds[:20], 1)  # warm-up (numba, caches)
    _cycle_times(p_fcl, env, qs[:20], cmds[:20], 1)
    tg = _cycle_times(p_gjk, env, qs, cmds, a.repeats)
    tf = _cycle_times(p_fcl, env, qs, cmds, a.repeats)
    active = [sliding.step(p_gjk, sliding.SlidingState(), ControlInputs(q, c, env))[0].n_active
              for q, c in zip(qs, cmds, strict=True)]  # fmt: skip
    out = {
        "cycle_median_ms": round(float(np.median(tg)) * 1e3, 4),
        "cycle_p90_ms": round(float(np.percentile(tg, 90)) * 1e3, 4),
        "cycle_fcl_median_ms": round(float(np.median(tf)) * 1e3, 4),
        "fcl_over_gjk": round(float(np.median(tf) / np.median(tg)), 3),
        "cycles_measured": int(tg.size),
        "configurations": int(len(qs)),
        "median_active_constraints": float(np.median(active)),
        "hulls": len(hulls),
        "target_ms": 1.0,
    }
    print(json.dumps(out, indent=2 if not a.json else None, sort_keys=True))


if __name__ == "__main__":
    main()
