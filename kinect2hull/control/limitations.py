"""Limitations as rows of one linear system: obstacles, planes, joints, singularities.

Every limitation i has a distance d_i to its limit (metres for obstacles, radians for
joint limits, the measure's unit for singularities), a minimum d_min,i it must keep,
and a joint-space row a_i (n,) with ḋ_i = a_iᵀ q̇:

- obstacle pair (link primitive, hull or plane): a_i = J_pᵀ n, n the unit normal
  from the obstacle toward the robot at the primitive's closest point p and J_p that
  point's (3, n) Jacobian (eq. 3.6). Any point on any link: the same row.
- joint limit j: a_i = ±e_j (d = q_j - lower or upper - q_j).
- singularity family: a_i = sign(m) ∇m, d = |m| (robots.singularities).
- virtual objects act on the twist directly: rows r (6,) with r·v >= 0 (zones).

`twist_rows` moves the joint-space rows to the effector: with q̇ = J# v,
`a_iᵀ q̇ = (J#ᵀ a_i)ᵀ v`, which is eq. 3.11 `l_vp = (J_p J⁻¹)ᵀ l_p` with J⁻¹ replaced by
the damped least-squares inverse J# that also turns v* into q̇ — so a twist satisfying
the transferred row makes the limitation's rate exactly what the row says for the
joint motion actually sent (first order). The seed's eq. 3.1 normal l = Jθ̇/||Jθ̇||
for joint limits and singularities is available as `limit_normals="eq3.1"`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..collision import query
from ..robots import RobotModel
from ..robots.dh import _linear_jacobians, check_q, forward_kinematics, jacobian
from ..robots.singularities import singularity_states
from .interface import Environment

KIND_OBSTACLE, KIND_PLANE, KIND_JOINT, KIND_SINGULAR = 0, 1, 2, 3
KIND_NAMES = ("obstacle", "plane", "joint-limit", "singularity")
LIMIT_NORMALS = ("transfer", "eq3.1")


@dataclass(frozen=True)
class LimitationConfig:
    """How limitations are gathered (defaults tuned for JACO at 100 Hz)."""

    dt_s: float = 0.01
    """Control period Δt (s): JACO's 100 Hz velocity command rate."""
    clearance_m: float = 0.02
    """d_min of every link capsule against hulls and planes (metres): the distance
    kept while sliding. 2 cm covers the hulls' scan noise (~5 mm at 1 m) plus margin."""
    gather_m: float = 0.06
    """Obstacle pairs closer than this are gathered (metres). Must exceed clearance +
    one period of the fastest link point (≲1 m/s · 0.01 s) so nothing is missed."""
    use_collision_points: bool = False
    """Also gather the seed's collision points (§3.2.3; d_min = link diameter)."""
    joint_margin_rad: float = 0.05
    """d_min of finite joint limits (rad)."""
    joint_gather_rad: float = 0.15
    """Joint limits gathered within margin + this (rad): > one period at the fastest
    joint (0.84 rad/s · 0.01 s) with a wide safety factor."""
    singularity_min: tuple[tuple[str, float], ...] = (
        ("wrist", 0.05),
        ("elbow", 0.05),
        ("shoulder", 0.03),
    )
    """d_min per singularity family (the measure's unit: sine for wrist and elbow,
    metres for shoulder). Families not listed are ignored."""
    singularity_gather: float = 0.1
    """Families gathered within d_min + this."""
    length_m: float = 0.2
    """Characteristic length L (metres) weighing rotation against translation: the
    twist metric is ||v||² + L²||ω||², i.e. a rotation costs as much as the motion it
    gives a point L from the tool — about the JACO hand's length (tool to wrist)."""
    sigma_damping: float = 0.05
    """Damped least squares starts when σ_min of the scaled Jacobian [J_v / L; J_ω]
    drops below this (dimensionless)."""
    lambda_max: float = 0.05
    """Largest DLS damping λ (at σ_min = 0), Nakamura-Hanafusa / Chiaverini schedule
    λ² = λ_max² (1 - (σ_min/σ_damping)²)."""
    limit_normals: str = "transfer"
    """"transfer": joint limits and singularities moved to the effector with J#ᵀ a
    (exact for the motion sent); "eq3.1": the seed's normal l = Jθ̇/||Jθ̇||."""


@dataclass(frozen=True)
class Kinematics:
    """J, its DLS inverse and conditioning at one configuration.

    frames : (n+1, 4, 4). jac : (6, n) [v; ω] base frame. pinv : (n, 6) J# with
    q̇ = J# v. sigma : singular values of the scaled Jacobian (descending).
    damping : λ used. scale : (6,) [1/L]*3 + [1]*3, the metric's u = scale * v.
    """

    frames: np.ndarray
    jac: np.ndarray
    pinv: np.ndarray
    sigma: np.ndarray
    damping: float
    scale: np.ndarray


def kinematics(model: RobotModel, q: np.ndarray, cfg: LimitationConfig) -> Kinematics:
    """FK, Jacobian and damped least-squares inverse (scaled metric)."""
    frames = forward_kinematics(model, q)
    jac = jacobian(model, q, frames)
    scale = np.array([1.0 / cfg.length_m] * 3 + [1.0] * 3)
    js = jac * scale[:, None]
    u, s, vt = np.linalg.svd(js, full_matrices=False)
    smin = float(s[-1]) if len(s) == 6 else 0.0  # fewer than 6 joints: rank < 6
    if smin < cfg.sigma_damping:
        lam2 = cfg.lambda_max**2 * (1.0 - (smin / cfg.sigma_damping) ** 2)
    else:
        lam2 = 0.0
    inv_s = (
        s / (s * s + lam2)
        if lam2 > 0
        else np.where(s > 1e-12, 1.0 / np.maximum(s, 1e-300), 0.0)
    )
    pinv = (vt.T * inv_s) @ u.T * scale[None, :]
    return Kinematics(frames, jac, pinv, s, float(np.sqrt(lam2)), scale)


@dataclass(frozen=True)
class Limitations:
    """The limitations gathered at one configuration.

    labels : (k,) str. kind : (k,) int8 KIND_*. dist, dmin : (k,).
    rows_q : (k, n) joint-space rows a_i (ḋ_i = a_i · q̇).
    normal3 : (k, 3) world normal of obstacle/plane limitations (NaN for others).
    zone_rows : (z, 6) twist rows (>= 0) of the virtual zones the tool is in;
    zone_labels : (z,) str.
    min_distance_m : smallest signed distance robot ↔ hulls/planes found (+inf none).
    nearest_normal : (3,) normal of that contact (zeros if none).
    """

    labels: tuple[str, ...]
    kind: np.ndarray
    dist: np.ndarray
    dmin: np.ndarray
    rows_q: np.ndarray
    normal3: np.ndarray
    zone_rows: np.ndarray
    zone_labels: tuple[str, ...]
    min_distance_m: float
    nearest_normal: np.ndarray

    def __len__(self) -> int:
        return len(self.labels)


def _capsule_names(model: RobotModel) -> tuple[str, ...]:
    return tuple(c.name for c in model.capsules)


def gather(
    model: RobotModel,
    q: Any,
    env: Environment,
    cfg: LimitationConfig,
    kin: Kinematics,
    gather_m: float | None = None,
    backend: str = "gjk",
    with_limits: bool = True,
) -> Limitations:
    """All limitations within their gathering ranges at q (n,).

    gather_m : obstacle range (defaults to cfg.gather_m). backend : collision
    backend for the hulls ("gjk" | "fcl"). with_limits : also joint limits and
    singularities (the baselines may leave them out).
    """
    q = check_q(model, q)
    n = model.n_joints
    gm = cfg.gather_m if gather_m is None else float(gather_m)
    frames = kin.frames
    labels: list[str] = []
    kinds: list[int] = []
    dists: list[float] = []
    dmins: list[float] = []
    pts: list[np.ndarray] = []  # (3,) world point of obstacle rows
    plinks: list[int] = []
    nrms: list[np.ndarray] = []
    min_d = np.inf
    near_n = np.zeros(3)

    # link capsules (and optional collision points) placed with one gather
    k = model.capsule_links.shape[0]
    sel = frames[model.geometry_links]
    placed = (sel[:, :3, :3] @ model.geometry_local_m[:, :, None])[:, :, 0] + sel[
        :, :3, 3
    ]
    caps = placed[: 2 * k].reshape(k, 2, 3)
    radii = model.capsule_radii_m
    cap_names = _capsule_names(model)

    if env.hullset is not None and len(env.hullset):
        cpts = placed[2 * k :] if cfg.use_collision_points else None
        crad = np.zeros(len(cpts)) if cpts is not None else None
        res = query(env.hullset, caps, radii, cpts, crad, gm, backend=backend)
        dist = res.distance
        dmin_rows = np.r_[
            np.full(k, cfg.clearance_m),
            model.point_min_distance_m if cpts is not None else np.zeros(0),
        ]
        if dist.size:
            flat = int(np.argmin(dist))
            if np.isfinite(dist.flat[flat]):
                min_d = float(dist.flat[flat])
                near_n = np.array(res.normal.reshape(-1, 3)[flat])
        for p, h in zip(*np.nonzero(dist < gm), strict=True):
            nrm = res.normal[p, h]
            if p < k:
                core = res.point_robot[p, h] - radii[p] * nrm
                link = int(model.capsule_links[p])
                name = cap_names[p]
            else:
                core = res.point_robot[p, h]
                link = int(model.point_links[p - k])
                name = model.collision_points[p - k].name
            labels.append(f"{name}:{env.hullset.ids[h]}")
            kinds.append(KIND_OBSTACLE)
            dists.append(float(dist[p, h]))
            dmins.append(float(dmin_rows[p]))
            pts.append(core)
            plinks.append(link)
            nrms.append(nrm)

    for plane in env.planes:
        # a capsule's distance to a plane is the smaller of its two end spheres':
        # one row per end is exact and also holds when the capsule turns
        ends = caps.reshape(2 * k, 3)
        d_end = ends @ plane.normal + plane.offset_m - np.repeat(radii, 2)
        excl = np.isin(np.repeat(model.capsule_links, 2), plane.exclude_links)
        d_end = np.where(excl, np.inf, d_end)
        if d_end.size and np.min(d_end) < min_d:
            min_d = float(np.min(d_end))
            near_n = np.array(plane.normal)
        for e in np.flatnonzero(d_end < gm):
            c = e // 2
            labels.append(f"{cap_names[c]}.{'ab'[e % 2]}:{plane.name}")
            kinds.append(KIND_PLANE)
            dists.append(float(d_end[e]))
            dmins.append(cfg.clearance_m)
            pts.append(ends[e])
            plinks.append(int(model.capsule_links[c]))
            nrms.append(plane.normal)

    n_obs = len(labels)
    rows = np.zeros((n_obs, n))
    if n_obs:
        jp = _linear_jacobians(
            model, frames, np.array(plinks, dtype=np.int64), np.array(pts)
        )
        normal3 = np.array(nrms)
        rows = np.einsum("kj,kjn->kn", normal3, jp)  # a = J_pᵀ n (eq. 3.6, 3.8)
    else:
        normal3 = np.zeros((0, 3))
    extra_rows: list[np.ndarray] = []

    if with_limits:
        lo, hi = model.lower_rad, model.upper_rad
        for j in range(n):
            for d, sgn, side in (
                (q[j] - lo[j], 1.0, "lower"),
                (hi[j] - q[j], -1.0, "upper"),
            ):
                if np.isfinite(d) and d < cfg.joint_margin_rad + cfg.joint_gather_rad:
                    labels.append(f"{model.joint_names[j]}:{side}")
                    kinds.append(KIND_JOINT)
                    dists.append(float(d))
                    dmins.append(cfg.joint_margin_rad)
                    r = np.zeros(n)
                    r[j] = sgn
                    extra_rows.append(r)
        smin = dict(cfg.singularity_min)
        if model.singularities and smin:
            for s in singularity_states(model, q, frames, kin.jac):
                if s.name not in smin:
                    continue
                d = abs(s.measure)
                if d < smin[s.name] + cfg.singularity_gather:
                    sgn = 1.0 if s.measure >= 0 else -1.0
                    labels.append(f"singularity:{s.name}")
                    kinds.append(KIND_SINGULAR)
                    dists.append(d)
                    dmins.append(smin[s.name])
                    extra_rows.append(sgn * s.gradient)
    if extra_rows:
        rows = np.vstack((rows, np.array(extra_rows)))
        normal3 = np.vstack((normal3, np.full((len(extra_rows), 3), np.nan)))

    tool = frames[-1, :3, :3] @ model.tool_transform[:3, 3] + frames[-1, :3, 3]
    zrows: list[np.ndarray] = []
    zlabels: list[str] = []
    for zone in env.zones:
        if np.all(tool >= zone.lo) and np.all(tool <= zone.hi):
            zrows.append(zone.normals)
            zlabels.extend(f"{zone.name}[{i}]" for i in range(len(zone.normals)))
    zone_rows = np.vstack(zrows) if zrows else np.zeros((0, 6))
    return Limitations(
        labels=tuple(labels),
        kind=np.array(kinds, dtype=np.int8),
        dist=np.array(dists, dtype=np.float64),
        dmin=np.array(dmins, dtype=np.float64),
        rows_q=rows,
        normal3=normal3,
        zone_rows=zone_rows,
        zone_labels=tuple(zlabels),
        min_distance_m=min_d,
        nearest_normal=near_n,
    )


def twist_rows(lim: Limitations, kin: Kinematics, mode: str = "transfer") -> np.ndarray:
    """(k, 6) effector-twist rows of the joint-space rows (eq. 3.11 via J#).

    Row i satisfies row_i · v == a_i · (J# v). mode "eq3.1" replaces the rows of
    joint limits and singularities by the seed's normal: with θ̇ = -a/||a|| (the unit
    joint motion toward the limit) and w = J θ̇, row = -||a|| w / ||w||², i.e. the
    rate along l = w/||w|| (eq. 3.1) scaled so motion along l has the right rate.
    """
    rows = lim.rows_q @ kin.pinv
    if mode == "transfer":
        return rows
    if mode != "eq3.1":
        raise ValueError(f"limit_normals: expected one of {LIMIT_NORMALS}, got {mode!r}")
    sel = np.flatnonzero((lim.kind == KIND_JOINT) | (lim.kind == KIND_SINGULAR))
    for i in sel:
        a = lim.rows_q[i]
        na = float(np.linalg.norm(a))
        if na == 0:
            rows[i] = 0.0
            continue
        w = kin.jac @ (-a / na)  # eq. 3.1 numerator
        ww = float(w @ w)
        rows[i] = -na * w / ww if ww > 1e-24 else 0.0
    return rows


def eq31_normal(model: RobotModel, q: Any, qdot_toward: Any) -> np.ndarray:
    """The seed's eq. 3.1 normal l = J θ̇ / ||J θ̇|| (6,), base frame [v; ω]."""
    jac = jacobian(model, q)
    w = jac @ np.asarray(qdot_toward, dtype=np.float64)
    nw = float(np.linalg.norm(w))
    return w / nw if nw > 0 else np.zeros(6)
