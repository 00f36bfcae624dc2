"""Sliding options: which limitation types slide and which stop (seed ch. 3 study).

The seed's user study compares "different sliding options of the proposed algorithm"
against a virtual spring-damper. An option says, per limitation type, whether the
effector *slides* on it (the filter's projection: the command's tangential part is
kept) or *stops* at it (the command is only scaled down along its own direction until
the limitation is reached — what commercial robots do at joint limits and
singularities, and MoveIt Servo's rule: scale, never redirect).

A thin layer over `control.sliding`: the same gathered limitations, the same eq. 3.11
transfer and the same exact QP, but the QP only sees the sliding types; the stopping
types then cap a uniform scale s ∈ [0, 1] of its result:

    v* = s · argmin ||W(v - v_d)||²  s.t. sliding rows,
    s  = max{s <= 1 : stop_row_i · (s v_slide) >= min(rhs_i, 0)}.

Scaling keeps every sliding row satisfied because their right-hand sides are <= 0
(the feasible set contains v = 0 and is star-shaped about it), so the step is as safe
as the plain filter. With every type sliding this is exactly `sliding.step`.

Types: "obstacle" (hull pairs), "plane" (table), "joint-limit", "singularity",
"zone" (virtual objects with up to six components, e.g. `upright_zone`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..robots import RobotModel
from ..robots.dh import check_q
from .interface import ControlInputs, ControlOutputs
from .limitations import (
    KIND_JOINT,
    KIND_NAMES,
    KIND_OBSTACLE,
    KIND_PLANE,
    KIND_SINGULAR,
    gather,
    kinematics,
    twist_rows,
)
from .sliding import SlidingConfig, solve_twist, velocity_scale

KIND_ZONE = 4
TYPES = (*KIND_NAMES, "zone")
_KIND_OF = {name: i for i, name in enumerate(TYPES)}

#: Named options of the study: which types slide (the rest stop).
OPTIONS: dict[str, tuple[str, ...]] = {
    "all": TYPES,
    "obstacles": ("obstacle", "plane", "zone"),
    "none": (),
}


@dataclass(frozen=True)
class OptionsConfig:
    """Sliding filter settings plus the types that slide."""

    sliding: SlidingConfig = field(default_factory=SlidingConfig)
    """Limitations (Δt, clearances, L, DLS), infeasibility rule, backend."""
    slide: tuple[str, ...] = TYPES
    """Limitation types that slide; every other type stops (see module doc)."""

    def __post_init__(self) -> None:
        bad = [t for t in self.slide if t not in TYPES]
        if bad:
            raise ValueError(f"slide: unknown limitation types {bad} (known: {TYPES})")


def options_config(option: str, sliding: SlidingConfig | None = None) -> OptionsConfig:
    """The OptionsConfig of a named option ("all" | "obstacles" | "none")."""
    if option not in OPTIONS:
        raise ValueError(f"option: expected one of {tuple(OPTIONS)}, got {option!r}")
    return OptionsConfig(sliding or SlidingConfig(), OPTIONS[option])


@dataclass(frozen=True)
class OptionsParams:
    model: RobotModel
    config: OptionsConfig = field(default_factory=OptionsConfig)

    @property
    def limits(self):
        return self.config.sliding.limits


@dataclass(frozen=True)
class OptionsState:
    cycle: int = 0


def initial_state(params: OptionsParams, q: np.ndarray) -> OptionsState:
    return OptionsState()


def stop_scale(rows: np.ndarray, rhs: np.ndarray, v: np.ndarray) -> tuple[float, int]:
    """Largest s in [0, 1] with rows @ (s v) >= min(rhs, 0); and the index of the
    row that sets it (-1 when s = 1)."""
    if len(rows) == 0:
        return 1.0, -1
    r = rows @ v
    b = np.minimum(rhs, 0.0)
    bind = r < b  # violated at s = 1; then r < b <= 0 and s = b / r in [0, 1)
    if not np.any(bind):
        return 1.0, -1
    s = np.where(bind, b / np.where(bind, r, -1.0), 1.0)
    i = int(np.argmin(s))
    return float(np.clip(s[i], 0.0, 1.0)), i


def step(
    params: OptionsParams, state: OptionsState, inputs: ControlInputs
) -> tuple[ControlOutputs, OptionsState]:
    """One cycle of the sliding filter with per-type slide/stop behaviour."""
    model, cfg = params.model, params.config
    sc = cfg.sliding
    lc = sc.limits
    q = check_q(model, inputs.q)
    v_d = np.asarray(inputs.twist_cmd, dtype=np.float64).reshape(6)
    kin = kinematics(model, q, lc)
    lim = gather(model, q, inputs.env, lc, kin, backend=sc.backend)
    rows = np.vstack((twist_rows(lim, kin, lc.limit_normals), lim.zone_rows))
    rhs = np.r_[-(lim.dist - lim.dmin) / lc.dt_s, np.zeros(len(lim.zone_rows))]
    kinds = np.r_[lim.kind.astype(np.int64), np.full(len(lim.zone_rows), KIND_ZONE)]
    labels = lim.labels + lim.zone_labels
    slide = np.isin(kinds, [_KIND_OF[t] for t in cfg.slide])
    # zero rows that hold (rhs <= 0) say nothing; dropping them also avoids
    # control/qp.py's argmin over an empty set when every row is zero (bug reported)
    void = (np.abs(rows).sum(axis=1) == 0.0) & (rhs <= 0.0)
    i_slide = np.flatnonzero(slide & ~void)
    i_stop = np.flatnonzero(~slide & ~void)
    v_s, act, status = solve_twist(
        v_d, rows[i_slide], rhs[i_slide], kin.scale, sc.on_infeasible
    )
    active = [int(i_slide[a]) for a in act]
    s_stop, j = stop_scale(rows[i_stop], rhs[i_stop], v_s)
    if j >= 0:
        active.append(int(i_stop[j]))
        status = "stopped" if s_stop == 0.0 else "scaled"
    v_star = s_stop * v_s
    qdot = kin.pinv @ v_star
    s_vel = velocity_scale(qdot, model.velocity_limit_rad_s)
    qdot = qdot * s_vel
    n_lim = len(lim)
    obs = [i for i in active if i < n_lim and lim.kind[i] in (KIND_OBSTACLE, KIND_PLANE)]
    out = ControlOutputs(
        qdot=qdot,
        twist_filtered=v_star,
        twist_executed=kin.jac @ qdot,
        min_distance_m=lim.min_distance_m,
        nearest_normal=lim.nearest_normal,
        active=tuple(labels[i] for i in active),
        n_candidates=len(labels),
        status=status,
        scale=s_vel * s_stop,
        sigma_min=float(kin.sigma[-1]) if len(kin.sigma) == 6 else 0.0,
        active_normals=lim.normal3[obs] if obs else np.zeros((0, 3)),
    )
    return out, OptionsState(state.cycle + 1)


__all__ = [
    "KIND_JOINT",
    "KIND_SINGULAR",
    "KIND_ZONE",
    "OPTIONS",
    "TYPES",
    "OptionsConfig",
    "OptionsParams",
    "OptionsState",
    "initial_state",
    "options_config",
    "step",
    "stop_scale",
]
