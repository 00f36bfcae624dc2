"""The contour demo's scripted operator: steering back to the contour, clockwise legs,
the tool point's distance feedback, and abandoning a phase that does not progress."""

from __future__ import annotations

import math

import numpy as np

from kinect2hull.robots.ik import ReachConfig, tilted_down_rotation
from kinect2hull.robots.jaco_hand import TOOL_POINT_M
from kinect2hull.sim import replay as sim
from kinect2hull.sim.operator import Progress, finger_lobes, operator_twist
from kinect2hull.sim.reach import Planner
from kinect2hull.sim.replay_script import (
    OperatorConfig,
    Phase,
    Script,
    inset_polygon,
    perimeter,
)

MODEL = sim.demo_model()
TOOL = np.array(TOOL_POINT_M)
OFFSET = 0.02 + sim.tool_radius(MODEL)
OP = OperatorConfig()
SQUARE = np.array([[0.40, -0.05], [0.50, -0.05], [0.50, 0.05], [0.40, 0.05]])


def _phase(direction: int = 1, length: float = 0.25, square=SQUARE) -> Phase:
    aim = inset_polygon(square, OP.aim_inset_m)
    return Phase("contour-object0", "contour", aim=aim, z_aim_m=0.04,
                 nominal_s=length / OP.speed_m_s + 2.0, length_m=length, arc_m=length,
                 contour="object0", object=0, direction=direction,
                 footprint=square, offset_m=OFFSET)  # fmt: skip


def _pose_at(p: np.ndarray) -> np.ndarray:
    rot = tilted_down_rotation(p, 0.0)
    pose = np.eye(4)
    pose[:3, :3] = rot
    pose[:3, 3] = p - rot @ TOOL
    return pose


def test_operator_heads_back_when_far_and_follows_when_on_the_contour():
    ph = _phase()
    # 0.2 m off the square's +x face: straight back toward it (-x), no lift
    far = np.array([0.50 + OFFSET + 0.20, 0.0, 0.04])
    prog = Progress()
    tw, done = operator_twist(ph, _pose_at(far), OP, prog, TOOL)
    v_tool = tw[:3] + np.cross(tw[3:], _pose_at(far)[:3, :3] @ TOOL)
    assert not done and prog.returning
    assert v_tool[0] < -0.99 * OP.speed_m_s and abs(v_tool[1]) < 1e-3
    # on the offset contour: along it (+y, counter-clockwise), a gentle push only
    on = np.array([0.50 + OFFSET, 0.0, 0.04])
    for sense in (1, -1):
        prog = Progress()
        tw, _ = operator_twist(_phase(sense), _pose_at(on), OP, prog, TOOL)
        v_tool = tw[:3] + np.cross(tw[3:], _pose_at(on)[:3, :3] @ TOOL)
        assert not prog.returning
        assert sense * v_tool[1] > 0.95 * OP.speed_m_s  # clockwise for sense -1
        # aiming press_m inside the offset contour: pushes in by gain * press_m
        assert math.isclose(-v_tool[0] / v_tool[1] * sense,
                            OP.normal_gain_1_s * OP.press_m / OP.speed_m_s,
                            rel_tol=0.05)  # fmt: skip
    # 1 cm inside the offset contour: pushed back out
    tw, _ = operator_twist(ph, _pose_at(on - [0.01, 0, 0]), OP, Progress(), TOOL)
    assert tw[0] > 0


def test_finger_lobes_point_at_the_hand_s_widest_points():
    lobes = finger_lobes(MODEL, TOOL)
    assert len(lobes) == 3
    seg = MODEL.capsule_segments_local_m[MODEL.capsule_links == MODEL.n_joints]
    rad = MODEL.capsule_radii_m[MODEL.capsule_links == MODEL.n_joints]
    for a in lobes:  # the hand's support in the lobe direction is near its radius
        u = np.array([math.cos(a), math.sin(a)])
        support = ((seg[1:, :, :2] - TOOL[:2]) @ u).max(axis=1) + rad[1:]
        assert support.max() > sim.tool_radius(MODEL) - 0.002


def _replay(phases, q_start, op: OperatorConfig = OP):
    script = Script(tuple(phases), q_start, (), (), ("object0",), {"object0": 0.3},
                    OFFSET, math.inf)  # fmt: skip
    cfg = sim.ReplayConfig(operator=op)
    return sim.run(MODEL, [], "sliding", script, cfg)


def test_operator_pushed_off_the_contour_steers_back_and_follows():
    """Started 0.18 m outside the contour it should follow, the tool comes back to
    it within a few seconds and follows it counter-clockwise (no obstacle: the
    operator alone)."""
    planner = Planner(MODEL, sim.HullSet.from_hulls([]), (), TOOL, ReachConfig())
    start = np.array([0.45, -0.05 - OFFSET - 0.18, 0.04])
    r = planner.reach(start)
    assert r.ok
    run = _replay([_phase(length=0.12)], r.q)
    ph = run.phases[0]
    assert ph.status == "completed", ph.status
    ee = run.ee[:, :2]
    # distance of the tool point outside the square's offset contour
    d = np.hypot(np.maximum(np.abs(ee[:, 0] - 0.45) - 0.05, 0),
                 np.maximum(np.abs(ee[:, 1]) - 0.05, 0)) - OFFSET  # fmt: skip
    back = np.flatnonzero(d < 0.01)
    assert back.size and run.t_s[back[0]] < 5.0  # back within 5 s at 0.06 m/s
    assert np.all(d[back[0] :] < 0.02)  # and then stays on the contour


def test_phase_that_cannot_progress_is_abandoned_with_a_reason():
    """A contour out of reach (1.3 m away): the tool heads toward it, stops at the
    edge of the workspace; the phase is abandoned after abandon_s (not timed out at
    3x its nominal 25 s), and the next phase still runs."""
    planner = Planner(MODEL, sim.HullSet.from_hulls([]), (), TOOL, ReachConfig())
    home = np.array([0.45, 0.0, 0.15])
    r = planner.reach(home)
    far = SQUARE + [0.85, 0.0]
    op = OperatorConfig(abandon_s=3.0)
    back = Phase("lift-1", "goto", target=home, nominal_s=20.0)
    run = _replay([_phase(length=1.5, square=far), back], r.q, op)
    first, second = run.phases
    assert first.status.startswith("abandoned"), first.status
    assert first.t_end_s - first.t_start_s < 3.0 + 10.0  # the way out + abandon_s
    assert first.t_end_s < 3 * _phase(length=1.5).nominal_s
    assert second.status == "completed"
    assert perimeter(far) > 0
