"""Contour demo on other tabletops: IK reachability, skipped arcs, starts, re-routing."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from kinect2hull.cli import main
from kinect2hull.exchange.hulls_json import write_hulls
from kinect2hull.exchange.urdf_chain import link_transform, read_urdf
from kinect2hull.hulls import hull_from_points
from kinect2hull.replay_stage import replay_runs
from kinect2hull.robots import jaco as jaco_mod
from kinect2hull.robots.ik import ReachConfig, tool_pose
from kinect2hull.robots.jaco_hand import TOOL_POINT_M
from kinect2hull.sim import replay as sim
from kinect2hull.sim.arcs import open_legs
from kinect2hull.sim.reach import Planner, Waypoint, cyclic_runs, offset_contour
from kinect2hull.sim.replay_script import preferred_start_xy

URDF = read_urdf(
    Path(__file__).parent
    / "data"
    / "robots"
    / "kinova_j2n6s300"
    / "j2n6s300_flattened.urdf"
)
MODEL = sim.demo_model()
TOOL = np.array(TOOL_POINT_M)
CLEARANCE = 0.02


def box(obj: int, xy, size, yaw_rad: float = 0.0):
    """A box hull standing on the table (object `obj`), centre xy, size (sx, sy, sz)."""
    sx, sy, sz = size
    pts = np.array(
        [[x, y, z] for x in (-sx / 2, sx / 2) for y in (-sy / 2, sy / 2) for z in (0, sz)]
    )
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    pts[:, :2] = pts[:, :2] @ np.array([[c, s], [-s, c]]) + np.asarray(xy)
    return hull_from_points(pts, f"obj{obj}-p0", obj)


def test_offset_contour_and_runs_known_answers():
    sq = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    pts = offset_contour(sq, 0.1, 0.01)
    closed = np.vstack((pts, pts[:1]))
    length = np.linalg.norm(np.diff(closed, axis=0), axis=1).sum()
    assert length == pytest.approx(4.0 + 2 * math.pi * 0.1, rel=2e-3)
    # every sample is exactly the offset away from the square
    d = np.hypot(np.maximum(np.abs(pts - 0.5) - 0.5, 0.0)[:, 0],
                 np.maximum(np.abs(pts - 0.5) - 0.5, 0.0)[:, 1])  # fmt: skip
    np.testing.assert_allclose(d, 0.1, atol=1e-9)
    assert cyclic_runs(np.array([True, True, False, True])) == [(3, 3)]
    assert cyclic_runs(np.array([False, True, False, True])) == [(1, 1), (3, 1)]
    assert cyclic_runs(np.ones(3, bool)) == [(0, 3)]


@pytest.mark.parametrize(
    "p", [(0.45, 0.10, 0.05), (0.74, -0.10, 0.04), (0.30, 0.45, 0.25)]
)
def test_ik_solutions_check_out_on_the_urdf(p):
    """The reach answer's configuration, put through kinova_description's URDF chain:
    the tool point is where asked, the hand within the tilt cone, joints in limits."""
    cfg = ReachConfig()
    planner = Planner(MODEL, sim.HullSet.from_hulls([]), (), TOOL, cfg)
    r = planner.reach(np.array(p))
    assert r.ok, r.reason
    ee = link_transform(URDF, jaco_mod.URDF_ROOT, jaco_mod.URDF_TIP,
                        dict(zip(jaco_mod.URDF_JOINTS, r.q, strict=True)))  # fmt: skip
    tip = ee[:3, :3] @ TOOL + ee[:3, 3]
    assert np.linalg.norm(tip - np.array(p)) < 2e-4  # DH vs URDF: < 0.08 mm + IK tol
    tilt = math.degrees(math.acos(-ee[2, 2]))
    assert tilt <= cfg.tilt_cone_deg + 0.05
    assert abs(tilt - abs(math.degrees(r.tilt_rad))) < 0.05
    lo, hi = MODEL.lower_rad, MODEL.upper_rad
    assert np.all(r.q >= lo) and np.all(r.q <= hi)
    if p[0] > 0.7:  # beyond the 0.705 m straight-down reach: only tilted
        assert r.tilt_rad > 0


def test_object_072m_away_is_followed_with_a_tilted_hand():
    hulls = [box(0, (0.72, 0.0), (0.08, 0.08, 0.10))]
    script, runs, mets = replay_runs(hulls, ("sliding",), phases="first")
    contour = [p for p in script.phases if p.kind == "contour"]
    assert contour and script.contours == ("object0",)
    assert math.degrees(np.abs(contour[0].tilt_samples).max()) >= 10.0  # tilted hand
    # only the far side is skipped, as out of reach, with its length
    assert script.skipped and all(s["reason"].startswith("out of reach")
                                  for s in script.skipped)  # fmt: skip
    # reachable + skipped lengths make up the whole offset contour (0.32 + 2π·0.074 m)
    total = script.reachable_m["object0"] + sum(s["arc_m"] for s in script.skipped)
    assert total == pytest.approx(0.32 + 2 * math.pi * script.offset_m, rel=0.01)
    m = mets["sliding"]
    assert m["status"] == "completed" and m["contours_completed"] == 1
    assert m["fraction_of_contour_followed"] >= 0.98
    assert m["penetrations"] == 0 and m["start_clearance_m"] >= CLEARANCE
    assert runs["sliding"].min_all_m.min() >= 0.0


def test_arc_over_the_base_is_skipped_loudly_and_the_rest_followed(tmp_path):
    # a board whose near side runs over the JACO base: that arc cannot be followed
    write_hulls(tmp_path / "hulls.json", [box(0, (0.12, 0.0), (0.08, 0.28, 0.08))])
    res = CliRunner().invoke(main, ["replay", str(tmp_path / "hulls.json"), "-o",
                                    str(tmp_path / "out"), "--controller", "sliding",
                                    "--no-gif"])  # fmt: skip
    assert res.exit_code == 0, res.output + res.stderr
    doc = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert doc["skipped"] and all(s["object"] == 0 for s in doc["skipped"])
    lines = [ln for ln in res.stderr.splitlines() if "skipped" in ln]
    assert len(lines) == len(doc["skipped"])  # one stderr line per skipped arc
    for s, ln in zip(doc["skipped"], lines, strict=True):
        assert f"{s['arc_m']:.2f} m" in ln and s["reason"] in ln
    m = doc["controllers"]["sliding"]
    assert m["contours_attempted"] == 1 and m["status"] == "completed"
    assert m["fraction_of_contour_followed"] >= 0.9
    assert doc["reachable_contour_m"]["object0"] > 0.5
    assert m["penetrations"] == 0


def test_start_moves_off_a_point_inside_the_clearance():
    # box B stands where the script would start box A's contour
    a = box(0, (0.45, 0.0), (0.10, 0.10, 0.10))
    pref = preferred_start_xy(sim.scene_objects([a])[0].footprint, 0.074)
    b = box(1, pref + np.array([0.0, 0.02]), (0.06, 0.06, 0.15))
    script, runs, mets = replay_runs(
        [a, b], ("sliding",), phases="first", max_time_s=12.0
    )
    first = script.phases[0]
    assert first.name == "descend-0"
    assert np.linalg.norm(first.target[:2] - pref) > 0.05  # started elsewhere
    m = mets["sliding"]
    assert script.start_clearance_m >= CLEARANCE + 0.005
    assert m["start_clearance_m"] >= CLEARANCE
    assert m["phases"][0]["status"] == "completed"  # the descent is not blocked


def test_unreachable_via_point_is_pulled_in_not_fatal():
    # a tall box makes the transit height 0.57 m, out of reach above the far box;
    # a third object lies wholly out of reach
    hulls = [box(0, (0.74, 0.0), (0.06, 0.06, 0.06)),
             box(1, (0.40, -0.25), (0.06, 0.06, 0.45)),
             box(2, (1.50, 0.0), (0.10, 0.10, 0.10))]  # fmt: skip
    script = sim.build_script(MODEL, hulls, phases="full")
    p, _ = tool_pose(MODEL, script.q_start, TOOL)
    low = script.phases[0].target
    assert np.hypot(*p[:2]) < np.hypot(*low[:2]) - 0.05  # via pulled toward the base
    assert script.start_clearance_m >= CLEARANCE
    assert "object0" in script.contours and "object1" in script.contours
    whole = [s for s in script.skipped if s["object"] == 2]
    assert len(whole) == 1 and whole[0]["reason"].startswith("whole contour unreachable")
    assert whole[0]["arc_m"] > 0.5


class _FakeApproaches:
    """Approaches whose descents are refused at the given sample indices and whose
    lifts are refused at others (the poses themselves are dummies)."""

    def __init__(self, no_entry: set[int], no_lift: set[int]):
        self.no_entry, self.no_lift = no_entry, no_lift

    def approach(self, pts, nrm, q, tilt, i, z, lift=False, fallback=False):
        if i in (self.no_lift if lift else self.no_entry):
            return None, "blocked"
        w = Waypoint(np.r_[pts[i], z], np.zeros(6), 0.0)
        return (w, w), ""


def test_open_arc_entered_mid_way_is_followed_both_ways():
    """An arc whose first samples have no clear approach and whose last ones no
    clear lift: entered at the first clear sample, followed back (clockwise) to its
    start, then on to its end, and back to the last clear lift; the legs' credited
    tool path adds up to the whole arc, each stretch credited once."""
    pts = offset_contour(np.array([[0.0, 0.0], [0.2, 0.0], [0.2, 0.2], [0.0, 0.2]]),
                         0.05, 0.03)  # fmt: skip
    m = len(pts)
    ds = np.linalg.norm(np.roll(pts, -1, axis=0) - pts, axis=1)
    aim = pts[::1]
    s_aim = np.r_[0.0, np.cumsum(ds)[:-1]]
    per = float(ds.sum())
    idx = (3 + np.arange(12)) % m  # an open arc of 12 samples
    b = _FakeApproaches({int(i) for i in idx[:5]}, {int(i) for i in idx[8:]})
    k_entry = 5
    via = Waypoint(np.r_[pts[idx[k_entry]], 0.1], np.zeros(6), 0.0)
    legs, end = open_legs(b, pts, None, None, np.zeros(m), 0.05, idx, k_entry, via,
                           s_aim, ds, per)  # fmt: skip
    assert [leg.direction for leg in legs] == [-1, 1, 1, -1]
    assert legs[0].s_start == pytest.approx(s_aim[idx[k_entry]])
    arc = float(ds[idx[:-1]].sum())
    assert sum(leg.arc_m for leg in legs) == pytest.approx(arc)
    assert [leg.arc_m > 0 for leg in legs] == [True, False, True, False]
    # the last leg runs back from the arc's end to the last sample with a lift
    assert legs[-1].s_start == pytest.approx(s_aim[idx[-1]])
    assert legs[-1].length_aim == pytest.approx(s_aim[idx[-1]] - s_aim[idx[7]])
    np.testing.assert_allclose(end.p[:2], pts[idx[7]])
    assert aim.shape == pts.shape


def test_arc_without_an_entry_at_its_start_is_still_followed(monkeypatch):
    """Descents are refused on the first 3/4 of the 0.72 m box's reachable arc:
    the script enters where it may, follows the rest back clockwise, and the
    sliding replay still follows >= 0.98 of the reachable contour."""
    from kinect2hull.sim import reach as reach_mod

    orig = reach_mod.Approaches.approach
    seen: list[int] = []

    def approach(self, pts, nrm, q, tilt, i, z, lift=False, fallback=False):
        if not lift:
            seen.append(i)
            if len(seen) <= 12:  # the first candidates (nearest the arc's start)
                return None, "blocked by the test"
        return orig(self, pts, nrm, q, tilt, i, z, lift)

    monkeypatch.setattr(reach_mod.Approaches, "approach", approach)
    hulls = [box(0, (0.72, 0.0), (0.08, 0.08, 0.10))]
    script, runs, mets = replay_runs(hulls, ("sliding",), phases="first")
    legs = [p for p in script.phases if p.kind == "contour"]
    assert legs[0].direction == -1 and legs[0].arc_m > 0.2  # back to the start
    assert not any("approach" in s["reason"] for s in script.skipped)
    m = mets["sliding"]
    assert m["status"] == "completed"
    assert m["fraction_of_contour_followed"] >= 0.98
    assert m["penetrations"] == 0


def test_approach_near_the_reach_limit_descends_onto_the_contour():
    """On an object's far side near the reach limit, the descent target outside the
    contour (approach_margin_m farther out) is out of reach: the approach descends
    onto the contour sample itself instead of skipping the arc."""
    from kinect2hull.sim.reach import Approaches
    from kinect2hull.sim.replay_script import OperatorConfig

    op = OperatorConfig()
    planner = Planner(MODEL, sim.HullSet.from_hulls([]), (), TOOL, ReachConfig())
    z = 0.07
    zl = z + op.approach_height_m

    def ok(rho):
        return planner.reach(np.array([rho, 0.0, zl])).ok

    lo, hi = 0.6, 0.95  # bisect the reach limit along +x at the descent height
    assert ok(lo) and not ok(hi)
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    rho = lo - 0.004  # the contour sample: just inside the limit
    pts = np.array([[rho, 0.0]])
    nrm = np.array([[1.0, 0.0]])  # outward = away from the base
    r = planner.reach(np.array([rho, 0.0, z]))
    assert r.ok
    assert not ok(rho + op.approach_margin_m)  # the usual target is out of reach
    b = Approaches(planner, op, CLEARANCE, 0.10)
    res, why = b.approach(
        pts, nrm, r.q[None, :], np.array([r.tilt_rad]), 0, z, fallback=True
    )
    assert b.approach(pts, nrm, r.q[None, :], np.array([r.tilt_rad]), 0, z)[0] is None
    assert res is not None, why
    low, via = res
    assert np.linalg.norm(low.p[:2] - pts[0]) < 1e-9 and low.p[2] >= zl - 1e-9
