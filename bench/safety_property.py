"""Safety property of the sliding filter over >= 1000 seeded scenarios per robot.

    OMP_NUM_THREADS=1 .venv/bin/python bench/safety_property.py --json [--n 1000]

Prints JSON: per robot the scenario count, the number of scenarios with at least one
violating cycle per kind (penetration beyond 1 mm, joint limit crossed, joint
velocity limit exceeded, NaN/inf), the smallest link-obstacle distance seen, the
largest joint speed as a fraction of its limit, and the runtime. Scenarios:
kinect2hull.sim.safety. The test suite runs 50 per robot (tests/test_safety_property.py).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from kinect2hull.sim.safety import property_run  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1000, help="scenarios per robot")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--steps", type=int, default=30, help="control cycles per scenario")
    ap.add_argument("--json", action="store_true", help="JSON output (the default)")
    a = ap.parse_args()
    t0 = time.perf_counter()
    res = property_run(a.n, seed=a.seed, steps=a.steps)
    res["runtime_s"] = round(time.perf_counter() - t0, 1)
    res["seed"] = a.seed
    json.dump(res, sys.stdout, indent=2, sort_keys=True)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()
