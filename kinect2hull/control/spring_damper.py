"""Virtual spring-damper avoidance: the seed's comparison baseline (REFERENCE §7).

Every obstacle limitation i closer than the safety distance d_s pushes with
`F_i = k (d_s - d_i) - c ḋ_i` (N) along its effector direction (the transferred row
of eq. 3.11, normalised in the twist metric), and the sum drives a virtual
mass-damper admittance `M dv_a/dt + B v_a = Σ F_i l̂_i` whose velocity v_a is added
to the operator's twist. ḋ_i = a_i · q̇ of the previous cycle. Joint limits and
singularities are not handled (the seed's baseline is about obstacles); joint
velocities are still kept within their limits by uniform scaling.

The default tuning is a conventional one, not a strawman: ζ = (B + c) / (2 √(k M))
≈ 0.7 for one contact, static stiffness k / B = 25 s⁻¹ (1 mm of extra approach per
2.5 cm/s of pushing), d_s 2 cm beyond the sliding filter's clearance.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..robots import RobotModel
from ..robots.dh import check_q
from .interface import ControlInputs, ControlOutputs
from .limitations import (
    KIND_OBSTACLE,
    KIND_PLANE,
    LimitationConfig,
    gather,
    kinematics,
    twist_rows,
)
from .sliding import velocity_scale


@dataclass(frozen=True)
class SpringDamperConfig:
    """Spring-damper settings (SI units)."""

    limits: LimitationConfig = field(default_factory=LimitationConfig)
    """Δt, L, DLS and the gathering machinery shared with the sliding filter."""
    safety_distance_m: float = 0.04
    """d_s: the spring acts below this distance (metres): the sliding filter's 2 cm
    clearance + 2 cm, so that on open faces it keeps at least that clearance (it
    still comes to ~1.5 cm where box, bottle and table squeeze the hand)."""
    stiffness_n_m: float = 500.0
    """k (N/m)."""
    damping_n_s_m: float = 11.0
    """c (N·s/m), on the approach rate ḋ."""
    mass_kg: float = 1.0
    """M of the admittance (kg)."""
    admittance_damping_n_s_m: float = 20.0
    """B of the admittance (N·s/m)."""
    backend: str = "gjk"


@dataclass(frozen=True)
class SpringDamperParams:
    model: RobotModel
    config: SpringDamperConfig = field(default_factory=SpringDamperConfig)


@dataclass(frozen=True)
class SpringDamperState:
    """v_add : (6,) admittance velocity. qdot_prev : (n,) last joint velocities."""

    v_add: np.ndarray
    qdot_prev: np.ndarray


def initial_state(params: SpringDamperParams, q: np.ndarray) -> SpringDamperState:
    return SpringDamperState(np.zeros(6), np.zeros(params.model.n_joints))


def step(
    params: SpringDamperParams, state: SpringDamperState, inputs: ControlInputs
) -> tuple[ControlOutputs, SpringDamperState]:
    model, cfg = params.model, params.config
    lc = cfg.limits
    q = check_q(model, inputs.q)
    v_d = np.asarray(inputs.twist_cmd, dtype=np.float64).reshape(6)
    kin = kinematics(model, q, lc)
    gm = max(cfg.safety_distance_m, lc.gather_m)
    lim = gather(model, q, inputs.env, lc, kin, gather_m=gm, backend=cfg.backend,
                 with_limits=False)  # fmt: skip
    force = np.zeros(6)
    active: list[str] = []
    obs: list[int] = []
    if len(lim):
        rows = twist_rows(lim, kin)
        sel = (lim.dist < cfg.safety_distance_m) & np.isin(
            lim.kind, (KIND_OBSTACLE, KIND_PLANE)
        )
        for i in np.flatnonzero(sel):
            ru = rows[i] / kin.scale  # the row in the u metric
            nr = float(np.linalg.norm(ru))
            if nr < 1e-12:
                continue
            ddot = float(lim.rows_q[i] @ state.qdot_prev)
            f = (
                cfg.stiffness_n_m * (cfg.safety_distance_m - lim.dist[i])
                - cfg.damping_n_s_m * ddot
            )
            # push along the metric gradient of the limitation, back in twist units
            force += f * (ru / nr) / kin.scale
            active.append(lim.labels[i])
            obs.append(int(i))
    dt = lc.dt_s
    # semi-implicit Euler of M v̇ + B v = F (stable for any B dt / M)
    v_add = (state.v_add + dt / cfg.mass_kg * force) / (
        1.0 + dt * cfg.admittance_damping_n_s_m / cfg.mass_kg
    )
    v_cmd = v_d + v_add
    qdot = kin.pinv @ v_cmd
    s = velocity_scale(qdot, model.velocity_limit_rad_s)
    qdot = qdot * s
    out = ControlOutputs(
        qdot=qdot,
        twist_filtered=v_cmd,
        twist_executed=kin.jac @ qdot,
        min_distance_m=lim.min_distance_m,
        nearest_normal=lim.nearest_normal,
        active=tuple(active),
        n_candidates=len(lim),
        status="ok",
        scale=s,
        sigma_min=float(kin.sigma[-1]) if len(kin.sigma) == 6 else 0.0,
        active_normals=lim.normal3[obs] if obs else np.zeros((0, 3)),
    )
    return out, SpringDamperState(v_add, qdot)
