"""Reachability on the start's side of each singularity (the controllers never cross one).

Dev layout 106 started on the far side of the elbow singularity (measure +0.09) while
627 of the script's 630 IK answers lay on the near side: the sliding filter kept the
elbow's d_min and the arm stayed pinned at reach 0.65 m for the whole replay.
"""

from __future__ import annotations

import numpy as np

from kinect2hull.robots.ik import ReachConfig, check_configuration
from kinect2hull.robots.jaco_hand import TOOL_POINT_M
from kinect2hull.robots.singularities import singularity_measures
from kinect2hull.sim import replay as sim
from kinect2hull.sim.reach import Planner

MODEL = sim.demo_model()
TOOL = np.array(TOOL_POINT_M)
#: the start configuration layout 106 had: elbow measure +0.091, every margin kept
Q_FAR_SIDE = np.array([10.112, 4.347, 3.233, 5.609, 2.069, 3.948])
#: its tool point's first descent target (0.735 m from the base axis)
P_FAR = np.array([0.534, -0.506, 0.109])


def _planner() -> Planner:
    return Planner(MODEL, sim.HullSet.from_hulls([]), (), TOOL, ReachConfig())


def test_planner_takes_the_side_of_its_reference_configuration():
    pl = _planner()
    meas = singularity_measures(MODEL, pl.q_ref)
    branch = dict(pl.cfg.branch)
    assert set(branch) == {"wrist", "elbow", "shoulder"}
    for name, sign in branch.items():
        assert sign * meas[name] > 0
    assert branch["elbow"] == -1.0  # the JACO's hand-down reference bends this way


def test_configuration_across_the_elbow_singularity_is_not_reachable():
    pl = _planner()
    assert singularity_measures(MODEL, Q_FAR_SIDE)["elbow"] > 0.08
    assert check_configuration(MODEL, Q_FAR_SIDE, ReachConfig()) == ""  # margins kept
    why = check_configuration(MODEL, Q_FAR_SIDE, pl.cfg)
    assert why.startswith("elbow singularity between it and the start")


def test_reach_seeded_across_the_singularity_answers_on_the_start_side():
    pl = _planner()
    r = pl.reach(P_FAR, Q_FAR_SIDE)
    assert r.ok, r.reason
    assert singularity_measures(MODEL, r.q)["elbow"] < -0.08
    assert np.hypot(*P_FAR[:2]) > 0.73  # a point near the reach limit, still reachable
