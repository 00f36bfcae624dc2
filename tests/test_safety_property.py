"""Safety property of the sliding filter on 50 seeded random scenarios per robot.

The full >= 1000 per robot: bench/safety_property.py --json.
"""

from __future__ import annotations

import numpy as np

from kinect2hull.sim.safety import KINDS, property_run, random_scenario, run_scenario


def test_property_holds_on_random_scenarios_both_robots():
    res = property_run(50, seed=7, steps=25)
    for robot in ("jaco", "ur5"):
        r = res[robot]
        assert r["scenarios"] == 50
        assert r["scenarios_violating"] == dict.fromkeys(KINDS, 0), r
        # the scenarios do press on obstacles: somewhere the clearance is reached
        assert r["min_distance_m"] < r["clearance_m"] + 0.003
        assert r["min_distance_m"] > -1e-3
        assert r["max_joint_speed_frac"] <= 1.0 + 1e-9
        assert all(v > 0 for v in r["variants"].values())


def test_scenarios_are_seeded_and_start_outside_margins():
    a = random_scenario("ur5", np.random.default_rng(3))
    b = random_scenario("ur5", np.random.default_rng(3))
    assert np.array_equal(a.q0, b.q0) and np.array_equal(a.twists, b.twists)
    assert [h.id for h in a.hulls] == [h.id for h in b.hulls]
    res = run_scenario(a)
    assert res["counts"] == dict.fromkeys(KINDS, 0)


def test_check_detects_a_real_violation():
    """The checker is not vacuous: without filtering (no obstacles known to the
    controller) the adversarial commands drive links into the hulls."""
    from dataclasses import replace

    rng = np.random.default_rng(11)
    hits = 0
    for _ in range(10):
        sc = random_scenario("jaco", rng, steps=100)
        blind = replace(sc, variant="sliding")
        # controller blind to the hulls: fake them far away for the controller
        from kinect2hull.sim import safety

        res_blind = _run_blind(safety, blind)
        hits += res_blind["counts"]["penetration"] > 0
    assert hits >= 1


def _run_blind(safety, sc):
    import math

    from kinect2hull.collision import HullSet
    from kinect2hull.control import ControlInputs, Environment, sliding
    from kinect2hull.robots.dh import forward_kinematics

    params = sliding.SlidingParams(sc.model, sliding.SlidingConfig(limits=sc.limits))
    hs = HullSet.from_hulls(list(sc.hulls))
    q = sc.q0.copy()
    counts = {"penetration": 0}
    for _ in range(len(sc.twists)):
        # command toward the nearest hull's centre, at 0.3 m/s
        c = sc.hulls[0].vertices.mean(axis=0)
        tool = forward_kinematics(sc.model, q)[-1, :3, 3]
        v = c - tool
        v = 0.3 * v / max(float(np.linalg.norm(v)), 1e-9)
        inputs = ControlInputs(q, np.r_[v, 0, 0, 0], Environment())
        out, _ = sliding.step(params, sliding.SlidingState(), inputs)
        q = q + out.qdot * sc.limits.dt_s
        d = safety.clearance(sc.model, hs, -math.inf, forward_kinematics(sc.model, q))
        counts["penetration"] += d < -safety.PENETRATION_TOL_M
    return {"counts": counts}
