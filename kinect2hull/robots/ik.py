"""Inverse kinematics of a tool point with the hand pointing down within a tilt cone.

The contour demo needs to know *before* it moves whether the arm can put its tool point
at a place with the hand pointing down (tilted by at most a cone angle), inside its
joint limits and away from its singularities, and which configuration does it. Pure
functions on a `RobotModel`; world = base frame, z up.

Orientation convention (`tilted_down_rotation`): tool z points down, tool x radial
(horizontal, away from the base axis), tilted about the tangential axis by `tilt`:
tilt > 0 turns the tool tip outward (the wrist comes back toward the base, which
extends the reach), tilt < 0 inward. An arm that is symmetric about its first joint
(JACO, UR5) then reaches a pose iff it reaches every rotated copy of it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .capsules import distance_to_segments
from .dh import RobotModel, forward_kinematics, jacobian, within_limits
from .singularities import singular_values, singularity_measures

#: Converged when position (m) + orientation (rad) error is below this.
IK_TOL = 1e-6
#: Largest joint step per DLS iteration (rad): keeps the iteration on one branch.
IK_STEP_RAD = 0.2
#: DLS damping² (m² + rad²): small, the targets are well inside the workspace.
IK_DAMPING = 1e-4
#: An attempt stops when 10 iterations gained less than 2 %: the target is out of
#: reach (inside the workspace DLS from a nearby seed converges in a few iterations).
IK_STALL_ITERATIONS = 10


@dataclass(frozen=True)
class ReachConfig:
    """What counts as reachable."""

    tilt_cone_deg: float = 25.0
    """Largest tilt of the tool axis from straight down (degrees)."""
    tilt_step_deg: float = 5.0
    """Tilts tried: 0, ±step, ±2 step, … up to the cone (smallest |tilt| wins)."""
    joint_margin_rad: float = 0.1
    """Finite joint limits must be kept by this much (rad); the controllers keep
    0.05 rad, the rest is room to move."""
    singularity_margin: dict | None = None
    """name → least |measure| (the measure's unit). None: the sliding filter's d_min
    per family + 0.03 (`control.limitations.LimitationConfig.singularity_min`)."""
    self_clearance_m: float = 0.02
    """Wrist and hand capsules must stay this far from the base and shoulder ones."""
    branch: tuple[tuple[str, float], ...] | None = None
    """name → required sign (+1 / -1) of the family's measure, or None (any side).
    The controllers keep every singularity's d_min and so never cross one: a solution
    on its other side is not reachable from a start on this side."""
    iterations: int = 80
    """DLS iterations per attempt."""

    def __post_init__(self) -> None:
        if not 0.0 <= self.tilt_cone_deg < 90.0:
            raise ValueError(f"tilt_cone_deg: expected 0..90, got {self.tilt_cone_deg}")
        if not self.tilt_step_deg > 0:
            raise ValueError(f"tilt_step_deg: must be > 0, got {self.tilt_step_deg}")


@dataclass(frozen=True)
class Reach:
    """One reachability answer. ok : reachable. q : (n,) the configuration (the best
    attempt when not ok). tilt_rad : the tilt used. reason : why not ("" when ok)."""

    ok: bool
    q: np.ndarray
    tilt_rad: float
    reason: str


def tilted_down_rotation(p: np.ndarray, tilt_rad: float = 0.0) -> np.ndarray:
    """Tool frame → world (3, 3): z down, x radial through `p` (3,) or (2,), tilted
    outward by `tilt_rad` about the tangential tool y axis."""
    x = np.array([p[0], p[1], 0.0], dtype=np.float64)
    nx = float(np.linalg.norm(x))
    x = x / nx if nx > 1e-9 else np.array([1.0, 0.0, 0.0])
    c, s = math.cos(tilt_rad), math.sin(tilt_rad)
    down = np.array([0.0, 0.0, -1.0])
    up = -down
    z = c * down + s * x
    xx = c * x + s * up
    y = np.cross(z, xx)
    return np.column_stack((xx, y, z))


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a × b for (3,) a and (3,) or (3, n) b (np.cross is slow on tiny arrays)."""
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


def rotation_error(r_target: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Rotation vector (3,) of r_target rᵀ, world frame (small-angle safe)."""
    e = r_target @ r.T
    w = 0.5 * np.array([e[2, 1] - e[1, 2], e[0, 2] - e[2, 0], e[1, 0] - e[0, 1]])
    s = math.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
    ang = math.atan2(s, 0.5 * (e[0, 0] + e[1, 1] + e[2, 2] - 1.0))
    return w * (ang / s) if s > 1e-12 else w


def tool_pose(
    model: RobotModel, q: np.ndarray, tool_local: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(tool point (3,), tool rotation (3, 3)) at q; tool_local in the flange frame."""
    f = forward_kinematics(model, q)[-1] @ model.tool_transform
    return f[:3, :3] @ tool_local + f[:3, 3], f[:3, :3]


def tool_jacobian(model: RobotModel, q: np.ndarray, tool_local: np.ndarray) -> np.ndarray:
    """(6, n) twist Jacobian of the tool point: v_tool = v_ee + ω × (R t)."""
    jac = jacobian(model, q).copy()
    f = forward_kinematics(model, q)[-1] @ model.tool_transform
    r = f[:3, :3] @ tool_local
    jac[:3] -= _cross(r, jac[3:])  # v += ω × r = -r × ω
    return jac


def solve_tool_pose(
    model: RobotModel,
    tool_local: np.ndarray,
    position: np.ndarray,
    rotation: np.ndarray,
    q0: np.ndarray,
    iterations: int = 80,
) -> tuple[np.ndarray, float]:
    """Damped least-squares IK of the tool pose; returns (q, residual m + rad)."""
    q = np.array(q0, dtype=np.float64)
    tool_local = np.asarray(tool_local, dtype=np.float64)
    err = math.inf
    history: list[float] = []
    eye = IK_DAMPING * np.eye(6)
    e = np.zeros(6)
    for it in range(iterations):
        frames = forward_kinematics(model, q)
        f = frames[-1] @ model.tool_transform
        r = f[:3, :3] @ tool_local
        e[:3] = position - (r + f[:3, 3])
        e[3:] = rotation_error(rotation, f[:3, :3])
        err = math.sqrt(float(e @ e))
        if err < IK_TOL:
            break
        history.append(err)
        # stagnating far from the target: out of reach (DLS converges fast inside)
        if it >= IK_STALL_ITERATIONS and err > 0.98 * history[-IK_STALL_ITERATIONS]:
            break
        jac = jacobian(model, q, frames).copy()
        jac[:3] -= _cross(r, jac[3:])
        dq = jac.T @ np.linalg.solve(jac @ jac.T + eye, e)
        q = q + np.clip(dq, -IK_STEP_RAD, IK_STEP_RAD)
    return q, err


def singularity_margins(cfg: ReachConfig) -> dict:
    """name → least |measure| a reachable configuration keeps (`ReachConfig`)."""
    if cfg.singularity_margin is not None:
        return dict(cfg.singularity_margin)
    from ..control.limitations import LimitationConfig  # data only, no cycle

    return {k: v + 0.03 for k, v in LimitationConfig().singularity_min}


def _self_distance(model: RobotModel, q: np.ndarray) -> float:
    """Smallest surface distance (m) of the wrist/hand capsules (links >= 4) to the
    base and shoulder capsules (links 0, 1); +inf when the model has neither. The
    wrist/hand axes are sampled at 9 points (the error is far below the margin)."""
    links = model.capsule_links
    near = np.flatnonzero(np.isin(links, (0, 1)))
    far = np.flatnonzero(links >= 4)
    if not len(near) or not len(far):
        return math.inf
    frames = forward_kinematics(model, q)[links]
    seg = model.capsule_segments_local_m
    placed = (frames[:, None, :3, :3] @ seg[..., None])[..., 0] + frames[:, None, :3, 3]
    t = np.linspace(0.0, 1.0, 9)[None, :, None]
    pts = placed[far, :1] + t * (placed[far, 1:] - placed[far, :1])  # (f, 9, 3)
    d = distance_to_segments(pts.reshape(-1, 3), placed[near, 0], placed[near, 1])
    rad = model.capsule_radii_m
    d = d.reshape(len(far), 9, len(near)).min(axis=1) - rad[far, None] - rad[None, near]
    return float(d.min())


def check_configuration(model: RobotModel, q: np.ndarray, cfg: ReachConfig) -> str:
    """ "" when q keeps the joint, singularity and self-clearance margins, else why."""
    lo, hi = model.lower_rad, model.upper_rad
    m = cfg.joint_margin_rad
    bad = (q < lo + m) | (q > hi - m)
    if bad.any():
        j = int(np.flatnonzero(bad)[0])
        return f"joint {model.joint_names[j]} at its limit"
    meas = singularity_measures(model, q)
    for name, least in singularity_margins(cfg).items():
        if name in meas and abs(meas[name]) < least:
            return f"{name} singularity"
    for name, sign in cfg.branch or ():
        if name in meas and meas[name] * sign < 0:
            return f"{name} singularity between it and the start (other {name} branch)"
    if _self_distance(model, q) < cfg.self_clearance_m:
        return "hand against the arm's own base"
    return ""


def _tilts(cfg: ReachConfig) -> list[float]:
    n = int(math.floor(cfg.tilt_cone_deg / cfg.tilt_step_deg + 1e-9))
    out = [0.0]
    for k in range(1, n + 1):
        out += [k * cfg.tilt_step_deg, -k * cfg.tilt_step_deg]
    if cfg.tilt_cone_deg - n * cfg.tilt_step_deg > 1e-6:
        out += [cfg.tilt_cone_deg, -cfg.tilt_cone_deg]
    return [math.radians(t) for t in out]


def reach(
    model: RobotModel,
    tool_local: np.ndarray,
    position: np.ndarray,
    seeds: list[np.ndarray],
    cfg: ReachConfig = ReachConfig(),
    prefer_tilt_rad: float | None = None,
) -> Reach:
    """Can the tool point be at `position` (3,) with the hand down within the cone?

    Tilts are tried from the smallest |tilt| (after `prefer_tilt_rad`, e.g. the
    neighbouring sample's, when given), each from every seed configuration (n,); the first
    converged solution that keeps the margins wins. Not reachable: the reason of the
    attempt that came closest (out of reach / joint limit / singularity / base).
    """
    position = np.asarray(position, dtype=np.float64)
    tilts = _tilts(cfg)
    if prefer_tilt_rad is not None:  # the neighbour's tilt first, then from 0 up
        tilts.sort(key=lambda t: abs(t - prefer_tilt_rad) > 1e-9)
    best_q, best_err, why = np.asarray(seeds[0], dtype=np.float64), math.inf, ""
    for tilt in tilts:
        rot = tilted_down_rotation(position, tilt)
        for seed in seeds:
            q, err = solve_tool_pose(
                model, tool_local, position, rot, seed, cfg.iterations
            )
            if err > 1e-5:
                if best_err == math.inf or (why == "" and err < best_err):
                    best_q, best_err = q, err
                continue
            problem = check_configuration(model, q, cfg)
            if not problem:
                return Reach(True, q, tilt, "")
            best_q, best_err, why = q, 0.0, problem
    if not why:
        r = float(np.hypot(position[0], position[1]))
        why = (
            f"out of reach ({r:.2f} m from the base axis at z = {position[2]:.2f} m, "
            f"tilt <= {cfg.tilt_cone_deg:g} deg)"
        )
    return Reach(False, best_q, 0.0, why)


def facing_seed(
    model: RobotModel, q_ref: np.ndarray, p_ref: np.ndarray, p: np.ndarray
) -> np.ndarray:
    """q_ref (a solution at p_ref) turned about the first joint to face p: a seed
    for p. The first joint's DH sign says which way q1 turns the arm."""
    d = math.atan2(p[1], p[0]) - math.atan2(p_ref[1], p_ref[0])
    q = np.array(q_ref, dtype=np.float64)
    q[0] += d * model.sign[0]
    return q


def hand_down_rotation(p: np.ndarray) -> np.ndarray:
    """Tool frame → world with tool z down and tool x radial (away from the base)."""
    return tilted_down_rotation(p, 0.0)


def solve_ik(
    model: RobotModel,
    position: np.ndarray,
    rotation: np.ndarray,
    q0: np.ndarray,
    iterations: int = 300,
) -> tuple[np.ndarray, float]:
    """Damped least-squares IK of the flange pose; returns (q, residual m + rad)."""
    return solve_tool_pose(model, np.zeros(3), position, rotation, q0, iterations)


def start_configuration(model: RobotModel, position: np.ndarray) -> np.ndarray:
    """A hand-down IK solution of the flange at `position` (3,): seeds are the named
    "home" configuration with joint 1 swept over 12 angles; the best-conditioned
    converged solution within the limits wins. ValueError if none converges."""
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
