"""MoveIt Servo's safety rules as a velocity scaler (REFERENCE §7): scale, never redirect.

- Obstacles: `scale = exp(k (d - t))` with `k = -ln(0.001) / t`, t = 0.02 m, for
  d < t; 0 in collision. d is the robot's smallest distance to the scene *beyond the
  same clearance the sliding filter keeps* (so all controllers aim at the same
  standoff); MoveIt applies it whatever the direction of motion.
- Singularities: condition number κ of the Jacobian (scaled rows [J_v / L; J_ω], the
  filter's metric); when the command moves toward higher κ, scale linearly from 1 at
  κ = 17 to 0 at κ = 30 (hard stop beyond).
- Joint limits: if a joint within 0.1 rad of a finite limit is commanded toward it,
  halt.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..robots import RobotModel
from ..robots.dh import check_q, forward_kinematics, jacobian
from .interface import ControlInputs, ControlOutputs
from .limitations import LimitationConfig, gather, kinematics
from .sliding import velocity_scale


@dataclass(frozen=True)
class ServoConfig:
    """MoveIt Servo's published defaults."""

    limits: LimitationConfig = field(default_factory=LimitationConfig)
    """Δt, clearance (the standoff subtracted from distances), L, DLS."""
    threshold_m: float = 0.02
    """t: scene collision proximity threshold (m)."""
    kappa_lower: float = 17.0
    """Singularity slow-down starts (condition number)."""
    kappa_stop: float = 30.0
    """Hard stop (condition number)."""
    joint_margin_rad: float = 0.1
    """Halt when a joint this close to a limit moves toward it (rad)."""
    backend: str = "gjk"


@dataclass(frozen=True)
class ServoParams:
    model: RobotModel
    config: ServoConfig = field(default_factory=ServoConfig)


@dataclass(frozen=True)
class ServoState:
    cycle: int = 0


def initial_state(params: ServoParams, q: np.ndarray) -> ServoState:
    return ServoState()


def collision_scale(d_m: float, threshold_m: float) -> float:
    """MoveIt Servo's exponential decay: 1 at d >= t, 0.001 at d = 0, 0 in collision."""
    if d_m >= threshold_m:
        return 1.0
    if d_m <= 0.0:
        return 0.0
    k = -math.log(0.001) / threshold_m
    return math.exp(k * (d_m - threshold_m))


def singularity_scale(
    kappa: float, kappa_next: float, lower: float, stop: float
) -> float:
    """Linear from 1 at `lower` to 0 at `stop`, only when κ grows."""
    if kappa_next <= kappa or kappa <= lower:
        return 1.0
    if kappa >= stop:
        return 0.0
    return (stop - kappa) / (stop - lower)


def step(
    params: ServoParams, state: ServoState, inputs: ControlInputs
) -> tuple[ControlOutputs, ServoState]:
    model, cfg = params.model, params.config
    lc = cfg.limits
    q = check_q(model, inputs.q)
    v_d = np.asarray(inputs.twist_cmd, dtype=np.float64).reshape(6)
    kin = kinematics(model, q, lc)
    lim = gather(model, q, inputs.env, lc, kin, gather_m=lc.clearance_m + cfg.threshold_m,
                 backend=cfg.backend, with_limits=False)  # fmt: skip
    active: list[str] = []
    s_col = collision_scale(lim.min_distance_m - lc.clearance_m, cfg.threshold_m)
    if s_col < 1.0:
        active.append("collision-scale")
    qdot = kin.pinv @ v_d
    s_sing = 1.0
    kappa = float(kin.sigma[0] / kin.sigma[-1]) if kin.sigma[-1] > 0 else math.inf
    if kappa > cfg.kappa_lower:
        q_next = q + lc.dt_s * qdot
        jn = (
            jacobian(model, q_next, forward_kinematics(model, q_next))
            * kin.scale[:, None]
        )
        sn = np.linalg.svd(jn, compute_uv=False)
        kappa_next = float(sn[0] / sn[-1]) if sn[-1] > 0 else math.inf
        s_sing = singularity_scale(kappa, kappa_next, cfg.kappa_lower, cfg.kappa_stop)
        if s_sing < 1.0:
            active.append("singularity-scale")
    lo, hi = model.lower_rad, model.upper_rad
    halt = bool(np.any(((q - lo) < cfg.joint_margin_rad) & (qdot < 0))
                or np.any(((hi - q) < cfg.joint_margin_rad) & (qdot > 0)))  # fmt: skip
    if halt:
        active.append("joint-limit-halt")
    scale = 0.0 if halt else s_col * s_sing
    qdot = qdot * scale
    s_vel = velocity_scale(qdot, model.velocity_limit_rad_s)
    qdot = qdot * s_vel
    out = ControlOutputs(
        qdot=qdot,
        twist_filtered=v_d * scale * s_vel,
        twist_executed=kin.jac @ qdot,
        min_distance_m=lim.min_distance_m,
        nearest_normal=lim.nearest_normal,
        active=tuple(active),
        n_candidates=len(lim),
        status="halted" if halt else "ok",
        scale=scale * s_vel,
        sigma_min=float(kin.sigma[-1]) if len(kin.sigma) == 6 else 0.0,
    )
    return out, ServoState(state.cycle + 1)
