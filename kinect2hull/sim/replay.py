"""Box-and-bottle contour-following replay: a scripted operator drives a simulated arm.

The thesis demo (seed ch. 2): the operator pushes the JACO's effector toward and
along the objects with a joystick; the sliding filter makes the hand trace the box,
then the bottle, then a complete contour around both. Here the operator is scripted
from the objects found in the hull set (footprint polygons, heights), never from the
scene's ground truth, so the same script runs on any tabletop scan. Pure core: no
files; `kinect2hull.replay_stage` reads the hulls and writes the outputs.

The operator (`operator_twist`) behaves like a person with a joystick who sees the
hand but does not know the exact geometry: in a contour phase it aims at the
object's footprint shrunk by `aim_inset_m` (a little *inside* the object), commanding
`v_op` along the contour plus an inward push at `push_angle_deg`, and a height hold
toward `z_aim` (below what the hand can reach near the table, so it also presses
into the box/table corner). It keeps the hand pointing down with a weak orientation
hold, as a person would re-level it. Transit phases go straight to via points above
the objects. The world frame is the robot base frame (z up, table top z = 0).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.spatial import ConvexHull

from ..collision import HullSet, query
from ..control import ControlInputs, Environment, controller, make_params, table
from ..hulls import Hull
from ..robots import RobotModel
from ..robots.dh import ee_pose, forward_kinematics, jacobian, within_limits
from ..robots.singularities import singular_values


@dataclass(frozen=True)
class OperatorConfig:
    """The scripted operator of the demo."""

    speed_m_s: float = 0.06
    """v_op: joystick speed (m/s); JACO's Cartesian limit is ~0.2 m/s."""
    push_angle_deg: float = 30.0
    """How much the operator pushes into the object while moving along it."""
    aim_inset_m: float = 0.01
    """The operator aims this far inside the object's footprint (metres)."""
    push_band_m: float = 0.03
    """Off the aim path by less than this, the inward push fades (no chatter in free
    gaps of the combined contour)."""
    height_gain_1_s: float = 2.0
    """Height hold gain (1/s), capped at speed_m_s."""
    orientation_gain_1_s: float = 1.0
    """Orientation hold gain (1/s) toward the hand-down orientation."""
    hold_yaw: bool = True
    """Also hold the yaw about the vertical (False: only keep the hand pointing
    down and leave the yaw to the controller; on the demo that lets the JACO wrist
    wander and wedge the arm between box and bottle, so True by default)."""
    contour_height_frac: float = 0.4
    """Contour height = this fraction of the object's height (metres above table)..."""
    contour_height_min_m: float = 0.01
    """...but at least this: the operator aims the fingertips this close to the table."""
    transit_clearance_m: float = 0.12
    """Via points are this far above the tallest object."""
    goal_tol_m: float = 0.01
    """A via point is reached within this distance."""
    dt_s: float = 0.01
    """Period at which the operator is sampled (s) (= the command period)."""
    stuck_fraction: float = 0.15
    """Contour progress slower than this fraction of speed_m_s (smoothed over
    ~0.5 s) makes the operator lift the hand until it moves again."""
    timeout_factor: float = 3.0
    """A phase is abandoned after this many times its nominal duration."""
    give_up_s: float = 8.0
    """...or when the effector has moved less than give_up_m in this long: the
    operator gives up on a contour the arm does not follow (a stalled controller)."""
    give_up_m: float = 0.01
    """Least effector motion over give_up_s that counts as progress."""
    reach_min_m: float = 0.25
    """Objects whose footprint comes closer than this to the base axis are skipped."""
    reach_max_m: float = 0.70
    """Objects whose footprint (plus the standoff) goes beyond this horizontal radius
    are skipped: JACO's reach with the hand pointing down near the table."""
    standoff_m: float = 0.09
    """Expected tool-point standoff from a face while sliding (clearance + finger
    radius + margin), used to place start points and check reach."""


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
    """One step of the script. kind "goto" (via point `target` (3,)) or "contour"
    (polygon `aim` (k, 2) CCW, height `z_aim_m`). nominal_s: expected duration."""

    name: str
    kind: str
    target: np.ndarray = field(default_factory=lambda: np.zeros(3))
    aim: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    z_aim_m: float = 0.0
    nominal_s: float = 10.0
    perimeter_m: float = 0.0


def _ccw_hull(xy: np.ndarray) -> np.ndarray:
    hull = ConvexHull(xy)
    return xy[hull.vertices]  # scipy returns 2-D hull vertices counter-clockwise


def scene_objects(hulls: Sequence[Hull]) -> list[SceneObject]:
    """Group hulls by object id: footprint polygon, top, centroid."""
    out = []
    for obj in sorted({int(h.object) for h in hulls}):
        verts = np.vstack([h.vertices for h in hulls if int(h.object) == obj])
        out.append(
            SceneObject(
                obj, _ccw_hull(verts[:, :2]), float(verts[:, 2].max()), verts.mean(0)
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


def hand_down_rotation(p: np.ndarray) -> np.ndarray:
    """Tool frame → world with tool z down and tool x radial (away from the base)."""
    z = np.array([0.0, 0.0, -1.0])
    x = np.array([p[0], p[1], 0.0])
    nx = np.linalg.norm(x)
    x = x / nx if nx > 1e-9 else np.array([1.0, 0.0, 0.0])
    y = np.cross(z, x)
    return np.column_stack((x, y, z))


def _rot_error(r_target: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Rotation vector (3,) of r_target rᵀ (world frame, small-angle safe)."""
    e = r_target @ r.T
    w = 0.5 * np.array([e[2, 1] - e[1, 2], e[0, 2] - e[2, 0], e[1, 0] - e[0, 1]])
    s = np.linalg.norm(w)
    c = 0.5 * (np.trace(e) - 1.0)
    ang = math.atan2(s, c)
    return w * (ang / s) if s > 1e-12 else w


def solve_ik(
    model: RobotModel,
    position: np.ndarray,
    rotation: np.ndarray,
    q0: np.ndarray,
    iterations: int = 300,
) -> tuple[np.ndarray, float]:
    """Damped least-squares IK of the tool pose; returns (q, residual m + rad)."""
    q = np.array(q0, dtype=np.float64)
    err = np.inf
    for _ in range(iterations):
        pose = ee_pose(model, q)
        e = np.r_[position - pose[:3, 3], _rot_error(rotation, pose[:3, :3])]
        err = float(np.linalg.norm(e))
        if err < 1e-7:
            break
        jac = jacobian(model, q)
        dq = jac.T @ np.linalg.solve(jac @ jac.T + 1e-4 * np.eye(6), e)
        q = q + np.clip(dq, -0.2, 0.2)
    return q, err


def start_configuration(model: RobotModel, position: np.ndarray) -> np.ndarray:
    """A hand-down IK solution at `position` (3,): seeds are the named "home"
    configuration with joint 1 swept over 12 angles; the best-conditioned converged
    solution within the limits wins. ValueError if none converges."""
    base = (
        model.configuration("home")
        if "home" in model.configurations
        else np.zeros(model.n_joints)
    )
    rot = hand_down_rotation(position)
    best, best_s = None, -1.0
    for a in np.linspace(0.0, 2 * np.pi, 12, endpoint=False):
        q0 = base.copy()
        q0[0] += a
        q, err = solve_ik(model, position, rot, q0)
        if err > 1e-5 or not within_limits(model, q):
            continue
        s = float(singular_values(jacobian(model, q), 0.2)[-1])
        if s > best_s:
            best, best_s = q, s
    if best is None:
        raise ValueError(f"no hand-down start configuration at {np.round(position, 3)}")
    return best


@dataclass(frozen=True)
class Script:
    """The operator's plan: phases, start configuration, objects used and skipped."""

    phases: tuple[Phase, ...]
    q_start: np.ndarray
    objects: tuple[SceneObject, ...]
    skipped: tuple[tuple[int, str], ...]


def _reach_problem(obj: SceneObject, op: OperatorConfig) -> str | None:
    r = np.linalg.norm(obj.footprint, axis=1)
    if r.min() < op.reach_min_m:
        return f"comes within {r.min():.2f} m of the base axis (< {op.reach_min_m} m)"
    if r.max() + op.standoff_m > op.reach_max_m:
        return (
            f"reaches {r.max():.2f} m from the base; contour needs "
            f"{r.max() + op.standoff_m:.2f} m > reach {op.reach_max_m} m"
        )
    return None


def _contour_height(obj: SceneObject, op: OperatorConfig) -> float:
    return max(op.contour_height_frac * obj.top_m, op.contour_height_min_m)


def build_script(
    model: RobotModel,
    hulls: Sequence[Hull],
    op: OperatorConfig = OperatorConfig(),
    phases: str = "full",
) -> Script:
    """The box-bottle demo script for the objects of `hulls`.

    phases : "full" (each reachable object's contour in order of object id, then the
    combined contour of all of them) or "first" (only the first object's contour:
    the short script the tests use).
    """
    objs = scene_objects(hulls)
    skipped = []
    usable = []
    for o in objs:
        why = _reach_problem(o, op)
        if why is None:
            usable.append(o)
        else:
            skipped.append((o.object, why))
    if not usable:
        raise ValueError("no object of the hull set is within the arm's reach")
    z_safe = max(o.top_m for o in usable) + op.transit_clearance_m
    v = op.speed_m_s
    contours: list[tuple[str, np.ndarray, float]] = []
    for o in usable:
        contours.append(
            (f"contour-object{o.object}", o.footprint, _contour_height(o, op))
        )
    if phases == "first":
        contours = contours[:1]
    elif phases == "full":
        if len(usable) > 1:
            allxy = np.vstack([o.footprint for o in usable])
            contours.append(
                (
                    "contour-all",
                    _ccw_hull(allxy),
                    min(_contour_height(o, op) for o in usable),
                )
            )
    else:
        raise ValueError(f"phases: expected 'full' or 'first', got {phases!r}")

    out: list[Phase] = []
    q_start = None
    for k, (name, poly, z) in enumerate(contours):
        aim = inset_polygon(poly, op.aim_inset_m)
        start_xy = _start_xy(poly, op)
        start = np.r_[start_xy, max(z, op.contour_height_min_m) + 0.03]
        above = np.r_[start_xy, z_safe]
        per = perimeter(aim) + 2 * math.pi * op.standoff_m
        if k == 0:
            q_start = start_configuration(model, above)
        else:
            prev = out[-1]
            lift = np.r_[prev_end_xy(prev), z_safe]
            out.append(Phase(f"lift-{k}", "goto", target=lift, nominal_s=z_safe / v + 2))
            out.append(Phase(f"transit-{k}", "goto", target=above, nominal_s=1.0 / v))
        out.append(Phase(f"descend-{k}", "goto", target=start, nominal_s=z_safe / v + 2))
        out.append(
            Phase(name, "contour", aim=aim, z_aim_m=z, nominal_s=per / v, perimeter_m=per)
        )
    return Script(tuple(out), np.asarray(q_start), tuple(usable), tuple(skipped))


def _start_xy(poly: np.ndarray, op: OperatorConfig) -> np.ndarray:
    """Contour start: off the object's side at the same distance from the base as
    its centre (counter-clockwise about the base axis). A hand-down JACO is well
    conditioned there; the side facing the base is near its wrist singularity and
    the far side is out of reach at transit height."""
    c = poly.mean(axis=0)
    r = np.linalg.norm(poly - c, axis=1).max()
    side = np.array([-c[1], c[0]]) / max(np.linalg.norm(c), 1e-9)
    return c + side * (r + op.standoff_m)


def prev_end_xy(phase: Phase) -> np.ndarray:
    """Where a contour phase ends in xy (its start side; the loop closes there)."""
    return _start_xy(phase.aim, OperatorConfig())


@dataclass
class _Progress:
    """Mutable bookkeeping of the running phase (local to `run`)."""

    index: int = 0
    t_start: float = 0.0
    s_prev: float | None = None
    travelled: float = 0.0
    rate: float = 1.0  # smoothed progress speed along the aim path (m/s)
    lifting: bool = False


def operator_twist(
    phase: Phase, pose: np.ndarray, op: OperatorConfig, prog: _Progress
) -> tuple[np.ndarray, bool]:
    """The operator's twist (6,) for the current tool pose (4, 4); and phase done?"""
    p = pose[:3, 3]
    if op.hold_yaw:
        w = op.orientation_gain_1_s * _rot_error(hand_down_rotation(p), pose[:3, :3])
    else:  # tilt the tool z axis back to vertical; no yaw command
        w = op.orientation_gain_1_s * np.cross(pose[:3, 2], np.array([0.0, 0.0, -1.0]))
    v = op.speed_m_s
    if phase.kind == "goto":
        e = phase.target - p
        dist = float(np.linalg.norm(e))
        if prog.s_prev is not None:
            prog.rate += 0.02 * ((prog.s_prev - dist) / op.dt_s - prog.rate)
        prog.s_prev = dist
        # reached, or close and no longer getting closer (held off by an obstacle)
        if dist < op.goal_tol_m or (dist < 0.05 and prog.rate < 0.1 * v):
            return np.zeros(6), True
        lin = e / dist * min(v, 2.0 * dist + 0.01)
        return np.r_[lin, w], False
    # contour: along the aim polygon, pushing inward, holding the height
    cp, dist, s, inside = closest_on_polygon(phase.aim, p[:2])
    per_aim = perimeter(phase.aim)
    if prog.s_prev is not None:
        ds = s - prog.s_prev
        ds -= per_aim * round(ds / per_aim)  # unwrap across vertex 0
        prog.travelled += ds
        prog.rate += 0.02 * (ds / op.dt_s - prog.rate)  # ~0.5 s smoothing
    prog.s_prev = s
    # a person whose hand is stuck in a gap it does not fit lifts it over the
    # obstruction, then comes back down once it moves again
    if prog.rate < op.stuck_fraction * op.speed_m_s:
        prog.lifting = True
    elif prog.rate > 0.5 * op.speed_m_s:
        prog.lifting = False
    if prog.travelled >= per_aim:
        return np.zeros(6), True
    if dist > 1e-9:
        n_out = (p[:2] - cp) / dist if not inside else (cp - p[:2]) / dist
    else:
        n_out = p[:2] - phase.aim.mean(axis=0)
        n_out = n_out / max(np.linalg.norm(n_out), 1e-12)
    tang = np.array([-n_out[1], n_out[0]])  # CCW
    push = math.tan(math.radians(op.push_angle_deg)) * min(1.0, dist / op.push_band_m)
    if prog.lifting:
        push = 0.0  # lifting straight up beside the face, not over the object
    sgn = 1.0 if not inside else -1.0
    d_xy = tang - sgn * push * n_out
    d_xy = d_xy / np.linalg.norm(d_xy) * v
    vz = float(np.clip(op.height_gain_1_s * (phase.z_aim_m - p[2]), -v, v))
    if prog.lifting:
        vz = 0.5 * v
    return np.r_[d_xy, vz, w], False


@dataclass(frozen=True)
class PhaseResult:
    name: str
    kind: str
    completed: bool
    t_start_s: float
    t_end_s: float


@dataclass(frozen=True)
class Run:
    """One controller's replay: per-cycle records (arrays over T cycles) + phases.

    t_s (T,), q (T, n), ee (T, 3), twist_cmd (T, 6), twist_exec (T, 6),
    min_hull_m (T,) smallest signed distance robot ↔ hulls (independent check),
    min_all_m (T,) including the table, link_min_m (T, n+1) per link,
    n_active (T,), phase (T,) int, sigma_min (T,), contact_normals: list of (c, 3)
    world normals of the contacts within the contact band, per cycle.
    """

    controller: str
    t_s: np.ndarray
    q: np.ndarray
    ee: np.ndarray
    twist_cmd: np.ndarray
    twist_exec: np.ndarray
    min_hull_m: np.ndarray
    min_all_m: np.ndarray
    link_min_m: np.ndarray
    n_active: np.ndarray
    phase: np.ndarray
    sigma_min: np.ndarray
    contact_normals: tuple[np.ndarray, ...]
    phases: tuple[PhaseResult, ...]
    active_counts: dict[str, int]


@dataclass(frozen=True)
class ReplayConfig:
    """Replay settings."""

    dt_s: float = 0.01
    """JACO's 100 Hz velocity command period (s); also the controllers' Δt."""
    contact_band_m: float = 0.005
    """A cycle is "in contact" when the smallest distance is within clearance + this."""
    table_height_m: float = 0.0
    """Table top z (m) in the world (= robot base) frame."""
    operator: OperatorConfig = field(default_factory=OperatorConfig)


def evaluate_distances(
    model: RobotModel, hullset: HullSet, table_z: float, q: np.ndarray, band_m: float
) -> tuple[float, float, np.ndarray, np.ndarray]:
    """Independent distance check: (min to hulls, min incl. table, per-link min
    (n+1,), normals (c, 3) of the pairs within band_m of the overall minimum's
    clearance band)."""
    frames = forward_kinematics(model, q)
    k = model.capsule_links.shape[0]
    sel = frames[model.geometry_links[: 2 * k]]
    caps = ((sel[:, :3, :3] @ model.geometry_local_m[: 2 * k, :, None])[:, :, 0]
            + sel[:, :3, 3]).reshape(k, 2, 3)  # fmt: skip
    res = query(hullset, caps, model.capsule_radii_m, None, None, 0.5)
    d_caps = res.distance.min(axis=1) if res.distance.shape[1] else np.full(k, np.inf)
    table_d = np.minimum(caps[:, 0, 2], caps[:, 1, 2]) - table_z - model.capsule_radii_m
    table_d = np.where(np.isin(model.capsule_links, (0, 1)), np.inf, table_d)
    link_min = np.full(model.n_joints + 1, np.inf)
    both = np.minimum(d_caps, table_d)
    np.minimum.at(link_min, model.capsule_links, both)
    dmin_hull = float(d_caps.min())
    dmin_all = float(both.min())
    near = res.distance < band_m
    normals = [res.normal[near]]
    if np.any(table_d < band_m):
        normals.append(np.array([[0.0, 0.0, 1.0]]))
    return dmin_hull, dmin_all, link_min, np.vstack(normals)


def run(
    model: RobotModel,
    hulls: Sequence[Hull],
    name: str,
    script: Script,
    cfg: ReplayConfig = ReplayConfig(),
    params: Any = None,
    max_time_s: float | None = None,
) -> Run:
    """Replay `script` with controller `name` ("sliding" | "spring-damper" | "servo")."""
    ctl = controller(name)
    params = make_params(name, model) if params is None else params
    hullset = HullSet.from_hulls(list(hulls))
    env = Environment(hullset=hullset, planes=(table(cfg.table_height_m),))
    clearance = params.config.limits.clearance_m
    band = clearance + cfg.contact_band_m
    q = np.array(script.q_start, dtype=np.float64)
    state = ctl.initial_state(params, q)
    op = cfg.operator
    budget = sum(p.nominal_s * op.timeout_factor for p in script.phases)
    t_max = budget if max_time_s is None else min(budget, max_time_s)
    keys = ("t", "q", "ee", "cmd", "exe", "mh", "ma", "lm", "na", "ph", "sg", "cn")
    rec: dict[str, list] = {k: [] for k in keys}
    phases: list[PhaseResult] = []
    prog = _Progress()
    active_counts: dict[str, int] = {}
    t = 0.0
    dt = cfg.dt_s
    n_steps = 0
    while prog.index < len(script.phases) and t < t_max:
        phase = script.phases[prog.index]
        pose = ee_pose(model, q)
        twist, done = operator_twist(phase, pose, op, prog)
        timed_out = t - prog.t_start > phase.nominal_s * op.timeout_factor
        lag = int(round(op.give_up_s / dt))
        if not timed_out and t - prog.t_start > op.give_up_s and len(rec["ee"]) > lag:
            moved = np.linalg.norm(pose[:3, 3] - rec["ee"][-lag])
            timed_out = bool(moved < op.give_up_m)
        if done or timed_out:
            phases.append(
                PhaseResult(phase.name, phase.kind, bool(done), prog.t_start, t)
            )
            prog = _Progress(index=prog.index + 1, t_start=t)
            continue
        out, state = ctl.step(params, state, ControlInputs(q, twist, env))
        for lab in out.active:
            key = lab.split(":")[-1] if ":" in lab else lab
            active_counts[key] = active_counts.get(key, 0) + 1
        mh, ma, lm, cn = evaluate_distances(model, hullset, cfg.table_height_m, q, band)
        rec["t"].append(t)
        rec["q"].append(q.copy())
        rec["ee"].append(pose[:3, 3].copy())
        rec["cmd"].append(twist)
        rec["exe"].append(out.twist_executed)
        rec["mh"].append(mh)
        rec["ma"].append(ma)
        rec["lm"].append(lm)
        rec["na"].append(out.n_active)
        rec["ph"].append(prog.index)
        rec["sg"].append(out.sigma_min)
        rec["cn"].append(cn)
        q = q + out.qdot * dt  # the arm tracks joint velocities exactly at 100 Hz
        t = round((n_steps + 1) * dt, 9)
        n_steps += 1
    while prog.index < len(script.phases):  # phases never started (time budget)
        left = script.phases[prog.index]
        phases.append(PhaseResult(left.name, left.kind, False, t, t))
        prog = _Progress(index=prog.index + 1, t_start=t)
    n = model.n_joints
    return Run(
        controller=name,
        t_s=np.array(rec["t"]),
        q=np.array(rec["q"]).reshape(-1, n),
        ee=np.array(rec["ee"]).reshape(-1, 3),
        twist_cmd=np.array(rec["cmd"]).reshape(-1, 6),
        twist_exec=np.array(rec["exe"]).reshape(-1, 6),
        min_hull_m=np.array(rec["mh"]),
        min_all_m=np.array(rec["ma"]),
        link_min_m=np.array(rec["lm"]).reshape(-1, n + 1),
        n_active=np.array(rec["na"], dtype=np.int64),
        phase=np.array(rec["ph"], dtype=np.int64),
        sigma_min=np.array(rec["sg"]),
        contact_normals=tuple(rec["cn"]),
        phases=tuple(phases),
        active_counts=active_counts,
    )


def _tangential(v: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """v (3,) minus its components in the span of `normals` (c, 3)."""
    if len(normals) == 0:
        return v
    u, s, _ = np.linalg.svd(normals.T, full_matrices=False)
    basis = u[:, s > 1e-6 * max(s.max(), 1e-12)]
    return v - basis @ (basis.T @ v)


def metrics(
    run_: Run, model: RobotModel, clearance_m: float, cfg: ReplayConfig = ReplayConfig()
) -> dict[str, Any]:
    """The replay's figures (see the module doc of `kinect2hull.replay_stage`)."""
    dt = cfg.dt_s
    d = run_.min_all_m
    contact = d < clearance_m + cfg.contact_band_m
    pen = d < 0
    pen_events = int(np.sum(pen[1:] & ~pen[:-1]) + (1 if pen.size and pen[0] else 0))
    t_cmd, t_exe = 0.0, 0.0
    for i in np.flatnonzero(contact):
        nrm = run_.contact_normals[i]
        t_cmd += float(np.linalg.norm(_tangential(run_.twist_cmd[i, :3], nrm)))
        t_exe += float(np.linalg.norm(_tangential(run_.twist_exec[i, :3], nrm)))
    retention = t_exe / t_cmd if t_cmd > 0 else None
    # oscillation: sign changes of ḋ (deadband 2 mm/s) per second in contact
    ddot = np.diff(d) / dt if d.size > 1 else np.zeros(0)
    in_c = contact[1:] & contact[:-1]
    sig = np.sign(np.where(np.abs(ddot) > 0.002, ddot, 0.0))[in_c]
    sig = sig[sig != 0]
    changes = int(np.sum(sig[1:] != sig[:-1])) if sig.size > 1 else 0
    t_contact = float(contact.sum() * dt)
    err = (d - clearance_m)[contact]
    lo, hi = model.lower_rad, model.upper_rad
    fin = np.isfinite(lo) | np.isfinite(hi)
    if fin.any() and len(run_.q):
        margin = np.minimum(run_.q[:, fin] - lo[fin], hi[fin] - run_.q[:, fin])
        jl_margin = float(margin.min())
    else:
        jl_margin = None
    contours = [p for p in run_.phases if p.kind == "contour"]
    all_done = all(p.completed for p in run_.phases)
    link_names = model.link_names
    link_min = (
        run_.link_min_m.min(axis=0)
        if len(run_.link_min_m)
        else np.full(len(link_names), np.inf)
    )
    speed_cmd = np.linalg.norm(run_.twist_cmd[:, :3], axis=1)
    speed_exe = np.linalg.norm(run_.twist_exec[:, :3], axis=1)
    stalled = (speed_cmd > 0.01) & (speed_exe < 0.1 * speed_cmd)
    return {
        "penetrations": pen_events,
        "penetration_cycles": int(pen.sum()),
        "min_clearance_m": float(d.min()) if d.size else None,
        "min_clearance_hulls_m": float(run_.min_hull_m.min()) if d.size else None,
        "min_clearance_per_link_m": {
            link_names[i]: (float(v) if np.isfinite(v) else None)
            for i, v in enumerate(link_min)
        },
        "tangential_speed_retention": retention,
        "completion_time_s": float(run_.t_s[-1] + dt)
        if all_done and len(run_.t_s)
        else None,
        "completed": all_done,
        "contours_completed": sum(p.completed for p in contours),
        "contours": len(contours),
        "phases": [
            {
                "name": p.name,
                "completed": p.completed,
                "duration_s": round(p.t_end_s - p.t_start_s, 3),
            }
            for p in run_.phases
        ],
        "oscillation_per_s": changes / t_contact if t_contact > 0 else 0.0,
        "time_sliding_s": t_contact,
        "contour_error_rms_m": float(np.sqrt(np.mean(err**2))) if err.size else None,
        "contour_error_max_m": float(np.abs(err).max()) if err.size else None,
        "joint_limit_margin_rad": jl_margin,
        "min_singular_value": float(run_.sigma_min.min()) if d.size else None,
        "stall_time_s": float(stalled.sum() * dt),
        "duration_s": float(len(run_.t_s) * dt),
        "path_length_m": float(np.linalg.norm(np.diff(run_.ee, axis=0), axis=1).sum()),
        "active_constraint_cycles": dict(sorted(run_.active_counts.items())),
    }
