"""Activation tolerances derived from the control period and the Jacobian's decay.

The seed (§3.2.1) activates a singularity limitation "when joint 5 is closer to the
singularity than a tolerance value set according to the frequency of the robot's
controller and how quickly the condition number of the Jacobian matrix deteriorates
near the singularity". `derive_tolerances` makes that a computation, per robot and
per singularity family, from three measured or given numbers:

1. **How fast conditioning decays.** Near a family's singular set one singular value
   of the scaled Jacobian [J_v / L; J_ω] vanishes linearly in the measure,
   σ_min ≈ s·|m|, while σ_max stays near its typical value, so κ ≈ c / |m| with
   c = σ_max / s. s is measured: at seeded random configurations the measure is
   driven to a geometric grid of values in [0.005, 0.1] by Newton steps along its
   gradient (samples where another family is also close are dropped, their σ_min is
   that family's) and the 10th percentile of σ_min / |m| is taken (conservative:
   the slowest-recovering directions).
2. **Where conditioning is lost.** The filter turns twists into joint motion with a
   damped least-squares inverse that starts distorting the motion when σ_min drops
   below `sigma_damping` (κ_dls = σ_max / sigma_damping). The kept distance is
   d_min = sigma_damping / s = c / κ_dls: the measure at which the damping sets in.
   Below it the executed twist would no longer be the filtered one, so the
   limitation holds the arm there.
3. **How far one period can go.** Within one period Δt the measure changes by at
   most |ṁ| Δt <= (Σ_j |∂m/∂q_j| q̇max_j) Δt (the joint velocity limits bound q̇ and
   the filter enforces them). A limitation gathered at d < d_min + band is kept by
   the one-period anticipation `row·v >= -(d - d_min)/Δt`; one that is not gathered
   cannot reach d_min before the next cycle if band >= max |ṁ| Δt. The band is that
   bound times a safety factor (1.5) for the measure's curvature over the step.

The same "one period at full speed" rule gives the joint-limit band (q̇max Δt) and the
obstacle gathering range (clearance + fastest link-point speed × Δt).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import lru_cache

import numpy as np

from ..robots import RobotModel, get_robot
from ..robots.dh import _linear_jacobians, forward_kinematics, jacobian
from ..robots.singularities import singular_values, singularity_states
from .limitations import LimitationConfig

#: Safety factor on the one-period travel bounds (curvature of the measure over Δt,
#: rounding of the anticipation). 1 would be exact to first order.
BAND_SAFETY = 1.5
#: κ·|m| is fitted on samples with |m| below this (the 1/|m| law's range, measured:
#: the ratio κ|m| varies < 5 % over |m| in [0.005, 0.1] for the UR5 wrist).
FIT_MAX_MEASURE = 0.1
#: Samples where another family's |measure| is below this are not used for a
#: family's fit (their σ_min is that other family's).
OTHERS_FAR = 0.2


@dataclass(frozen=True)
class FamilyTolerance:
    """The derivation's figures for one singularity family.

    name : family. sigma_slope : s of σ_min ≈ s·|m| (10th percentile: the
    slowest-recovering directions). kappa_times_measure : c = σ_max / s of κ ≈ c/|m|.
    fit_samples : samples behind the fit.
    kappa_growth_per_unit : dκ/d|m| at |m| = d_min, i.e. -c/d_min² (how fast it
    deteriorates there). d_min : kept distance (measure units). rate_max : bound on
    |ṁ| (measure units per s). band : activation band beyond d_min.
    activation : d_min + band (the seed's tolerance).
    """

    name: str
    kappa_times_measure: float
    kappa_growth_per_unit: float
    sigma_slope: float
    fit_samples: int
    d_min: float
    rate_max: float
    band: float
    activation: float


@dataclass(frozen=True)
class Tolerances:
    """Every derived tolerance of one robot at one control period."""

    robot: str
    dt_s: float
    sigma_max_typical: float
    kappa_dls: float
    families: tuple[FamilyTolerance, ...]
    joint_band_rad: float
    obstacle_gather_m: float
    point_speed_max_m_s: float

    def as_dict(self) -> dict:
        return {
            "robot": self.robot,
            "dt_s": self.dt_s,
            "sigma_max_typical": self.sigma_max_typical,
            "kappa_dls": self.kappa_dls,
            "joint_band_rad": self.joint_band_rad,
            "obstacle_gather_m": self.obstacle_gather_m,
            "point_speed_max_m_s": self.point_speed_max_m_s,
            "families": {
                f.name: {k: v for k, v in f.__dict__.items() if k != "name"}
                for f in self.families
            },
        }


def _random_q(model: RobotModel, rng: np.random.Generator, n: int) -> np.ndarray:
    lo = np.where(np.isfinite(model.lower_rad), model.lower_rad, -np.pi)
    hi = np.where(np.isfinite(model.upper_rad), model.upper_rad, np.pi)
    return rng.uniform(lo, hi, size=(n, model.n_joints))


def _to_measure(model: RobotModel, q: np.ndarray, index: int, target: float):
    """Newton steps along ∇m to move family `index`'s measure to `target` (same
    sign). Returns q or None when it does not converge."""
    q = q.copy()
    for _ in range(20):
        s = singularity_states(model, q)[index]
        err = target - abs(s.measure)
        if abs(err) < 1e-4 * max(target, 1e-3):
            return q
        g = np.sign(s.measure) * s.gradient if s.measure != 0 else s.gradient
        gg = float(g @ g)
        if gg < 1e-12:
            return None
        q = q + np.clip(err * g / gg, -0.3, 0.3)
    return None


def derive_tolerances(
    model: RobotModel,
    dt_s: float,
    cfg: LimitationConfig | None = None,
    samples: int = 60,
    seed: int = 0,
) -> Tolerances:
    """The activation tolerances of `model` at control period `dt_s` (s).

    cfg : supplies L (length_m), sigma_damping and clearance (defaults otherwise).
    samples : random configurations per family (seeded by `seed`).
    """
    cfg = LimitationConfig() if cfg is None else cfg
    if not dt_s > 0:
        raise ValueError(f"dt_s: must be > 0, got {dt_s!r}")
    rng = np.random.default_rng(seed)
    qs = _random_q(model, rng, samples)
    vmax = model.velocity_limit_rad_s
    # typical σ_max of the scaled Jacobian (median over the samples)
    smax = np.array([singular_values(jacobian(model, q), cfg.length_m)[0] for q in qs])
    sigma_max = float(np.median(smax))
    kappa_dls = sigma_max / cfg.sigma_damping
    grid = np.geomspace(0.005, FIT_MAX_MEASURE, 6)
    fams = []
    for index, spec in enumerate(model.singularities):
        slopes: list[float] = []
        rates: list[float] = []
        for q in qs:
            st = singularity_states(model, q)[index]
            rates.append(float(np.abs(st.gradient) @ vmax))
            for target in grid:
                qt = _to_measure(model, q, index, float(target))
                if qt is None:
                    continue
                states = singularity_states(model, qt)
                others = [abs(o.measure) for i, o in enumerate(states) if i != index]
                if others and min(others) < OTHERS_FAR:
                    continue  # σ_min would belong to another family
                smin = float(singular_values(jacobian(model, qt), cfg.length_m)[-1])
                slopes.append(smin / abs(states[index].measure))
        slope = float(np.percentile(slopes, 10)) if slopes else np.inf
        d_min = cfg.sigma_damping / slope
        c = sigma_max / slope
        rate = float(np.max(rates))
        band = BAND_SAFETY * rate * dt_s
        fams.append(
            FamilyTolerance(
                name=spec.name,
                kappa_times_measure=c,
                kappa_growth_per_unit=-c / d_min**2 if d_min > 0 else -np.inf,
                sigma_slope=slope,
                fit_samples=len(slopes),
                d_min=d_min,
                rate_max=rate,
                band=band,
                activation=d_min + band,
            )
        )
    # fastest link point: Σ_j |column j of J_p| q̇max_j over every capsule end
    k = model.capsule_links.shape[0]
    vp = 0.0
    for q in qs:
        frames = forward_kinematics(model, q)
        sel = frames[model.geometry_links[: 2 * k]]
        pts = (sel[:, :3, :3] @ model.geometry_local_m[: 2 * k, :, None])[:, :, 0]
        pts = pts + sel[:, :3, 3]
        jp = _linear_jacobians(model, frames, model.geometry_links[: 2 * k], pts)
        vp = max(vp, float((np.linalg.norm(jp, axis=1) @ vmax).max()))
    return Tolerances(
        robot=model.name,
        dt_s=float(dt_s),
        sigma_max_typical=sigma_max,
        kappa_dls=kappa_dls,
        families=tuple(fams),
        joint_band_rad=BAND_SAFETY * float(vmax.max()) * dt_s,
        obstacle_gather_m=cfg.clearance_m + BAND_SAFETY * vp * dt_s,
        point_speed_max_m_s=vp,
    )


def config_from_tolerances(
    tol: Tolerances, base: LimitationConfig | None = None, **overrides
) -> LimitationConfig:
    """A LimitationConfig using the derived d_min, bands and gathering range."""
    base = LimitationConfig() if base is None else base
    return replace(
        base,
        dt_s=tol.dt_s,
        gather_m=max(base.clearance_m + 1e-3, tol.obstacle_gather_m),
        joint_gather_rad=tol.joint_band_rad,
        singularity_min=tuple((f.name, f.d_min) for f in tol.families),
        singularity_gather=max(f.band for f in tol.families),
        **overrides,
    )


#: The experiment's and the CLI's UR5 control period (s): ~31 Hz, MoveIt Servo's
#: default publish period (0.034 s) rounded to a multiple of the UR's 8 ms cycle.
UR5_DT_S = 0.032
#: L for the UR5 (metres): tool flange to the wrist centre plus a short tool, so a
#: rotation costs what it does to a point on the tool (d5 + d6 ≈ 0.18 m).
UR5_LENGTH_M = 0.18


@lru_cache(maxsize=8)
def ur5_limitation_config(
    dt_s: float = UR5_DT_S, limit_normals: str = "transfer"
) -> LimitationConfig:
    """The UR5's limitations at period dt_s with derived tolerances (see module doc).

    limit_normals : "transfer" (joint-space rows moved with J#, exact for the motion
    sent) or "eq3.1" (the seed's l = Jθ̇/||Jθ̇|| normals). Cached: the derivation
    takes ~2.5 s (60 configurations × 3 families × 6 Newton targets).
    """
    base = LimitationConfig(dt_s=dt_s, length_m=UR5_LENGTH_M)
    tol = derive_tolerances(get_robot("ur5"), dt_s, base)
    return config_from_tolerances(tol, base, limit_normals=limit_normals)
