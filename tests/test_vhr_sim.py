"""Twin-arm simulation: the seed's example and a seeded random matrix."""

from __future__ import annotations

import math

import numpy as np
import pytest

from kinect2hull.sim import twin_arms as ta


@pytest.fixture(scope="module")
def paper():
    return ta.run_paper(validate_stride=4)


def test_paper_keeps_the_safety_distance(paper):
    m = paper.metrics
    assert m["safety_distance_m"] == 0.2
    assert m["min_distance_m"] >= 0.2
    assert m["without_vhr"]["min_distance_m"] < 0.05  # the arms would collide
    # robot 1 does not avoid; robot 2 avoids with z only (the paper's example)
    assert np.all(paper.with_vhr.q[:, 0, :] == paper.without_vhr.q[:, 0, :])
    r2 = m["with_vhr"]["robots"][1]
    assert r2["max_deviation_phi_rad"] < 1e-3 and r2["max_deviation_r_m"] < 1e-9
    assert r2["goal_reached"]


def test_paper_delays_robot2_z_until_the_arms_have_crossed(paper):
    d = paper.metrics["delay"]
    assert math.isfinite(d["xy_crossing_start_s"])
    assert d["z2_below_z1_minus_safety_during_crossing"]
    # robot 2 passes robot 1's height only after the crossing, without VHR during it
    assert (
        d["xy_crossing_start_s"]
        < d["z2_passes_z1_s_without_vhr"]
        < d["xy_crossing_end_s"]
    )
    assert d["z2_passes_z1_s_with_vhr"] > d["xy_crossing_end_s"]
    assert d["z2_arrival_delay_s"] > 0.2


def test_paper_independent_capsule_check(paper):
    v = paper.metrics["validation"]
    f = v["fcl"]
    assert not f["below_safety"] and f["min_wire_distance_m"] >= 0.2
    assert f["max_abs_diff_to_own_m"] < 1e-4  # fcl capsules: ~1e-6 m here
    if "gjk" in v:
        assert v["gjk"]["max_abs_diff_to_own_m"] < 1e-6


def test_programs_and_profiles():
    p = ta.Program(
        start=(0.0, 0.5, 1.0), goal=(1.0, 1.5, 1.0), t_start_s=1.0, duration_s=2.0
    )
    assert p.at(0.0) == ((0.0, 0.5, 1.0), (0.0, 0.0, 0.0))
    w, wd = p.at(2.0)
    assert w == pytest.approx((0.5, 1.0, 1.0))
    assert wd[0] == pytest.approx(math.pi / 4)
    assert p.at(5.0)[0] == (1.0, 1.5, 1.0)
    rob = ta.paper_robots()[0]
    t = ta.min_duration_s(rob, (0.0, 0.5, 1.0), (2.0, 0.5, 1.0))
    assert t == pytest.approx(
        max(0.5 * math.pi * 2.0 / 2.0, math.sqrt(0.5 * math.pi**2 * 2 / 4))
    )


def test_random_scenarios_are_seeded():
    a, b = ta.random_scenario(3, 5), ta.random_scenario(3, 5)
    assert a == b
    assert ta.random_scenario(3, 6) != a


@pytest.fixture(scope="module")
def matrix():
    return ta.random_matrix(40, seed=11, validate_stride=25)


def test_random_matrix_with_vhr_keeps_the_safety_distance(matrix):
    s = matrix["summary"]["with_vhr"]
    assert s["n_below_safety"] == 0, s["below_safety_indices"]
    assert s["min_distance_m"] >= 0.2
    assert s["fcl_min_wire_distance_m"] >= 0.2
    # fcl treats capsules as smooth shapes in its GJK: agrees to ~1e-6..2e-4 m here
    assert s["fcl_max_abs_diff_m"] < 1e-3
    assert s["n_goal_reached"] >= 36


def test_random_matrix_without_vhr_collides(matrix):
    s = matrix["summary"]["without_vhr"]
    assert s["n_below_safety"] >= 4
    assert s["n_capsule_contact"] >= 1
    assert s["min_distance_m"] < 0.1


def test_three_robots_pairwise_keep_the_safety_distance():
    sc = ta.three_robot_scenario()
    tv, tn = ta.simulate(sc), ta.simulate(sc, use_vhr=False)
    assert tn.distance_m.min() < 0.05  # the three arms meet in the centre
    assert tv.distance_m.min() >= sc.safety_distance_m
    assert all(
        math.isfinite(ta.arrival_time_s(tv, j, p.goal)) for j, p in enumerate(sc.programs)
    )
