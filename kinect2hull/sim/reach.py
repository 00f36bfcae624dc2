"""Where the demo's tool point can go: contour samples, reachable arcs, clear poses.

Pure helpers of the script builder (`sim.replay_script`): the offset contour of a
footprint sampled at a fixed step, the IK reachability of every sample
(`robots.ik.reach`, hand down within the tilt cone, joint limits, singularity margins)
with continuation from sample to sample, the split into reachable arcs, the
clearance of a whole-arm configuration against *every* hull and plane (`Planner`), and
the approach, via and transit poses built from them (`Approaches`: a via point the arm
cannot reach is pulled toward the base or lowered, a transit it cannot make straight
goes through a via point nearer the base).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ..collision import HullSet, query
from ..control import HalfSpace
from ..robots import RobotModel
from ..robots.dh import forward_kinematics
from ..robots.ik import (
    Reach,
    ReachConfig,
    check_configuration,
    facing_seed,
    reach,
    singularity_margins,
    solve_tool_pose,
)
from ..robots.ik import tilted_down_rotation as _rot
from ..robots.singularities import singularity_measures


def offset_contour(poly: np.ndarray, offset_m: float, step_m: float) -> np.ndarray:
    """Points (m, 2) every ~step_m along the boundary of a convex CCW polygon (k, 2)
    dilated by a disc of radius offset_m (straight edges + rounded corners), CCW."""
    k = len(poly)
    pts = []
    for i in range(k):
        a, b = poly[i], poly[(i + 1) % k]
        e = b - a
        ln = float(np.linalg.norm(e))
        if ln < 1e-12:
            continue
        n = np.array([e[1], -e[0]]) / ln  # outward for CCW
        m = max(1, int(math.ceil(ln / step_m)))
        t = np.arange(m)[:, None] / m
        pts.append(a + n * offset_m + t * e)
        # corner arc at b, from this edge's normal to the next edge's
        c = poly[(i + 2) % k] - b
        lc = float(np.linalg.norm(c))
        if lc < 1e-12:
            continue
        n2 = np.array([c[1], -c[0]]) / lc
        a0, a1 = math.atan2(n[1], n[0]), math.atan2(n2[1], n2[0])
        da = (a1 - a0) % (2 * math.pi)
        if da > math.pi:  # reflex (should not happen on a convex polygon)
            continue
        ma = int(math.ceil(da * offset_m / step_m))
        if ma > 0:
            ang = a0 + da * np.arange(ma)[:, None] / ma
            pts.append(b + offset_m * np.hstack((np.cos(ang), np.sin(ang))))
    return np.vstack(pts)


def cyclic_runs(ok: np.ndarray) -> list[tuple[int, int]]:
    """Maximal runs of True in a cyclic bool array: [(start, length)] with start the
    first index of the run (counter-clockwise). All True: [(0, n)]."""
    n = len(ok)
    if n == 0 or not ok.any():
        return []
    if ok.all():
        return [(0, n)]
    first_false = int(np.flatnonzero(~ok)[0])
    rolled = np.roll(ok, -first_false)
    runs, i = [], 0
    while i < n:
        if rolled[i]:
            j = i
            while j < n and rolled[j]:
                j += 1
            runs.append(((i + first_false) % n, j - i))
            i = j
        else:
            i += 1
    return runs


def plane_distances(
    model: RobotModel, caps: np.ndarray, planes: Sequence[HalfSpace]
) -> np.ndarray:
    """(k,) smallest signed distance of each capsule (k, 2, 3) to the half-spaces
    (a segment's nearest point to a plane is an end point), +inf where excluded."""
    out = np.full(len(caps), np.inf)
    for pl in planes:
        d = caps @ pl.normal + pl.offset_m  # (k, 2)
        d = d.min(axis=1) - model.capsule_radii_m
        d = np.where(np.isin(model.capsule_links, pl.exclude_links), np.inf, d)
        out = np.minimum(out, d)
    return out


@dataclass(frozen=True)
class ArmCheck:
    """Clearance (m) of one configuration: to the hulls, to the planes (table), both."""

    hulls_m: float
    table_m: float

    @property
    def min_m(self) -> float:
        return min(self.hulls_m, self.table_m)


class Planner:
    """Reachability and clearance queries of one scene (model, hulls, table, tool).

    Holds a reference hand-down configuration (solved once) from which a seed facing
    any point is made by turning the first joint.
    """

    def __init__(
        self,
        model: RobotModel,
        hullset: HullSet,
        planes: Sequence[HalfSpace],
        tool_local: np.ndarray,
        reach_cfg: ReachConfig,
    ) -> None:
        self.model = model
        self.hullset = hullset
        self.planes = tuple(planes)
        self.tool = np.asarray(tool_local, dtype=np.float64)
        self.cfg = reach_cfg
        self.p_ref = np.array([0.45, 0.0, 0.15])
        self.q_ref = self._reference()
        if reach_cfg.branch is None:  # every answer on the reference's side
            meas = singularity_measures(model, self.q_ref)
            margins = singularity_margins(reach_cfg)
            self.cfg = replace(
                reach_cfg,
                branch=tuple(
                    (k, 1.0 if meas[k] > 0 else -1.0) for k in margins if k in meas
                ),
            )

    def _reference(self) -> np.ndarray:
        m = self.model
        base = (
            m.configuration("home")
            if "home" in m.configurations
            else np.zeros(m.n_joints)
        )
        rot = _rot(self.p_ref, 0.0)
        for a in np.linspace(0.0, 2 * np.pi, 12, endpoint=False):
            q0 = base.copy()
            q0[0] += a
            q, err = solve_tool_pose(m, self.tool, self.p_ref, rot, q0, 200)
            if err < 1e-5 and not check_configuration(m, q, self.cfg):
                return q
        raise ValueError(
            f"{m.name}: no hand-down configuration at the reference point "
            f"{self.p_ref.tolist()}"
        )

    def reach(
        self,
        p: np.ndarray,
        q_prev: np.ndarray | None = None,
        tilt_prev: float | None = None,
    ) -> Reach:
        """`robots.ik.reach` at p (3,) seeded from q_prev and the facing seed."""
        seeds = [facing_seed(self.model, self.q_ref, self.p_ref, p)]
        if q_prev is not None:
            seeds.insert(0, q_prev)
        return reach(self.model, self.tool, p, seeds, self.cfg, tilt_prev)

    def _capsules(self, q: np.ndarray) -> np.ndarray:
        m = self.model
        frames = forward_kinematics(m, q)
        k = m.capsule_links.shape[0]
        sel = frames[m.geometry_links[: 2 * k]]
        return (
            (sel[:, :3, :3] @ m.geometry_local_m[: 2 * k, :, None])[:, :, 0]
            + sel[:, :3, 3]
        ).reshape(k, 2, 3)

    def arm(self, q: np.ndarray) -> ArmCheck:
        """Smallest signed distance of the arm's capsules to every hull and every
        plane (each plane's excluded links, e.g. the base on the table, left out)."""
        caps = self._capsules(q)
        dh, _ = self.hulls_clearance(q, self.hullset, caps)
        td = plane_distances(self.model, caps, self.planes)
        return ArmCheck(dh, float(td.min()))

    def hulls_clearance(
        self, q: np.ndarray, hullset: HullSet, caps: np.ndarray | None = None
    ) -> tuple[float, str]:
        """(smallest signed distance of the arm to the hulls of `hullset`, the id of
        the nearest hull); (+inf, "") for an empty set."""
        if not len(hullset):
            return math.inf, ""
        caps = self._capsules(q) if caps is None else caps
        res = query(hullset, caps, self.model.capsule_radii_m, None, None, 0.5)
        i, j = np.unravel_index(int(np.argmin(res.distance)), res.distance.shape)
        return float(res.distance[i, j]), hullset.ids[j]

    def path_clear(
        self,
        a: np.ndarray,
        b: np.ndarray,
        q_a: np.ndarray,
        least_m: float,
        step_m: float = 0.04,
    ) -> tuple[bool, np.ndarray | None, str]:
        """Can the tool point go straight from a to b (3,) with the arm reachable and
        at least `least_m` from every obstacle at samples every step_m? Returns
        (ok, q at b, reason)."""
        n = max(1, int(math.ceil(np.linalg.norm(b - a) / step_m)))
        q = q_a
        tilt = None
        for t in np.arange(1, n + 1) / n:
            p = a + t * (b - a)
            r = self.reach(p, q, tilt)
            if not r.ok:
                return False, None, r.reason
            c = self.arm(r.q)
            if c.min_m < least_m:
                return False, None, f"arm {c.min_m * 1e3:.0f} mm from an obstacle"
            q, tilt = r.q, r.tilt_rad
        return True, q, ""


@dataclass(frozen=True)
class Waypoint:
    """A tool-point position p (3,) with the configuration q (n,) and hand tilt
    (rad) that reach it."""

    p: np.ndarray
    q: np.ndarray
    tilt: float


class Approaches:
    """Approach, via and transit poses of one scene, each checked by IK and by the
    arm's clearance to every obstacle (`Planner`); `op` is the operator config
    (`sim.replay_script.OperatorConfig`: margins, transit heights, via pulls)."""

    def __init__(
        self, planner: Planner, op: Any, clearance_m: float, top_m: float
    ) -> None:
        self.pl = planner
        self.op = op
        self.clear = clearance_m
        self.least = clearance_m + op.start_margin_m
        self.z_hi = top_m + op.transit_clearance_m
        self.z_lo = top_m + op.transit_clearance_min_m

    def pose(self, p: np.ndarray, q_seed=None, tilt=None, least=None) -> tuple:
        """(Waypoint or None, reason) at p with the arm `least` clear of everything."""
        r = self.pl.reach(p, q_seed, tilt)
        if not r.ok:
            return None, r.reason
        c = self.pl.arm(r.q)
        least = self.least if least is None else least
        if c.min_m < least:
            return None, f"arm {c.min_m * 1e3:.0f} mm from an obstacle there"
        return Waypoint(p, r.q, r.tilt_rad), ""

    def via_above(self, low: Waypoint, path_least: float | None = None) -> tuple:
        """A via point above `low` (pulled toward the base / lowered when the arm
        cannot reach higher) joined to it by a straight path that keeps the arm
        `path_least` (default the clearance) from every obstacle."""
        xy = low.p[:2]
        u = xy / max(float(np.linalg.norm(xy)), 1e-9)
        why = ""
        least = self.clear if path_least is None else path_least
        pulls = np.arange(0.0, self.op.via_pull_max_m + 1e-9, self.op.via_pull_step_m)
        for z in (self.z_hi, self.z_lo):
            for pull in pulls:
                p = np.r_[xy - u * pull, z]
                v, why = self.pose(p, low.q, low.tilt)
                if v is None:
                    continue
                ok, _, why = self.pl.path_clear(low.p, p, low.q, least)
                if ok:
                    return v, ""
        return None, f"no clear via point above ({why})"

    def approach(
        self, pts, nrm, q, tilt, i, z, lift: bool = False, fallback: bool = False
    ) -> tuple:
        """(low, via) for contour sample i, or (None, reason). For a lift (the end
        of an arc) the low pose need only be reachable: the hand is wherever the
        controller let it slide, the straight way up must be reachable and the via
        point clear."""
        # the descent target only has to be outside the clearance band (the controller
        # keeps it); the via points above keep the start margin too. With `fallback`
        # (for an arc no sample of which has such an approach): near the reach limit
        # the target outside the contour may be too far (an object's far side), so on
        # the contour itself, then higher (the JACO reaches farther nearer its
        # shoulder height)
        m, h = self.op.approach_margin_m, self.op.approach_height_m
        first = ""
        tries = [(m, h)]
        if fallback:
            tries += [(0.0, h), (m, 2.0 * h), (0.0, 2.0 * h)]
        for margin, height in tries:
            p_low = np.r_[pts[i] + nrm[i] * margin, z + height]
            low, why = self.pose(p_low, q[i], tilt[i], -math.inf if lift else self.clear)
            if low is None:
                why = f"{'end' if lift else 'start'} pose: {why}"
            else:
                via, why = self.via_above(low, -math.inf if lift else None)
                if via is not None:
                    return (low, via), ""
            first = first or why
        return None, first

    def transit(self, a: Waypoint, b: Waypoint) -> tuple[list[Waypoint] | None, str]:
        """Via points after a that lead to b: [b], or [mid, b] around the base."""
        ok, _, why = self.pl.path_clear(a.p, b.p, a.q, self.clear)
        if ok:
            return [b], ""
        ang = 0.5 * (math.atan2(a.p[1], a.p[0]) + math.atan2(b.p[1], b.p[0]))
        r = self.op.transit_radius_m
        for z in (max(a.p[2], b.p[2]), self.z_lo):
            mid, why2 = self.pose(
                np.array([r * math.cos(ang), r * math.sin(ang), z]), a.q, a.tilt
            )
            if mid is None:
                continue
            ok1, q1, _ = self.pl.path_clear(a.p, mid.p, a.q, self.clear)
            ok2, _, _ = self.pl.path_clear(mid.p, b.p, mid.q, self.clear)
            if ok1 and ok2:
                return [mid, b], ""
        return None, f"no transit path ({why})"
