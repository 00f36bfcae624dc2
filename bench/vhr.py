"""Benchmark: one avoidance cycle of one robot pair (VHR + T + strategy).

    .venv/bin/python bench/vhr.py --json

Times `kinect2hull.vhr.pair_step` (two VHR evaluations - now and one cycle ahead for
the VHR's velocities -, the danger vector T, the safety distances, the z strategy and
the phi/r strategy) on the states of the paper example and of a random run, one core.
Prints medians in microseconds and the ratio to the seed's ~1 ms on a SPARCstation ELC
(target <= 50 us). Peers measured in the same run: the VHR geometry alone, and one
python-fcl capsule-capsule distance call (the usual per-pair collision query).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import statistics
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

from kinect2hull import vhr  # noqa: E402
from kinect2hull.sim import twin_arms as ta  # noqa: E402

PAPER_CYCLE_US = 1000.0


def _states():
    out = []
    for sc in (ta.paper_scenario(), ta.random_scenario(0, 1)):
        tr = ta.simulate(sc)
        for i in range(0, tr.t_s.size, 8):
            # Python floats, as the controller gets them (np.float64 scalars are ~3x
            # slower in scalar arithmetic)
            out.append((sc, tuple(map(tuple, tr.q[i].tolist())),
                        tuple(map(tuple, tr.qd[i].tolist())),
                        tuple(map(tuple, tr.w_prog[i].tolist()))))  # fmt: skip
    return out


def _median_us(fn, args_list, reps: int, batches: int = 5) -> float:
    """Median over the states of the per-call time, each state's time the fastest of
    `batches` batches of `reps` calls (preemption by other processes on a shared
    machine only ever adds time, so the fastest batch is the best estimate)."""
    per = []
    for args in args_list:
        best = math.inf
        for _ in range(batches):
            t0 = time.perf_counter_ns()
            for _ in range(reps):
                fn(*args)
            best = min(best, (time.perf_counter_ns() - t0) / reps / 1e3)
        per.append(best)
    return statistics.median(per)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print JSON only")
    ap.add_argument("--reps", type=int, default=50, help="calls per batch and state")
    args = ap.parse_args()
    states = _states()
    params = vhr.VhrParams()
    prev = vhr.PairState(t_phi_s=1.0, t_r_s=1.0)

    cycle_args = []
    geom_args = []
    for sc, q, qd, w in states:
        rj, rk = sc.robots[1], sc.robots[0]
        inp = vhr.PairInputs(q[1], qd[1], q[0], qd[0], w[1])
        cycle_args.append((params, rj, rk, prev, inp, -1))
        geom_args.append((rj, q[1], rk, q[0]))
    cycle = _median_us(vhr.pair_step, cycle_args, args.reps)
    geom = _median_us(vhr._vhr_fast, geom_args, args.reps)

    fcl_us = math.nan
    try:
        import fcl
        import numpy as np

        req = fcl.DistanceRequest()
        rot = np.eye(3)
        a = fcl.CollisionObject(fcl.Capsule(0.05, 1.6), fcl.Transform(rot, np.zeros(3)))
        tb = fcl.Transform(rot, np.array([0.5, 0.0, 0.0]))
        b = fcl.CollisionObject(fcl.Capsule(0.05, 1.6), tb)

        def one():
            fcl.distance(a, b, req, fcl.DistanceResult())

        fcl_us = _median_us(one, [()] * 20, args.reps)
    except ImportError:
        pass

    res = {
        "cycle_median_us": round(cycle, 2),
        "ratio_to_paper_1ms": round(cycle / PAPER_CYCLE_US, 4),
        "target_us": 50.0,
        "meets_target": cycle <= 50.0,
        "vhr_geometry_median_us": round(geom, 2),
        "fcl_capsule_distance_median_us": round(fcl_us, 2),
        "states": len(states),
        "reps_per_batch": args.reps,
        "batches_per_state": 5,
        "load_average_1min": round(os.getloadavg()[0], 2),
        "python": platform.python_version(),
        "machine": platform.machine(),
    }
    if args.json:
        print(json.dumps(res, indent=2))
    else:
        print(
            f"one avoidance cycle: {cycle:.1f} us median ({cycle / PAPER_CYCLE_US:.3f} "
            f"x the paper's 1 ms); VHR geometry {geom:.1f} us; "
            f"fcl capsule {fcl_us:.1f} us"
        )


if __name__ == "__main__":
    main()
