"""The sliding filter (thesis seed ch. 3, generalised to 6-D; REFERENCE §7).

Per control period Δt:

1. gather limitations (control.limitations): obstacles from the signed distance and
   normal at each link primitive's closest point, planes, joint limits,
   singularities, virtual zones — all as joint-space rows a_i with ḋ_i = a_iᵀ q̇;
2. move them to the effector with J# (eq. 3.11, `l_vp = (J_p J⁻¹)ᵀ l_p`, J⁻¹ taken
   as the damped least-squares inverse J# so the transfer is also valid at and near
   singularities and is exactly the map that produces q̇);
3. anticipate one period: a limitation may shrink by at most what is left of it,
   `row_i · v >= -(d_i - d_min,i) / Δt`;
4. filtered twist v* = argmin ||W(v - v_d)||² under all of them, W = diag(1, 1, 1,
   L, L, L) with the characteristic length L (LimitationConfig.length_m), solved
   exactly by the active-set QP (control.qp): one binding limitation → projection on
   its plane, two → their intersection line (the box/table corner), more → a cone;
5. q̇ = J# v*, scaled uniformly into the joint velocity limits (same direction).

Infeasible (the limitations cannot all be kept, e.g. already inside a margin on
opposite sides): `on_infeasible="stop"` sends zero; `"hold"` (default) re-solves with
every right-hand side capped at 0 — no limitation may get worse, which is always
feasible (v = 0) and still lets the effector slide.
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
    Limitations,
    gather,
    kinematics,
    twist_rows,
)
from .qp import project_polyhedron

ON_INFEASIBLE = ("hold", "stop")


@dataclass(frozen=True)
class SlidingConfig:
    """Sliding filter settings."""

    limits: LimitationConfig = field(default_factory=LimitationConfig)
    """What is gathered and how (Δt, clearances, L, DLS)."""
    on_infeasible: str = "hold"
    """"hold" (cap every right-hand side at 0 and re-solve) or "stop" (send zero)."""
    backend: str = "gjk"
    """Collision backend for the hulls: "gjk" (compiled) or "fcl"."""


@dataclass(frozen=True)
class SlidingParams:
    """Robot model + config: everything `step` needs that does not change."""

    model: RobotModel
    config: SlidingConfig = field(default_factory=SlidingConfig)

    def __post_init__(self) -> None:
        if self.config.on_infeasible not in ON_INFEASIBLE:
            raise ValueError(
                f"on_infeasible: expected one of {ON_INFEASIBLE}, "
                f"got {self.config.on_infeasible!r}"
            )


@dataclass(frozen=True)
class SlidingState:
    """The sliding filter is memoryless; the state only counts cycles."""

    cycle: int = 0


def initial_state(params: SlidingParams, q: np.ndarray) -> SlidingState:
    return SlidingState()


def velocity_scale(qdot: np.ndarray, limit: np.ndarray) -> float:
    """Largest s <= 1 with |s q̇| <= limit (uniform: keeps the direction)."""
    m = np.abs(qdot) / limit
    top = float(m.max()) if m.size else 0.0
    return 1.0 / top if top > 1.0 else 1.0


def solve_twist(
    twist_cmd: np.ndarray,
    rows: np.ndarray,
    rhs: np.ndarray,
    scale: np.ndarray,
    on_infeasible: str = "hold",
) -> tuple[np.ndarray, np.ndarray, str]:
    """v* (6,), indices of the binding rows, status — the QP of step 4.

    rows : (k, 6) with rows @ v >= rhs (k,). scale : (6,) the metric u = scale * v
    (W = diag(scale) up to the factor L).
    """
    ud = scale * twist_cmd
    nu = rows / scale[None, :]  # rows @ v = (rows / scale) @ u
    res = project_polyhedron(ud, nu, rhs)
    status = "ok"
    if not res.feasible:
        if on_infeasible == "stop":
            return np.zeros(6), np.zeros(0, dtype=np.int64), "stopped"
        res = project_polyhedron(ud, nu, np.minimum(rhs, 0.0))
        status = "infeasible"
        if not res.feasible:  # v = 0 is feasible, so only on numerical trouble
            return np.zeros(6), np.zeros(0, dtype=np.int64), "stopped"
    return res.u / scale, res.active, status


def step(
    params: SlidingParams, state: SlidingState, inputs: ControlInputs
) -> tuple[ControlOutputs, SlidingState]:
    """One filter cycle: the operator's twist in, safe joint velocities out."""
    model, cfg = params.model, params.config
    lc = cfg.limits
    q = check_q(model, inputs.q)
    v_d = np.asarray(inputs.twist_cmd, dtype=np.float64).reshape(6)
    kin = kinematics(model, q, lc)
    lim = gather(model, q, inputs.env, lc, kin, backend=cfg.backend)
    rows = twist_rows(lim, kin, lc.limit_normals)
    rhs = (lim.dmin - lim.dist) / lc.dt_s  # eq. of step 3: -(d - d_min) / Δt
    if len(lim.zone_rows):
        rows = np.concatenate((rows, lim.zone_rows))
        rhs = np.concatenate((rhs, np.zeros(len(lim.zone_rows))))
    v_star, active, status = solve_twist(v_d, rows, rhs, kin.scale, cfg.on_infeasible)
    qdot = kin.pinv @ v_star
    s = velocity_scale(qdot, model.velocity_limit_rad_s)
    qdot = qdot * s
    labels = lim.labels + lim.zone_labels
    return (
        _outputs(lim, kin, qdot, v_star, active, labels, status, s),
        SlidingState(state.cycle + 1),
    )


def _outputs(
    lim: Limitations,
    kin,
    qdot: np.ndarray,
    v_f: np.ndarray,
    active: np.ndarray,
    labels: tuple[str, ...],
    status: str,
    s: float,
) -> ControlOutputs:
    n_lim = len(lim)
    obs = [
        int(i) for i in active if i < n_lim and lim.kind[i] in (KIND_OBSTACLE, KIND_PLANE)
    ]
    return ControlOutputs(
        qdot=qdot,
        twist_filtered=v_f,
        twist_executed=kin.jac @ qdot,
        min_distance_m=lim.min_distance_m,
        nearest_normal=lim.nearest_normal,
        active=tuple(labels[int(i)] for i in active),
        n_candidates=len(labels),
        status=status,
        scale=s,
        sigma_min=float(kin.sigma[-1]) if len(kin.sigma) == 6 else 0.0,
        active_normals=lim.normal3[obs] if obs else np.zeros((0, 3)),
    )
