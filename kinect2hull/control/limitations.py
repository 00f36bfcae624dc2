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

import math
import weakref
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..collision import query
from ..robots import RobotModel
from ..robots.dh import (
    _jacobian,
    _joint_axes,
    _rows_along,
    check_q,
    forward_kinematics,
    jacobian,
)
from ..robots.singularities import singularity_gradients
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
    axes : optional (z, o, z × o) of the joints, each (n, 3), from `frames`
    (robots.dh._joint_axes), reused by `gather`; None: recomputed there.
    """

    frames: np.ndarray
    jac: np.ndarray
    pinv: np.ndarray
    sigma: np.ndarray
    damping: float
    scale: np.ndarray
    axes: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None


def kinematics(model: RobotModel, q: np.ndarray, cfg: LimitationConfig) -> Kinematics:
    """FK, Jacobian and damped least-squares inverse (scaled metric)."""
    frames = forward_kinematics(model, q)
    axes = _joint_axes(frames)
    jac = _jacobian(model, frames, axes)
    scale = np.array([1.0 / cfg.length_m] * 3 + [1.0] * 3)
    js = jac * scale[:, None]
    u, s, vt = np.linalg.svd(js, full_matrices=False)
    smin = float(s[-1]) if len(s) == 6 else 0.0  # fewer than 6 joints: rank < 6
    if smin < cfg.sigma_damping:
        lam2 = cfg.lambda_max**2 * (1.0 - (smin / cfg.sigma_damping) ** 2)
    else:
        lam2 = 0.0
    if lam2 > 0:
        inv_s = s / (s * s + lam2)
    elif len(s) and s[-1] > 1e-12:  # descending: every σ is > 1e-12
        inv_s = 1.0 / s
    else:
        inv_s = np.where(s > 1e-12, 1.0 / np.maximum(s, 1e-300), 0.0)
    pinv = (vt.T * inv_s) @ u.T * scale[None, :]
    return Kinematics(frames, jac, pinv, s, math.sqrt(lam2), scale, axes)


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


class _ModelTables:
    """Per-model constants of `gather`, built once per model (models are immutable).

    Primitives are the k capsules then the m collision points; capsule ends are
    2c (end "a") and 2c + 1 (end "b").
    """

    def __init__(self, model: RobotModel) -> None:
        k = len(model.capsules)
        self.k = k
        self.prim_names = tuple(c.name for c in model.capsules) + tuple(
            p.name for p in model.collision_points
        )
        self.prim_links = np.concatenate((model.capsule_links, model.point_links))
        # a capsule's core point is its closest point moved in by the radius
        self.prim_radii = np.concatenate(
            (model.capsule_radii_m, np.zeros(len(model.collision_points)))
        )
        self.end_links = np.repeat(model.capsule_links, 2)
        self.end_radii = np.repeat(model.capsule_radii_m, 2)
        self.end_names = tuple(f"{c.name}.{e}" for c in model.capsules for e in "ab")
        n = model.n_joints
        self.joint_labels = tuple(
            f"{model.joint_names[j]}:{side}"
            for j in range(n)
            for side in ("lower", "upper")
        )
        # d = sign * q_j + offset for (lower_j, upper_j) interleaved: q - lo, hi - q
        self.joint_sign = np.tile([1.0, -1.0], n)  # also the rows ±e_j
        self.joint_offset = np.stack((-model.lower_rad, model.upper_rad), axis=1).ravel()
        self._excluded: dict[tuple[int, ...], np.ndarray] = {}
        for a in (self.prim_links, self.prim_radii, self.end_links, self.end_radii,
                  self.joint_sign, self.joint_offset):  # fmt: skip
            a.setflags(write=False)  # shared by every cycle

    def excluded_ends(self, exclude_links: tuple[int, ...]) -> np.ndarray:
        """(2k,) bool: capsule ends on a link a plane ignores."""
        key = tuple(exclude_links)
        out = self._excluded.get(key)
        if out is None:
            out = np.isin(self.end_links, key)
            out.setflags(write=False)
            self._excluded[key] = out
        return out


_TABLES: weakref.WeakKeyDictionary[RobotModel, _ModelTables] = weakref.WeakKeyDictionary()


def _tables(model: RobotModel) -> _ModelTables:
    t = _TABLES.get(model)
    if t is None:
        t = _TABLES[model] = _ModelTables(model)
    return t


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

    Row order: obstacle pairs (primitive-major, then hull), plane rows (plane, then
    capsule end), joint limits (joint, lower before upper), singularity families
    (model order). Built with array operations; `tests/test_control_limitations.py`
    checks it against a per-pair reference loop.
    """
    q = check_q(model, q)
    n = model.n_joints
    tb = _tables(model)
    gm = cfg.gather_m if gather_m is None else float(gather_m)
    frames = kin.frames
    labels: list[str] = []
    kinds: list[np.ndarray] = []
    dists: list[np.ndarray] = []
    dmins: list[np.ndarray] = []
    pts: list[np.ndarray] = []  # (r, 3) world points of obstacle rows
    plinks: list[np.ndarray] = []
    nrms: list[np.ndarray] = []
    min_d = np.inf
    near_n = np.zeros(3)

    # link capsules (and optional collision points) placed with one gather
    k = tb.k
    sel = frames[model.geometry_links]
    placed = (sel[:, :3, :3] @ model.geometry_local_m[:, :, None])[:, :, 0] + sel[
        :, :3, 3
    ]
    caps = placed[: 2 * k].reshape(k, 2, 3)
    radii = model.capsule_radii_m

    if env.hullset is not None and len(env.hullset):
        cpts = placed[2 * k :] if cfg.use_collision_points else None
        crad = np.zeros(len(cpts)) if cpts is not None else None
        res = query(env.hullset, caps, radii, cpts, crad, gm, backend=backend)
        dist = res.distance
        if dist.size:
            flat = int(dist.argmin())
            d0 = float(dist.flat[flat])
            if math.isfinite(d0):
                min_d = d0
                near_n = res.normal.reshape(-1, 3)[flat].copy()
        pi, hi = np.nonzero(dist < gm)
        if pi.size:
            nrm = res.normal[pi, hi]
            pts.append(res.point_robot[pi, hi] - tb.prim_radii[pi, None] * nrm)
            plinks.append(tb.prim_links[pi])
            nrms.append(nrm)
            ids, names = env.hullset.ids, tb.prim_names
            labels += [
                f"{names[p]}:{ids[h]}"
                for p, h in zip(pi.tolist(), hi.tolist(), strict=True)
            ]
            kinds.append(np.full(pi.size, KIND_OBSTACLE, dtype=np.int8))
            dists.append(dist[pi, hi])
            dm = np.where(pi < k, cfg.clearance_m, 0.0)
            if cfg.use_collision_points and np.any(pi >= k):
                dm[pi >= k] = model.point_min_distance_m[pi[pi >= k] - k]
            dmins.append(dm)

    ends = caps.reshape(2 * k, 3)
    for plane in env.planes:
        # a capsule's distance to a plane is the smaller of its two end spheres':
        # one row per end is exact and also holds when the capsule turns
        d_end = ends @ plane.normal + plane.offset_m - tb.end_radii
        d_end[tb.excluded_ends(plane.exclude_links)] = np.inf
        if plane.polygon is not None:  # bounded: only over its polygon (+ activation)
            d_end[~plane.in_bounds(ends, gm)] = np.inf
        if d_end.size:
            dm_plane = float(d_end.min())
            if dm_plane < min_d:
                min_d = dm_plane
                near_n = np.array(plane.normal)
        e = np.flatnonzero(d_end < gm)
        if e.size:
            names = tb.end_names
            labels += [f"{names[i]}:{plane.name}" for i in e.tolist()]
            kinds.append(np.full(e.size, KIND_PLANE, dtype=np.int8))
            dists.append(d_end[e])
            dmins.append(np.full(e.size, cfg.clearance_m))
            pts.append(ends[e])
            plinks.append(tb.end_links[e])
            nrms.append(plane.normal[None].repeat(e.size, axis=0))

    if pts:
        normal3 = np.concatenate(nrms) if len(nrms) > 1 else np.array(nrms[0])
        # a = J_pᵀ n (eq. 3.6, 3.8), without forming the (r, 3, n) Jacobians
        rows = _rows_along(
            model, frames, np.concatenate(plinks), np.concatenate(pts), normal3, kin.axes
        )
    else:
        rows = np.zeros((0, n))
        normal3 = np.zeros((0, 3))
    extra_rows: list[np.ndarray] = []

    if with_limits:
        thresh = cfg.joint_margin_rad + cfg.joint_gather_rad
        # (lower_j, upper_j) interleaved; infinite limits never pass the test
        d_lim = tb.joint_sign * q.repeat(2) + tb.joint_offset
        idx = np.flatnonzero(d_lim < thresh)
        if idx.size:
            labels += [tb.joint_labels[i] for i in idx.tolist()]
            kinds.append(np.full(idx.size, KIND_JOINT, dtype=np.int8))
            dists.append(d_lim[idx])
            dmins.append(np.full(idx.size, cfg.joint_margin_rad))
            r = np.zeros((idx.size, n))
            r[np.arange(idx.size), idx // 2] = tb.joint_sign[idx]
            extra_rows.append(r)
        smin = dict(cfg.singularity_min)
        if model.singularities and smin:
            ranges = {name: v + cfg.singularity_gather for name, v in smin.items()}
            fam = singularity_gradients(model, frames, ranges)
            if fam:
                labels += [f"singularity:{name}" for name, _, _ in fam]
                kinds.append(np.full(len(fam), KIND_SINGULAR, dtype=np.int8))
                dists.append(np.array([abs(m) for _, m, _ in fam]))
                dmins.append(np.array([smin[name] for name, _, _ in fam]))
                extra_rows.append(
                    np.array([g if m >= 0 else -g for _, m, g in fam]).reshape(-1, n)
                )
    if extra_rows:
        extra = np.concatenate(extra_rows)
        rows = np.concatenate((rows, extra))
        normal3 = np.concatenate((normal3, np.full((len(extra), 3), np.nan)))

    zrows: list[np.ndarray] = []
    zlabels: list[str] = []
    if env.zones:
        tool = frames[-1, :3, :3] @ model.tool_transform[:3, 3] + frames[-1, :3, 3]
        for zone in env.zones:
            if np.all(tool >= zone.lo) and np.all(tool <= zone.hi):
                zrows.append(zone.normals)
                zlabels.extend(f"{zone.name}[{i}]" for i in range(len(zone.normals)))
    zone_rows = np.vstack(zrows) if zrows else np.zeros((0, 6))
    return Limitations(
        labels=tuple(labels),
        kind=np.concatenate(kinds) if kinds else np.zeros(0, dtype=np.int8),
        dist=np.concatenate(dists) if dists else np.zeros(0),
        dmin=np.concatenate(dmins) if dmins else np.zeros(0),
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
