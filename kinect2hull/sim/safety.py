"""Seeded random scenarios for the sliding filter's safety property (both robots).

Property: from a start that keeps every margin, the sliding filter never lets a link
penetrate an obstacle (signed distance < -PENETRATION_TOL_M), never crosses a joint
limit, never exceeds a joint velocity limit and never outputs NaN/inf — whatever the
operator commands.

A scenario (`random_scenario`): a robot ("jaco" or "ur5"; half of the UR5 scenarios
with a random cell restriction of every joint's range to ±[0.5, 2] rad around the
start, so joint limits bind), a start configuration (uniform within the limits, with
probability 0.3 one joint put just outside its margin), 1–4 random convex hulls
(8–20 random points in a random box) placed 0.5–8 cm beyond the clearance from
random points on the links, the table plane when the start clears it, and a command
sequence: random twists up to 0.4 m/s and 1.5 rad/s, held for 5–15 cycles, half of
the time aimed straight at the nearest obstacle (adversarial). The controller is the
plain sliding filter (`control.sliding`) or, in a third of the scenarios each, the
options layer with only obstacles sliding or nothing sliding (`control.options`).

`run_scenario` steps it and checks every cycle with an independent distance query.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ..collision import HullSet, query
from ..control import ControlInputs, Environment, sliding, table
from ..control import options as opt_mod
from ..control.limitations import LimitationConfig
from ..control.ur5_limits import ur5_limitation_config
from ..errors import DataError
from ..hulls import Hull, hull_from_points
from ..robots import RobotModel, get_robot
from ..robots.dh import _positions, forward_kinematics
from .experiment import _capsules, clearance

#: Penetration accepted as numerical (m): the filter keeps 2 cm of clearance, and
#: its first-order anticipation may lose a fraction of a millimetre per cycle where
#: links turn fast; any real failure shows as centimetres.
PENETRATION_TOL_M = 1e-3
#: Relative slack on the joint velocity limits (rounding of the uniform scaling).
VELOCITY_RTOL = 1e-9
KINDS = ("penetration", "joint_limit", "velocity_limit", "non_finite", "controller_error")
ROBOTS = ("jaco", "ur5")
VARIANTS = ("sliding", "obstacles-slide", "none-slide")


@dataclass(frozen=True)
class Scenario:
    """One random case. twists : (steps, 6) commanded twists."""

    robot: str
    model: RobotModel
    variant: str
    q0: np.ndarray
    hulls: tuple[Hull, ...]
    with_table: bool
    table_z_m: float
    adversarial: np.ndarray
    twists: np.ndarray
    limits: LimitationConfig


def _limits_for(robot: str) -> LimitationConfig:
    return ur5_limitation_config() if robot == "ur5" else LimitationConfig()


def _random_hull(rng: np.random.Generator, center: np.ndarray, hid: str, obj: int):
    size = rng.uniform(0.03, 0.25, 3)
    pts = center + (rng.uniform(-0.5, 0.5, (int(rng.integers(8, 21)), 3)) * size)
    return hull_from_points(pts, hid, obj)


def random_scenario(
    robot: str, rng: np.random.Generator, steps: int = 30, max_tries: int = 50
) -> Scenario:
    """A random scenario for `robot` whose start keeps every margin."""
    base = get_robot(robot)
    lc = _limits_for(robot)
    for _ in range(max_tries):
        model = base
        lo0 = np.where(np.isfinite(base.lower_rad), base.lower_rad, -math.pi)
        hi0 = np.where(np.isfinite(base.upper_rad), base.upper_rad, math.pi)
        q0 = rng.uniform(lo0, hi0)
        if robot == "ur5" and rng.random() < 0.5:
            half = rng.uniform(0.5, 2.0, base.n_joints)
            lo = np.maximum(base.lower_rad, q0 - half * rng.uniform(0.2, 1.0, 6))
            hi = np.minimum(base.upper_rad, q0 + half * rng.uniform(0.2, 1.0, 6))
            model = replace(base, lower_rad=lo, upper_rad=hi)
        fin = np.flatnonzero(np.isfinite(model.lower_rad) & np.isfinite(model.upper_rad))
        if fin.size and rng.random() < 0.3:
            j = int(rng.choice(fin))
            gap = lc.joint_margin_rad + rng.uniform(1e-3, 0.05)
            q0[j] = (
                model.lower_rad[j] + gap
                if rng.random() < 0.5
                else model.upper_rad[j] - gap
            )
        margin_ok = np.all(
            ~np.isfinite(model.lower_rad) | (q0 - model.lower_rad > lc.joint_margin_rad)
        ) and np.all(
            ~np.isfinite(model.upper_rad) | (model.upper_rad - q0 > lc.joint_margin_rad)
        )
        if not margin_ok:
            continue
        frames = forward_kinematics(model, q0)
        pts = _positions(frames, model.geometry_links, model.geometry_local_m)
        hulls = []
        for h in range(int(rng.integers(1, 5))):
            anchor = pts[int(rng.integers(len(pts)))]
            d = rng.normal(size=3)
            d /= np.linalg.norm(d)
            try:  # placed well away first, pulled in below
                hull = _random_hull(rng, anchor + d * 0.35, f"h{h}", h)
            except DataError:
                continue
            hulls.append(hull)
        if not hulls:
            continue
        # pull each hull toward its anchor until the start is just outside the margin
        target = lc.clearance_m + rng.uniform(0.005, 0.08)
        table_z = -0.02 if robot == "ur5" else 0.0
        moved = []
        for h in hulls:
            caps = _capsules(model, frames)
            res = query(HullSet.from_hulls([h]), caps, model.capsule_radii_m, None, None,
                        np.inf)  # fmt: skip
            dh = float(res.distance.min())
            c = h.vertices.mean(axis=0)
            anchor = pts[np.argmin(np.linalg.norm(pts - c, axis=1))]
            u = c - anchor
            nu = float(np.linalg.norm(u))
            shift = -(dh - target) * (u / nu if nu > 1e-9 else np.zeros(3))
            moved.append(hull_from_points(h.vertices + shift, h.id, h.object))
        hs = HullSet.from_hulls(moved)
        if clearance(model, hs, -np.inf, frames) <= lc.clearance_m + 1e-3:
            continue
        caps_z = _table_clearance(model, frames, table_z)
        with_table = bool(caps_z > lc.clearance_m + 1e-3)
        n = steps
        twists = np.zeros((n, 6))
        adv = np.zeros(n, dtype=bool)
        i = 0
        while i < n:
            hold = int(rng.integers(5, 16))
            tw = np.r_[rng.normal(size=3), rng.normal(size=3)]
            tw[:3] *= rng.uniform(0, 0.4) / max(np.linalg.norm(tw[:3]), 1e-12)
            tw[3:] *= rng.uniform(0, 1.5) / max(np.linalg.norm(tw[3:]), 1e-12)
            twists[i : i + hold] = tw
            adv[i : i + hold] = rng.random() < 0.5
            i += hold
        variant = VARIANTS[int(rng.integers(3))]
        return Scenario(robot, model, variant, q0, tuple(moved), with_table, table_z,
                        adv, twists, lc)  # fmt: skip
    raise RuntimeError(f"no valid {robot} scenario in {max_tries} tries")


def _table_clearance(model: RobotModel, frames: np.ndarray, table_z: float) -> float:
    return clearance(model, HullSet.from_hulls([]), table_z, frames)


def _params(sc: Scenario):
    cfg = sliding.SlidingConfig(limits=sc.limits)
    if sc.variant == "sliding":
        return sliding, sliding.SlidingParams(sc.model, cfg)
    opt = {"obstacles-slide": "obstacles", "none-slide": "none"}[sc.variant]
    return opt_mod, opt_mod.OptionsParams(sc.model, opt_mod.options_config(opt, cfg))


def run_scenario(sc: Scenario) -> dict[str, Any]:
    """Step the scenario; counts of violating cycles per kind and the worst figures."""
    ctl, params = _params(sc)
    model = sc.model
    hs = HullSet.from_hulls(list(sc.hulls))
    planes = (table(sc.table_z_m),) if sc.with_table else ()
    env = Environment(hullset=hs, planes=planes)
    tz = sc.table_z_m if sc.with_table else -np.inf
    q = sc.q0.copy()
    twists = sc.twists.copy()
    state = ctl.initial_state(params, q)
    counts = dict.fromkeys(KINDS, 0)
    worst_d = math.inf
    worst_speed = 0.0
    vlim = model.velocity_limit_rad_s
    for k in range(len(twists)):
        tw = twists[k].copy()
        try:
            out, state = ctl.step(params, state, ControlInputs(q, tw, env))
        except ValueError:  # control/qp.py on an all-zero-row system (reported)
            counts["controller_error"] += 1
            break
        if sc.adversarial[k] and np.any(out.nearest_normal):
            # aim the same speed straight into the nearest obstacle next cycle
            twists[k + 1 : k + 2, :3] = -np.linalg.norm(tw[:3]) * out.nearest_normal
        qdot = out.qdot
        if not np.all(np.isfinite(qdot)) or not np.all(np.isfinite(out.twist_executed)):
            counts["non_finite"] += 1
            break
        ratio = float(np.max(np.abs(qdot) / vlim))
        worst_speed = max(worst_speed, ratio)
        if ratio > 1.0 + VELOCITY_RTOL:
            counts["velocity_limit"] += 1
        q = q + qdot * sc.limits.dt_s
        if np.any(q < model.lower_rad) or np.any(q > model.upper_rad):
            counts["joint_limit"] += 1
        d = clearance(model, hs, tz, forward_kinematics(model, q))
        worst_d = min(worst_d, d)
        if d < -PENETRATION_TOL_M:
            counts["penetration"] += 1
    return {"counts": counts, "min_distance_m": worst_d, "max_speed_frac": worst_speed,
            "clearance_m": sc.limits.clearance_m}  # fmt: skip


def property_run(n_per_robot: int, seed: int = 0, steps: int = 30) -> dict[str, Any]:
    """`n_per_robot` scenarios for each robot; counts per kind per robot."""
    out: dict[str, Any] = {}
    for r_i, robot in enumerate(ROBOTS):
        rng = np.random.default_rng(np.random.SeedSequence([seed, r_i]))
        counts = dict.fromkeys(KINDS, 0)
        failing: list[int] = []
        min_d = math.inf
        max_speed = 0.0
        variants = dict.fromkeys(VARIANTS, 0)
        for i in range(n_per_robot):
            sc = random_scenario(robot, rng, steps)
            variants[sc.variant] += 1
            res = run_scenario(sc)
            bad = False
            for k, v in res["counts"].items():
                counts[k] += int(v > 0)
                bad |= v > 0
            if bad:
                failing.append(i)
            min_d = min(min_d, res["min_distance_m"])
            max_speed = max(max_speed, res["max_speed_frac"])
        out[robot] = {
            "scenarios": n_per_robot,
            "steps": steps,
            "scenarios_violating": dict(counts),
            "failing_indices": failing[:20],
            "min_distance_m": min_d,
            "clearance_m": _limits_for(robot).clearance_m,
            "max_joint_speed_frac": max_speed,
            "variants": variants,
        }
    return out
