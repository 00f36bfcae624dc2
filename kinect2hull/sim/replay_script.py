"""The scripted operator's plan for the contour demo on any tabletop hull set.

From the objects found in the hull set (footprint polygons, heights; never the scene's
ground truth) the script lists, per contour (each object, then all of them together):
the reachable arcs of the contour the *tool point* should follow (the footprint
dilated by clearance + tool radius, sampled every `sample_step_m` and checked by IK
with the hand down within the tilt cone, `sim.reach`), and for every arc an approach
(via point above, descent), the contour phase, and a lift. Unreachable arcs are not
followed and are listed in `Script.skipped` with their length and reason; a script
never fails because one via point or one object is out of reach: via points are pulled
toward the base or lowered, transits re-routed through a via point nearer the base,
and an arc that cannot be approached at all is skipped (listed).

Every obstacle counts, used or not: the transit height clears the tallest hull, and
approach poses and the start configuration keep the whole arm `start_margin_m` beyond
the clearance from every hull and the table (no such start: ValueError).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import ConvexHull

from ..collision import HullSet
from ..control import HalfSpace, table
from ..hulls import Hull
from ..robots import RobotModel
from ..robots.ik import ReachConfig
from .arcs import Arc, make_leg, open_legs
from .reach import Approaches, Planner, Waypoint, cyclic_runs, offset_contour

#: Beyond this distance from the base axis the JACO's reach only shrinks outward: a
#: sample farther out than an out-of-reach neighbour (same height) is out of reach too.
FAR_REACH_M = 0.6


@dataclass(frozen=True)
class OperatorConfig:
    """The scripted operator of the demo."""

    speed_m_s: float = 0.06
    """v_op: joystick speed (m/s); JACO's Cartesian limit is ~0.2 m/s."""
    push_angle_deg: float = 30.0
    """How much the operator pushes into the object while moving along it."""
    aim_inset_m: float = 0.01
    """The operator aims this far inside the object's footprint (metres)."""
    normal_gain_1_s: float = 3.0
    """Feedback gain (1/s) on the tool point's distance from the contour it follows
    (the offset contour): the inward push is this times the distance error, up to
    push_angle_deg (the thesis demo keeps the effector at a constant small distance
    from the object's virtual contour)."""
    press_m: float = 0.003
    """The operator aims this far inside the offset contour, so the hand stays in
    touch with the clearance wherever the hand is as wide as the tool radius."""
    push_band_m: float = 0.03
    """Off the aim path by less than this, the inward push fades (no chatter in free
    gaps of the combined contour)."""
    height_gain_1_s: float = 2.0
    """Height hold gain (1/s), capped at speed_m_s."""
    orientation_gain_1_s: float = 1.0
    """Orientation hold gain (1/s) toward the hand-down (tilted) orientation."""
    hold_yaw: bool = True
    """Also hold the yaw about the vertical (False: only keep the hand pointing down
    and leave the yaw to the controller; on the demo that lets the JACO wrist wander
    and wedge the arm between box and bottle, so True by default)."""
    contour_height_frac: float = 0.4
    """Contour height = this fraction of the object's height (metres above table)..."""
    contour_height_min_m: float = 0.01
    """...but at least this: the operator aims the fingertips this close to the table."""
    transit_clearance_m: float = 0.12
    """Via points are this far above the tallest hull (every hull, used or not)..."""
    transit_clearance_min_m: float = 0.06
    """...or, where the arm cannot reach that high, this far."""
    goal_tol_m: float = 0.01
    """A via point is reached within this distance."""
    dt_s: float = 0.01
    """Period at which the operator is sampled (s) (= the command period)."""
    stuck_fraction: float = 0.15
    """Contour progress slower than this fraction of speed_m_s (smoothed over ~0.5 s)
    makes the operator lift the hand until it moves again."""
    timeout_factor: float = 3.0
    """A phase is abandoned after this many times its nominal duration."""
    give_up_s: float = 8.0
    """...or when the tool has moved less than give_up_m (or crept at less than a
    tenth of speed_m_s) in this long: the operator gives up on a phase the arm does
    not follow (a stalled or stopped controller)."""
    give_up_m: float = 0.01
    """Least tool motion over give_up_s that counts as progress."""
    abandon_s: float = 12.0
    """A phase whose progress (contour: along the contour; transit: toward its via
    point) has not grown by abandon_m in this long is abandoned, with its reason
    recorded, and the script goes on (the tool may be moving, e.g. circling)."""
    abandon_m: float = 0.02
    """Least progress over abandon_s (m)."""
    return_m: float = 0.1
    """A tool point more than this outside the contour it should follow heads
    straight back to it (until within half of it) instead of along it (m)."""
    face_finger: bool = False
    """In contour phases turn the closed hand about its axis so that a finger, the
    hand's widest part, faces the contour; False (default): hold the yaw with the tool
    x axis radial. It keeps the sliding hand in touch longer (57 % of the contour time
    instead of 34 % on dev seed 107, same ~2 mm error), but the spring-damper then
    stalls beside a single object (dev seed 112; 13 instead of 14 of 20 dev layouts
    completed)."""
    sample_step_m: float = 0.03
    """Contour samples checked by IK every this far along the offset contour (m)."""
    approach_margin_m: float = 0.015
    """Descent targets lie this far outside the offset contour (m)..."""
    approach_height_m: float = 0.03
    """...and this far above the contour height (m)."""
    start_margin_m: float = 0.005
    """Start and approach poses keep the whole arm clearance + this from every
    obstacle (m), so t = 0 is never inside the clearance band."""
    fit_tolerance_m: float = 0.005
    """A contour sample where the hand, on the contour, comes closer than clearance −
    this to *another* object does not count as reachable: the hand does not fit
    there (listed as skipped, with the neighbour's hull)."""
    min_arc_m: float = 0.02
    """Reachable stretches shorter than this (a single contour sample) are not
    followed (listed)."""
    via_pull_step_m: float = 0.04
    """A via point the arm cannot reach is pulled toward the base in these steps..."""
    via_pull_max_m: float = 0.24
    """...up to this far (m)."""
    transit_radius_m: float = 0.45
    """A transit the arm cannot make straight goes through a via point this far from
    the base axis (m), at the mid bearing (where the JACO reaches highest)."""


@dataclass(frozen=True)
class SceneObject:
    """One object of the hull set, as the operator sees it (world frame, metres).

    object : object id. footprint : (k, 2) CCW convex polygon of the hulls' vertices
    in xy. top_m : highest vertex z. centroid : (3,).
    """

    object: int
    footprint: np.ndarray
    top_m: float
    centroid: np.ndarray


@dataclass(frozen=True)
class Phase:
    """One step of the script.

    kind "goto": via point `target` (3,) with the hand tilted by `tilt_rad`.
    kind "contour": follow the CCW polygon `aim` (k, 2) at height `z_aim_m` from
    arc parameter `s_start_m` over `length_m` of it (perimeter(aim) for a closed
    contour), counter-clockwise (`direction` 1) or clockwise (-1);
    `s_samples`/`tilt_samples` give the hand tilt along it; `arc_m` is the tool path
    length of the arc (offset contour) the phase adds to the contour followed (0 for a
    leg back over a stretch already followed), `contour` its contour's name;
    `footprint` (k, 2) the contour's CCW polygon and `offset_m` the tool path's
    distance from it (clearance + tool radius).
    nominal_s: expected duration.
    """

    name: str
    kind: str
    target: np.ndarray = field(default_factory=lambda: np.zeros(3))
    aim: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    z_aim_m: float = 0.0
    nominal_s: float = 10.0
    length_m: float = 0.0
    tilt_rad: float = 0.0
    s_start_m: float = 0.0
    s_samples: np.ndarray = field(default_factory=lambda: np.zeros(0))
    tilt_samples: np.ndarray = field(default_factory=lambda: np.zeros(0))
    arc_m: float = 0.0
    contour: str = ""
    object: int = -1
    direction: int = 1
    footprint: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    offset_m: float = 0.0

    @property
    def perimeter_m(self) -> float:  # the name earlier versions used
        return self.length_m


@dataclass(frozen=True)
class Script:
    """The operator's plan.

    phases; q_start (n,) start configuration; objects: every object of the hull set;
    skipped: one dict {object, contour, arc_m, reason} per arc (or whole contour) not
    followed; contours: names of the contours with at least one arc to follow;
    reachable_m: contour name → reachable tool-path length (m); offset_m: the contour
    offset (clearance + tool radius); start_clearance_m: the arm's clearance at q_start.
    """

    phases: tuple[Phase, ...]
    q_start: np.ndarray
    objects: tuple[SceneObject, ...]
    skipped: tuple[dict, ...]
    contours: tuple[str, ...] = ()
    reachable_m: dict = field(default_factory=dict)
    offset_m: float = 0.0
    start_clearance_m: float = math.inf


def ccw_hull(xy: np.ndarray) -> np.ndarray:
    """Convex hull (k, 2) of points xy, counter-clockwise (scipy's 2-D order)."""
    return xy[ConvexHull(xy).vertices]


def scene_objects(hulls: Sequence[Hull]) -> list[SceneObject]:
    """Group hulls by object id: footprint polygon, top, centroid."""
    out = []
    for obj in sorted({int(h.object) for h in hulls}):
        verts = np.vstack([h.vertices for h in hulls if int(h.object) == obj])
        out.append(
            SceneObject(
                obj, ccw_hull(verts[:, :2]), float(verts[:, 2].max()), verts.mean(0)
            )
        )
    return out


def inset_polygon(poly: np.ndarray, inset_m: float) -> np.ndarray:
    """A convex CCW polygon (k, 2) moved inward by `inset_m` (toward its centroid
    where it is too thin)."""
    c = poly.mean(axis=0)
    rel = poly - c
    r = np.linalg.norm(rel, axis=1, keepdims=True)
    return c + rel * np.maximum(r - inset_m, 0.3 * r) / np.maximum(r, 1e-12)


def closest_on_polygon(
    poly: np.ndarray, p: np.ndarray
) -> tuple[np.ndarray, float, float, bool]:
    """Closest point of the closed polygon boundary (k, 2) to p (2,).

    Returns (point, distance, arc-length parameter from vertex 0, inside?).
    """
    a = poly
    b = np.roll(poly, -1, axis=0)
    ab = b - a
    ll = np.maximum((ab * ab).sum(axis=1), 1e-18)
    t = np.clip(((p - a) * ab).sum(axis=1) / ll, 0.0, 1.0)
    proj = a + t[:, None] * ab
    d2 = ((proj - p) ** 2).sum(axis=1)
    i = int(np.argmin(d2))
    seg_len = np.sqrt(ll)
    s = float(seg_len[:i].sum() + t[i] * seg_len[i])
    cross = ab[:, 0] * (p[1] - a[:, 1]) - ab[:, 1] * (p[0] - a[:, 0])
    inside = bool(np.all(cross >= 0))
    return proj[i], math.sqrt(float(d2[i])), s, inside


def perimeter(poly: np.ndarray) -> float:
    return float(np.linalg.norm(np.roll(poly, -1, axis=0) - poly, axis=1).sum())


def preferred_start_xy(poly: np.ndarray, offset_m: float) -> np.ndarray:
    """Preferred contour start: off the object's side at the same distance from the
    base as its centre (counter-clockwise about the base axis). A hand-down JACO is
    well conditioned there; the side facing the base is near its wrist singularity."""
    c = poly.mean(axis=0)
    r = np.linalg.norm(poly - c, axis=1).max()
    side = np.array([-c[1], c[0]]) / max(np.linalg.norm(c), 1e-9)
    return c + side * (r + offset_m)


def _contour_height(obj: SceneObject, op: OperatorConfig) -> float:
    return max(op.contour_height_frac * obj.top_m, op.contour_height_min_m)


def _outward_normals(poly: np.ndarray, pts: np.ndarray) -> np.ndarray:
    out = np.zeros_like(pts)
    for i, p in enumerate(pts):
        cp, d, _, _ = closest_on_polygon(poly, p)
        out[i] = (p - cp) / max(d, 1e-12)
    return out


def build_script(
    model: RobotModel,
    hulls: Sequence[Hull],
    op: OperatorConfig = OperatorConfig(),
    phases: str = "full",
    *,
    tool_local: np.ndarray | None = None,
    tool_radius_m: float = 0.057,
    clearance_m: float = 0.02,
    planes: Sequence[HalfSpace] | None = None,
    reach_cfg: ReachConfig | None = None,
) -> Script:
    """The demo script for the objects of `hulls` (see the module doc).

    phases : "full" (each object's contour in order of object id, then the combined
    contour of all of them) or "first" (only the first object's contour: the short
    script the tests use). tool_local : (3,) tool point in the flange frame (default
    the flange origin); tool_radius_m : the tool's radius seen from above; the tool
    point follows the footprint dilated by clearance_m + tool_radius_m. planes: every
    planar obstacle (default the table z = 0), all checked like the hulls.
    """
    if phases not in ("full", "first"):
        raise ValueError(f"phases: expected 'full' or 'first', got {phases!r}")
    objs = scene_objects(hulls)
    if not objs:
        raise ValueError("the hull set holds no object")
    tool = np.zeros(3) if tool_local is None else np.asarray(tool_local, float)
    reach_cfg = ReachConfig() if reach_cfg is None else reach_cfg
    planes = (table(0.0),) if planes is None else tuple(planes)
    planner = Planner(model, HullSet.from_hulls(list(hulls)), planes, tool, reach_cfg)
    b = Approaches(planner, op, clearance_m, max(o.top_m for o in objs))
    offset = clearance_m + tool_radius_m
    contours = [
        (f"object{o.object}", o.object, o.footprint, _contour_height(o, op)) for o in objs
    ]
    if phases == "first":
        contours = contours[:1]
    elif len(objs) > 1:
        allxy = np.vstack([o.footprint for o in objs])
        contours.append(("all", -1, ccw_hull(allxy), min(c[3] for c in contours)))
    skipped: list[dict] = []
    arcs: list[Arc] = []
    reachable: dict[str, float] = {}

    def skip(name, obj, arc_m, reason):
        skipped.append(
            {"object": obj, "contour": name, "arc_m": round(arc_m, 3), "reason": reason}
        )

    for name, obj, poly, z in contours:
        others = HullSet.from_hulls([h for h in hulls if obj >= 0 and h.object != obj])
        pts = offset_contour(poly, offset, op.sample_step_m)
        m = len(pts)
        ds = np.linalg.norm(np.roll(pts, -1, axis=0) - pts, axis=1)  # i -> i+1
        ok = np.zeros(m, dtype=bool)
        qs = np.zeros((m, model.n_joints))
        tilts = np.zeros(m)
        reasons = [""] * m
        q_prev, t_prev = None, None
        rho = np.hypot(pts[:, 0], pts[:, 1])
        for i in range(m):
            far_out = (
                i > 0
                and not ok[i - 1]
                and reasons[i - 1].startswith("out of")
                and rho[i] >= rho[i - 1]
                and rho[i] > FAR_REACH_M
            )
            if far_out:  # farther than an unreachable neighbour at the same height
                reasons[i] = reasons[i - 1]
                continue
            r = planner.reach(np.r_[pts[i], z], q_prev)  # smallest tilt first
            ok[i], qs[i], tilts[i], reasons[i] = r.ok, r.q, r.tilt_rad, r.reason
            q_prev, t_prev = (r.q, r.tilt_rad) if r.ok else (None, None)
            if r.ok and len(others):  # the hand must fit beside the other objects
                d, hid = planner.hulls_clearance(r.q, others)
                if d < clearance_m - op.fit_tolerance_m:
                    ok[i] = False
                    reasons[i] = f"the hand does not fit (next to hull {hid})"
        runs = cyclic_runs(ok)
        for s0, n in cyclic_runs(~ok):
            idx = (s0 + np.arange(n)) % m
            why = max(set(reasons[j] for j in idx), key=[reasons[j] for j in idx].count)
            whole = n == m
            # from the last reachable sample before to the first one after: n + 1 steps
            gap = float(ds.sum()) if whole else float(ds[idx].sum() + ds[(s0 - 1) % m])
            skip(
                name,
                obj,
                gap,
                ("whole contour unreachable: " if whole else "") + why,
            )
        # a reachable run of n samples spans n - 1 steps (all m: the closed contour);
        # with the gaps above the lengths add up to the contour's
        reachable[name] = float(
            sum(
                ds.sum() if n == m else ds[(s0 + np.arange(n - 1)) % m].sum()
                for s0, n in runs
            )
        )
        aim = inset_polygon(poly, op.aim_inset_m)
        per_aim = perimeter(aim)
        s_aim = np.array([closest_on_polygon(aim, p)[2] for p in pts])
        nrm = _outward_normals(poly, pts)
        for s0, n in runs:
            idx = (s0 + np.arange(n)) % m
            arc_len = float(ds[idx[:-1]].sum()) if n < m else float(ds.sum())
            if arc_len < op.min_arc_m:
                skip(
                    name,
                    obj,
                    arc_len,
                    f"reachable stretch of {arc_len:.2f} m is too short to approach",
                )
                continue
            closed = n == m
            if closed:
                pref = preferred_start_xy(poly, offset)
                i_pref = int(np.argmin(np.linalg.norm(pts - pref, axis=1)))
                # alternate around the preferred side, nearest first
                order = sorted(
                    range(m), key=lambda j: min((j - i_pref) % m, (i_pref - j) % m)
                )
            else:  # the entry nearest the arc's start, anywhere in it
                order = list(idx)
            found, why = None, "no candidate"
            # the usual descent first, anywhere along the arc; then the fallbacks
            for fb in (False, True):
                for i in order:
                    res, w = b.approach(pts, nrm, qs, tilts, i, z, fallback=fb)
                    if res is not None:
                        found = (i, *res)
                        break
                    if not fb:
                        why = w  # the reason reported: the usual descent's
                if found is not None:
                    break
            if found is None:
                skip(name, obj, arc_len, f"no clear approach anywhere along it ({why})")
                continue
            i_start, low, via = found
            k_start = int(np.flatnonzero(idx == i_start)[0])
            if closed:
                full = float(ds.sum())
                legs = [
                    make_leg(s_aim, tilts, np.arange(m), per_aim, 1, full, i_start, full)
                ]
                end = via
            else:
                legs, end = open_legs(
                    b, pts, nrm, qs, tilts, z, idx, k_start, via, s_aim, ds, per_aim
                )
            arcs.append(Arc(name, obj, aim, z, via, low, end, arc_len, tuple(legs), poly))
    if not arcs:
        why = "; ".join(f"{s['contour']}: {s['reason']}" for s in skipped[:4])
        raise ValueError(f"no contour of the hull set can be followed ({why})")
    # the start: the first arc's via point, outside the clearance band of everything
    v = op.speed_m_s
    out: list[Phase] = []
    kept: list[Arc] = []
    here = arcs[0].start.p

    def goto(name: str, w: Waypoint) -> None:
        nonlocal here
        out.append(
            Phase(
                name,
                "goto",
                target=w.p,
                tilt_rad=w.tilt,
                nominal_s=float(np.linalg.norm(w.p - here)) / v + 3.0,
            )
        )
        here = w.p

    for a in arcs:
        if kept:
            route, why = b.transit(kept[-1].end, a.start)
            if route is None:
                skip(a.contour, a.object, a.arc_m, why)
                continue
            k = len(kept)
            goto(f"lift-{k}", kept[-1].end)
            for j, w in enumerate(route[:-1]):
                goto(f"transit-{k}.{j}", w)
            goto(f"transit-{k}", a.start)
        k = len(kept)
        goto(f"descend-{k}", a.low)
        full = len(a.legs) == 1 and a.legs[0].length_aim >= perimeter(a.aim) - 1e-9
        for j, leg in enumerate(a.legs):
            suffix = "" if full else f"-arc{k}" + (f".{j}" if len(a.legs) > 1 else "")
            out.append(
                Phase(
                    f"contour-{a.contour}{suffix}",
                    "contour",
                    aim=a.aim,
                    z_aim_m=a.z,
                    nominal_s=leg.path_m / v + 2.0,
                    length_m=leg.length_aim,
                    s_start_m=leg.s_start,
                    s_samples=leg.s_samples,
                    tilt_samples=leg.tilt_samples,
                    arc_m=leg.arc_m,
                    contour=a.contour,
                    object=a.object,
                    direction=leg.direction,
                    footprint=a.footprint,
                    offset_m=offset,
                )
            )
        here = a.end.p
        kept.append(a)
    q_start = kept[0].start.q
    attempted = tuple(dict.fromkeys(a.contour for a in kept))
    return Script(
        tuple(out),
        np.asarray(q_start),
        tuple(objs),
        tuple(skipped),
        attempted,
        reachable,
        offset,
        planner.arm(q_start).min_m,
    )
