"""The seed's ch. 3 comparison in simulation: sliding options vs spring-damper vs servo.

The thesis compares, with human users on a UR5, "different sliding options of the
proposed algorithm against a classical virtual spring damper ... by comparing the
completion time of a given task". Here the users are simulated operators:

- **Task** (`ur5_task`): the UR5's effector visits three targets (poses) in order
  from the "home" pose. Target 1 is low behind a box the straight path crosses
  (slide over it); target 2 turns the tool horizontal and sideways, 0.6° from the
  wrist singularity (s5 = 0, eq. 3.2: inside the region the filter keeps out of, so
  it is reached only within the orientation tolerance); target 3 swings the base
  2.3 rad past a pillar the path grazes, to 0.03 rad from the base joint's limit
  (inside the 0.05 rad margin: reached within the position tolerance). The UR5 is
  configured as a cell would restrict it in its safety settings: base joint
  q1 ∈ [-1.6, 1.4] rad (the other joints keep ±2π); the table top (2 cm below the
  base plane: a mounting plate) is a plane obstacle. Obstacles are
  convex hulls of box corners (`hulls.hull_from_points`).
- **Operator** (`OperatorModel`): knows only the target poses and sees the effector.
  It commands a twist toward the next target (speed capped, slowing within 5 cm),
  orientation by a proportional rotation command; the command reaches the robot
  through a first-order lag (τ = 0.25 s, human reaction + arm dynamics) plus
  coloured noise (Ornstein-Uhlenbeck, seeded). When the effector has not come 1 cm
  closer for 1 s, it tries a detour for 1 s (up plus a random sideways push), as a
  person wiggles the joystick. A target counts as reached within 2.5 cm and 0.15 rad.
- **Controllers**: "sliding" (every limitation type slides), "sliding-obstacles"
  (obstacles and planes slide, joint limits and singularities stop), "sliding-none"
  (every type stops: the command is only scaled), "spring-damper", "servo" — all
  with the same derived UR5 limitation config (control.ur5_limits).
- **Metrics** per trial (an independent check, not the controller's own report):
  completion time (None when the time limit passes), collisions (entries into
  signed distance < 0 of any link capsule to hulls or table), joint-limit violations
  (entries beyond the cell's limit; the simulated joint is then held at the limit,
  as the robot's safety system would), singularity entries (a family's |measure|
  below half its d_min, where κ ≈ 2 κ_dls), stalls (episodes of > 2 s without 1 cm
  or 0.05 rad of progress toward the current target), oscillation (sign changes of
  the nearest-distance rate, 5 mm/s deadband, per second within 1 cm of the
  clearance), path length of the tool point.

Trial i uses the same operator noise and start perturbation for every controller
(paired), from `np.random.SeedSequence([seed, i])`. Pure core: no files.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from ..collision import HullSet, query
from ..control import ControlInputs, Environment, servo, spring_damper, table
from ..control import options as opt_mod
from ..control.limitations import LimitationConfig
from ..control.sliding import SlidingConfig
from ..control.ur5_limits import UR5_DT_S, ur5_limitation_config
from ..hulls import Hull, hull_from_points
from ..robots import RobotModel, get_robot
from ..robots.dh import ee_pose, forward_kinematics, jacobian
from ..robots.singularities import singular_values, singularity_states

CONTROLLER_NAMES = (
    "sliding",
    "sliding-obstacles",
    "sliding-none",
    "spring-damper",
    "servo",
)


@dataclass(frozen=True)
class OperatorModel:
    """The simulated operator (see module doc)."""

    speed_m_s: float = 0.12
    """Largest commanded tool speed (m/s)."""
    angular_speed_rad_s: float = 0.6
    """Largest commanded angular speed (rad/s)."""
    angular_gain_1_s: float = 1.5
    """Orientation command = gain × rotation error (1/s), capped."""
    slow_radius_m: float = 0.05
    """Speed ramps down linearly within this distance of the target (m)."""
    lag_s: float = 0.25
    """τ of the first-order lag between intention and command (s)."""
    noise_frac: float = 0.15
    """Noise std as a fraction of the speed caps (linear and angular)."""
    noise_corr_s: float = 0.5
    """Correlation time of the OU noise (s)."""
    position_tol_m: float = 0.025
    """Target reached within this distance (m)..."""
    orientation_tol_rad: float = 0.15
    """...and this rotation error (rad)."""
    stuck_s: float = 1.0
    """No 1 cm of progress for this long triggers a detour (s)."""
    detour_s: float = 1.0
    """Duration of a detour (s)."""
    detour_speed_m_s: float = 0.08
    """Speed of the detour push (m/s), up and sideways."""


@dataclass(frozen=True)
class Target:
    """A pose to reach: position (3,) m and rotation (3, 3), world (= UR5 base)."""

    name: str
    position: np.ndarray
    rotation: np.ndarray


@dataclass(frozen=True)
class Task:
    """The robot (with the cell's limits), start, targets and obstacles."""

    model: RobotModel
    q_start: np.ndarray
    targets: tuple[Target, ...]
    hulls: tuple[Hull, ...]
    table_z_m: float = -0.02
    """Table top (m): the UR5 stands on a 2 cm mounting plate, so its shoulder
    capsule (2.9 cm above the base plane) is not in permanent contact."""


@dataclass(frozen=True)
class ExperimentConfig:
    """Experiment settings."""

    trials: int = 30
    """Seeded trials per controller (paired across controllers)."""
    seed: int = 0
    """Root seed of every trial's operator noise and start perturbation."""
    dt_s: float = UR5_DT_S
    """Control (and simulation) period (s)."""
    time_limit_s: float = 40.0
    """A trial that has not reached the last target by then is incomplete (s)."""
    start_jitter_rad: float = 0.03
    """Std of the per-trial start perturbation of each joint (rad)."""
    controllers: tuple[str, ...] = CONTROLLER_NAMES
    operator: OperatorModel = field(default_factory=OperatorModel)
    stall_s: float = 2.0
    """A stall is no progress for longer than this (s)."""
    keep_paths: int = 1
    """Trials per controller whose tool paths are returned (for plots)."""


def box_hull(
    center: Sequence[float], size: Sequence[float], hull_id: str, obj: int
) -> Hull:
    """Convex hull of an axis-aligned box's 8 corners (metres, world)."""
    c = np.asarray(center, dtype=np.float64)
    s = np.asarray(size, dtype=np.float64)
    corners = np.array(
        [[x, y, z] for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)]
    )
    return hull_from_points(c + corners * s, hull_id, obj)


#: Target configurations of the task (rad): their FK poses are the targets, so every
#: target is reachable within the cell's limits; the operator only sees the poses.
TASK_Q = {
    "over-box": (-0.75, -1.2, 1.9, -2.27, -math.pi / 2, 0.0),
    "wrist-singular": (-0.9, -1.6, 1.7, -1.2, -0.01, 0.0),
    "near-limit": (1.37, -1.5, 1.6, -1.67, -math.pi / 2, 0.0),
}
#: The cell's safety limit of the base joint (rad).
BASE_LIMITS_RAD = (-1.6, 1.4)


def ur5_task() -> Task:
    """The UR5 task of the module doc."""
    ur5 = get_robot("ur5")
    lo, hi = ur5.lower_rad.copy(), ur5.upper_rad.copy()
    lo[0], hi[0] = BASE_LIMITS_RAD
    model = replace(ur5, lower_rad=lo, upper_rad=hi)
    targets = []
    for name, q in TASK_Q.items():
        pose = ee_pose(model, np.array(q))
        targets.append(Target(name, pose[:3, 3].copy(), pose[:3, :3].copy()))
    hulls = (
        # the straight path home → over-box crosses its top by ~4 cm
        box_hull((0.50, -0.05, 0.15), (0.22, 0.14, 0.30), "box", 0),
        # the straight path wrist-singular → near-limit grazes its near side
        box_hull((0.32, 0.10, 0.18), (0.09, 0.09, 0.36), "pillar", 1),
    )
    return Task(model, model.configuration("home"), tuple(targets), hulls)


def rotation_error(r_target: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Rotation vector (3,) taking r to r_target (world frame)."""
    e = r_target @ r.T
    w = 0.5 * np.array([e[2, 1] - e[1, 2], e[0, 2] - e[2, 0], e[1, 0] - e[0, 1]])
    s = float(np.linalg.norm(w))
    ang = math.atan2(s, 0.5 * (float(np.trace(e)) - 1.0))
    if s > 1e-12:
        return w * (ang / s)
    if ang > 1.0:  # 180°: any axis with e = 2aaᵀ - I
        a = np.sqrt(np.maximum((np.diag(e) + 1.0) / 2.0, 0.0))
        return math.pi * a / max(float(np.linalg.norm(a)), 1e-12)
    return w


def controller_for(name: str, model: RobotModel, lc: LimitationConfig):
    """(module with step/initial_state, params) of an experiment controller."""
    sc = SlidingConfig(limits=lc)
    if name == "sliding":
        return opt_mod, opt_mod.OptionsParams(model, opt_mod.options_config("all", sc))
    if name == "sliding-obstacles":
        cfg = opt_mod.options_config("obstacles", sc)
        return opt_mod, opt_mod.OptionsParams(model, cfg)
    if name == "sliding-none":
        return opt_mod, opt_mod.OptionsParams(model, opt_mod.options_config("none", sc))
    if name == "spring-damper":
        p = spring_damper.SpringDamperParams(
            model, spring_damper.SpringDamperConfig(limits=lc)
        )
        return spring_damper, p
    if name == "servo":
        return servo, servo.ServoParams(model, servo.ServoConfig(limits=lc))
    raise ValueError(f"controller: expected one of {CONTROLLER_NAMES}, got {name!r}")


@dataclass(frozen=True)
class Trial:
    """One trial's figures (see module doc) and, optionally, its tool path (T, 3)."""

    controller: str
    index: int
    completed: bool
    completion_time_s: float | None
    targets_reached: int
    collisions: int
    min_clearance_m: float
    joint_limit_violations: int
    singularity_entries: int
    stalls: int
    oscillation_per_s: float
    path_length_m: float
    max_joint_speed_frac: float
    path: np.ndarray | None = None

    @property
    def limit_violations(self) -> int:
        return self.joint_limit_violations + self.singularity_entries

    def as_dict(self) -> dict[str, Any]:
        d = {k: v for k, v in self.__dict__.items() if k != "path"}
        d["limit_violations"] = self.limit_violations
        return d


def _capsules(model: RobotModel, frames: np.ndarray) -> np.ndarray:
    k = model.capsule_links.shape[0]
    sel = frames[model.geometry_links[: 2 * k]]
    pts = (sel[:, :3, :3] @ model.geometry_local_m[: 2 * k, :, None])[:, :, 0]
    return (pts + sel[:, :3, 3]).reshape(k, 2, 3)


def clearance(
    model: RobotModel, hullset: HullSet, table_z: float, frames: np.ndarray
) -> float:
    """Smallest signed distance (m) of the link capsules to the hulls and the table
    (base and shoulder excluded from the table: they stand on it)."""
    caps = _capsules(model, frames)
    res = query(hullset, caps, model.capsule_radii_m, None, None, 0.2)
    d = float(res.distance.min()) if res.distance.size else math.inf
    zt = np.minimum(caps[:, 0, 2], caps[:, 1, 2]) - table_z - model.capsule_radii_m
    zt = np.where(np.isin(model.capsule_links, (0, 1)), math.inf, zt)
    return min(d, float(zt.min()))


def run_trial(
    task: Task,
    name: str,
    index: int,
    cfg: ExperimentConfig,
    lc: LimitationConfig,
    keep_path: bool = False,
) -> Trial:
    """One trial of controller `name` (paired seed `index`)."""
    model = task.model
    ctl, params = controller_for(name, model, lc)
    op = cfg.operator
    dt = cfg.dt_s
    rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, index]))
    q = task.q_start + rng.normal(0.0, cfg.start_jitter_rad, model.n_joints)
    hullset = HullSet.from_hulls(list(task.hulls))
    env = Environment(hullset=hullset, planes=(table(task.table_z_m),))
    state = ctl.initial_state(params, q)
    d_min_sing = dict(lc.singularity_min)
    caps = np.r_[[op.speed_m_s] * 3, [op.angular_speed_rad_s] * 3]
    a_ou = math.exp(-dt / op.noise_corr_s)
    noise = np.zeros(6)
    cmd = np.zeros(6)
    lag = dt / (op.lag_s + dt)  # discrete first-order lag (backward Euler)
    n_steps = int(round(cfg.time_limit_s / dt))
    k_target = 0
    anchor_d, anchor_a, t_anchor = math.inf, math.inf, 0.0  # stall bookkeeping
    op_d, t_op = math.inf, 0.0  # the operator's own "not getting closer" clock
    detour_until, detour_dir = -1.0, np.zeros(3)
    stalled = False
    stalls = coll = jl = sing = 0
    in_coll, in_jl, in_sing = False, False, False
    osc, t_contact, ddot_sign_prev = 0, 0.0, 0.0
    d_prev = math.inf
    min_clear = math.inf
    path: list[np.ndarray] = []
    max_speed = 0.0
    t_done = None
    vlim = model.velocity_limit_rad_s
    frames = forward_kinematics(model, q)
    for i in range(n_steps):
        t = i * dt
        pose = frames[-1] @ model.tool_transform
        p = pose[:3, 3]
        path.append(p.copy())
        tgt = task.targets[k_target]
        e = tgt.position - p
        dist = float(np.linalg.norm(e))
        rerr = rotation_error(tgt.rotation, pose[:3, :3])
        ang = float(np.linalg.norm(rerr))
        if dist < op.position_tol_m and ang < op.orientation_tol_rad:
            k_target += 1
            anchor_d = anchor_a = op_d = math.inf
            t_anchor = t_op = t
            stalled = False
            if k_target == len(task.targets):
                t_done = t
                break
            continue_target = task.targets[k_target]
            e = continue_target.position - p
            dist = float(np.linalg.norm(e))
            rerr = rotation_error(continue_target.rotation, pose[:3, :3])
            ang = float(np.linalg.norm(rerr))
        # stall metric: > stall_s without 1 cm / 0.05 rad of progress
        if dist < anchor_d - 0.01 or ang < anchor_a - 0.05:
            anchor_d, anchor_a, t_anchor, stalled = dist, ang, t, False
        elif t - t_anchor > cfg.stall_s and not stalled:
            stalls += 1
            stalled = True
        # the operator: intention, detour when stuck, OU noise, lag
        if dist < op_d - 0.01:
            op_d, t_op = dist, t
        elif t - t_op > op.stuck_s and t > detour_until:
            side = rng.normal(size=2)
            side /= max(float(np.linalg.norm(side)), 1e-12)
            detour_dir = np.r_[0.7 * side, 1.0] / math.sqrt(1.49)
            detour_until = t + op.detour_s
            op_d, t_op = dist, t + op.detour_s
        v = e / max(dist, 1e-9) * op.speed_m_s * min(1.0, dist / op.slow_radius_m)
        w = op.angular_gain_1_s * rerr
        nw = float(np.linalg.norm(w))
        if nw > op.angular_speed_rad_s:
            w = w * (op.angular_speed_rad_s / nw)
        intent = np.r_[v, w]
        if t < detour_until:
            intent[:3] = intent[:3] * 0.3 + op.detour_speed_m_s * detour_dir
        noise = a_ou * noise + math.sqrt(1 - a_ou**2) * op.noise_frac * caps * rng.normal(
            size=6
        )
        cmd = cmd + lag * (intent + noise - cmd)
        out, state = ctl.step(params, state, ControlInputs(q, cmd, env))
        qdot = out.qdot
        if not np.all(np.isfinite(qdot)):
            qdot = np.zeros_like(qdot)
        max_speed = max(max_speed, float(np.max(np.abs(qdot) / vlim)))
        q_new = q + qdot * dt
        over = (q_new < model.lower_rad) | (q_new > model.upper_rad)
        if np.any(over) and not in_jl:
            jl += 1
        in_jl = bool(np.any(over))
        q = np.clip(q_new, model.lower_rad, model.upper_rad)
        frames = forward_kinematics(model, q)
        # independent checks at the new configuration
        d = clearance(model, hullset, task.table_z_m, frames)
        min_clear = min(min_clear, d)
        if d < 0 and not in_coll:
            coll += 1
        in_coll = d < 0
        ss = singularity_states(model, q, frames, jacobian(model, q, frames))
        bad = any(abs(s.measure) < 0.5 * d_min_sing.get(s.name, 0.0) for s in ss)
        if bad and not in_sing:
            sing += 1
        in_sing = bad
        if d < lc.clearance_m + 0.01 and math.isfinite(d_prev):
            t_contact += dt
            rate = (d - d_prev) / dt
            sgn = 0.0 if abs(rate) < 0.005 else math.copysign(1.0, rate)
            if sgn != 0.0:
                if ddot_sign_prev != 0.0 and sgn != ddot_sign_prev:
                    osc += 1
                ddot_sign_prev = sgn
        d_prev = d
    pts = np.array(path)
    steps = np.linalg.norm(np.diff(pts, axis=0), axis=1) if len(pts) > 1 else [0.0]
    length = float(np.sum(steps))
    return Trial(
        controller=name,
        index=index,
        completed=t_done is not None,
        completion_time_s=None if t_done is None else round(float(t_done), 6),
        targets_reached=k_target,
        collisions=coll,
        min_clearance_m=min_clear,
        joint_limit_violations=jl,
        singularity_entries=sing,
        stalls=stalls,
        oscillation_per_s=osc / t_contact if t_contact > 0 else 0.0,
        path_length_m=length,
        max_joint_speed_frac=max_speed,
        path=pts if keep_path else None,
    )


def _median(x: Sequence[float]) -> float | None:
    return float(np.median(x)) if len(x) else None


def aggregate(trials: Sequence[Trial], time_limit_s: float) -> dict[str, Any]:
    """Per-controller summary of its trials (JSON-ready)."""
    done = [t.completion_time_s for t in trials if t.completed]
    # incomplete trials count at the time limit for the censored median
    cens = [t.completion_time_s if t.completed else time_limit_s for t in trials]
    return {
        "trials": len(trials),
        "completed": len(done),
        "completion_time_s_median": _median(done),
        "completion_time_s_median_censored": _median(cens),
        "completion_time_s_iqr": (
            [float(np.percentile(done, 25)), float(np.percentile(done, 75))]
            if done
            else None
        ),
        "collisions": int(sum(t.collisions for t in trials)),
        "trials_with_collision": int(sum(t.collisions > 0 for t in trials)),
        "min_clearance_m": float(min(t.min_clearance_m for t in trials)),
        "limit_violations": int(sum(t.limit_violations for t in trials)),
        "joint_limit_violations": int(sum(t.joint_limit_violations for t in trials)),
        "singularity_entries": int(sum(t.singularity_entries for t in trials)),
        "stalls": int(sum(t.stalls for t in trials)),
        "oscillation_per_s_median": _median([t.oscillation_per_s for t in trials]),
        "path_length_m_median": _median([t.path_length_m for t in trials]),
        "max_joint_speed_frac": float(max(t.max_joint_speed_frac for t in trials)),
    }


@dataclass(frozen=True)
class ExperimentResult:
    """summary : {"controllers": {name: aggregate}, "config": ..., "task": ...}.
    trials : name → tuple of Trial. task : the Task run."""

    summary: dict[str, Any]
    trials: dict[str, tuple[Trial, ...]]
    task: Task


def run_experiment(
    cfg: ExperimentConfig = ExperimentConfig(), task: Task | None = None
) -> ExperimentResult:
    """Every controller × every trial of `task` (default `ur5_task()`)."""
    if cfg.trials < 1:
        raise ValueError(f"trials: must be >= 1, got {cfg.trials}")
    for name in cfg.controllers:
        if name not in CONTROLLER_NAMES:
            raise ValueError(
                f"controller: expected one of {CONTROLLER_NAMES}, got {name!r}"
            )
    task = ur5_task() if task is None else task
    lc = ur5_limitation_config(cfg.dt_s)
    trials: dict[str, tuple[Trial, ...]] = {}
    from .. import progress

    total = len(cfg.controllers) * cfg.trials
    with progress.task("experiment", total=total, unit="trial") as bar:
        for name in cfg.controllers:
            bar.set_postfix_str(name)
            runs = []
            for i in range(cfg.trials):
                keep = i < cfg.keep_paths
                runs.append(run_trial(task, name, i, cfg, lc, keep_path=keep))
                bar.update(1)
            trials[name] = tuple(runs)
    summary = {
        "controllers": {n: aggregate(ts, cfg.time_limit_s) for n, ts in trials.items()},
        "config": {
            "trials": cfg.trials,
            "seed": cfg.seed,
            "dt_s": cfg.dt_s,
            "time_limit_s": cfg.time_limit_s,
            "operator": dict(cfg.operator.__dict__),
            "limitations": {
                "clearance_m": lc.clearance_m,
                "gather_m": lc.gather_m,
                "joint_margin_rad": lc.joint_margin_rad,
                "joint_gather_rad": lc.joint_gather_rad,
                "singularity_min": dict(lc.singularity_min),
                "singularity_gather": lc.singularity_gather,
                "length_m": lc.length_m,
            },
        },
        "task": {
            "robot": task.model.name,
            "base_limits_rad": list(BASE_LIMITS_RAD),
            "targets": [
                {"name": t.name, "position_m": t.position.tolist()} for t in task.targets
            ],
            "obstacles": [h.id for h in task.hulls],
        },
    }
    return ExperimentResult(summary, trials, task)


__all__ = [
    "CONTROLLER_NAMES",
    "ExperimentConfig",
    "ExperimentResult",
    "OperatorModel",
    "Target",
    "Task",
    "Trial",
    "aggregate",
    "box_hull",
    "clearance",
    "controller_for",
    "rotation_error",
    "run_experiment",
    "run_trial",
    "singular_values",
    "ur5_task",
]
