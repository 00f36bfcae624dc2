"""Serial robots from a Denavit-Hartenberg table: immutable model data + pure kinematics.

Conventions, used by every function here:

- **Standard (distal) DH**: `A_i = Rz(θ_i) Tz(d_i) Tx(a_i) Rx(α_i)` maps DH frame i
  coordinates to DH frame i-1. Joint i turns about (or slides along) z of frame i-1.
- **Joint conventions** as drivers use them: for a revolute joint `θ_i = sign_i·q_i +
  offset_i` (Kinova: θ1 = −q1, θ2 = q2 − π/2 …); for a prismatic joint
  `d_i = sign_i·q_i + d_i(row)` and `θ_i = offset_i`. `q` is what the robot reports.
- **Links**: link 0 is the fixed base (rigid with DH frame 0); link i (1..n) is the
  body moved by joint i and is rigid with DH frame i. A point on link i depends on
  q_1..q_i only, so columns i+1..n of its Jacobian are zero.
- **Frames**: everything is returned in the model's *base frame*, the frame
  `base_transform` maps DH frame 0 into (`p_base = base_transform · p_dh0`); place a
  robot in a scene with `with_base`. `tool_transform` maps tool coordinates to DH
  frame n (`p_flange = tool_transform · p_tool`).
- **Twists and Jacobians**: rows `[v; ω]`, both in the base frame; v is the velocity
  of the point in question (the tool point for `jacobian`). Units m/s and rad/s per
  rad/s of q (per m/s for prismatic joints).

The model is data (pinocchio's model/data split): no function mutates it and no state
lives in it. All arrays inside are read-only.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np

from ..errors import ConfigError
from ..validate import check_transform

JOINT_TYPES = ("revolute", "prismatic")


def _readonly(arr: Any, dtype: Any = np.float64) -> np.ndarray:
    out = np.array(arr, dtype=dtype)
    out.setflags(write=False)
    return out


@dataclass(frozen=True)
class DHRow:
    """One row of a standard DH table plus the driver's joint convention.

    a_m : link length along x_i, metres.
    d_m : link offset along z_{i-1}, metres (constant part for prismatic joints).
    alpha_rad : link twist about x_i, radians.
    theta_offset_rad : `offset_i` in θ_i = sign_i·q_i + offset_i, radians.
    sign : +1 or −1, `sign_i` above.
    joint_type : "revolute" or "prismatic".
    """

    a_m: float
    d_m: float
    alpha_rad: float
    theta_offset_rad: float = 0.0
    sign: float = 1.0
    joint_type: str = "revolute"

    def __post_init__(self) -> None:
        if self.sign not in (1.0, -1.0):
            raise ConfigError(f"DHRow.sign: expected +1 or -1, got {self.sign!r}")
        if self.joint_type not in JOINT_TYPES:
            raise ConfigError(
                f"DHRow.joint_type: expected one of {', '.join(JOINT_TYPES)}, "
                f"got {self.joint_type!r}"
            )
        for name in ("a_m", "d_m", "alpha_rad", "theta_offset_rad"):
            if not np.isfinite(getattr(self, name)):
                raise ConfigError(
                    f"DHRow.{name}: must be finite, got {getattr(self, name)}"
                )


@dataclass(frozen=True)
class Capsule:
    """A capsule rigid with one link: all points within `radius_m` of segment p0–p1.

    name : str. link : int, 0..n (see module doc). p0_m, p1_m : (3,) segment ends in
    the link's DH frame, metres. radius_m : float, metres.
    """

    name: str
    link: int
    p0_m: tuple[float, float, float]
    p1_m: tuple[float, float, float]
    radius_m: float


@dataclass(frozen=True)
class CollisionPoint:
    """A point rigid with one link where obstacle distances are measured (seed §3.2.3).

    name : str. link : int, 0..n. p_m : (3,) position in the link's DH frame, metres.
    min_distance_m : float, closest allowed approach to an obstacle; the seed uses the
    diameter of the link the point is on.
    """

    name: str
    link: int
    p_m: tuple[float, float, float]
    min_distance_m: float


@dataclass(frozen=True)
class SingularitySpec:
    """A singularity family of one robot, evaluated by `robots.singularities`.

    name : str, e.g. "wrist". kind : "wrist" | "elbow" | "shoulder".
    joints : 1-based joint indices the measure uses (wrist: the three joints whose
        axes are checked, middle one is the moving one; elbow: the elbow joint).
    points : ((link, (x, y, z)), …) points the measure uses, in link DH frames,
        metres (elbow: shoulder, elbow, wrist points; shoulder: the wrist centre).
    note : str, what the measure is and how exact it is for this robot.
    """

    name: str
    kind: str
    joints: tuple[int, ...]
    points: tuple[tuple[int, tuple[float, float, float]], ...] = ()
    note: str = ""


@dataclass(frozen=True, eq=False)
class RobotModel:
    """An immutable serial robot: DH table, limits, frames, collision geometry, citation.

    name : str, registry key ("jaco", "ur5").
    dh : tuple of DHRow, one per joint (n rows).
    joint_names : tuple of n str.
    lower_rad, upper_rad : (n,) float64, joint position limits in q (rad; m for
        prismatic joints); ±inf for continuous joints.
    velocity_limit_rad_s : (n,) float64, |q̇| limits.
    base_transform : (4, 4) DH frame 0 → model base frame.
    tool_transform : (4, 4) tool frame → DH frame n (flange).
    configurations : name → (n,) joint values q, read-only mapping.
    capsules : tuple of Capsule, link collision volumes.
    collision_points : tuple of CollisionPoint.
    singularities : tuple of SingularitySpec.
    link_names : tuple of n+1 str, link 0 (base) … link n.
    citation : str, where the numbers come from.
    notes : str, conventions worth knowing (e.g. the URDF correspondence).
    """

    name: str
    dh: tuple[DHRow, ...]
    joint_names: tuple[str, ...]
    lower_rad: np.ndarray
    upper_rad: np.ndarray
    velocity_limit_rad_s: np.ndarray
    base_transform: np.ndarray
    tool_transform: np.ndarray
    configurations: Mapping[str, tuple[float, ...]]
    capsules: tuple[Capsule, ...] = ()
    collision_points: tuple[CollisionPoint, ...] = ()
    singularities: tuple[SingularitySpec, ...] = ()
    link_names: tuple[str, ...] = ()
    citation: str = ""
    notes: str = ""
    # derived, read-only arrays (filled in __post_init__)
    _mc: np.ndarray = field(init=False, repr=False)
    _ms: np.ndarray = field(init=False, repr=False)
    _m0: np.ndarray = field(init=False, repr=False)
    sign: np.ndarray = field(init=False, repr=False)
    prismatic: np.ndarray = field(init=False, repr=False)
    theta_offset: np.ndarray = field(init=False, repr=False)
    capsule_links: np.ndarray = field(init=False, repr=False)
    capsule_segments_local_m: np.ndarray = field(init=False, repr=False)
    capsule_radii_m: np.ndarray = field(init=False, repr=False)
    point_links: np.ndarray = field(init=False, repr=False)
    points_local_m: np.ndarray = field(init=False, repr=False)
    point_min_distance_m: np.ndarray = field(init=False, repr=False)
    has_prismatic: bool = field(init=False, repr=False)
    geometry_links: np.ndarray = field(init=False, repr=False)
    geometry_local_m: np.ndarray = field(init=False, repr=False)
    _link_weight: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        n = len(self.dh)
        if n == 0:
            raise ConfigError(f"robot {self.name}: empty DH table")
        if len(self.joint_names) != n:
            raise ConfigError(
                f"robot {self.name}: {len(self.joint_names)} joint names, {n} rows"
            )
        link_names = self.link_names or tuple(f"link{i}" for i in range(n + 1))
        if len(link_names) != n + 1:
            raise ConfigError(f"robot {self.name}: expected {n + 1} link names")
        set_ = object.__setattr__
        set_(self, "link_names", tuple(link_names))
        for fname in ("lower_rad", "upper_rad", "velocity_limit_rad_s"):
            arr = np.asarray(getattr(self, fname), dtype=np.float64)
            if arr.shape != (n,):
                raise ConfigError(f"robot {self.name}: {fname} must have shape ({n},)")
            set_(self, fname, _readonly(arr))
        if np.any(self.lower_rad >= self.upper_rad):
            raise ConfigError(f"robot {self.name}: lower_rad must be < upper_rad")
        if not np.all(np.isfinite(self.velocity_limit_rad_s)) or np.any(
            self.velocity_limit_rad_s <= 0
        ):
            raise ConfigError(
                f"robot {self.name}: velocity limits must be finite and > 0"
            )
        for fname in ("base_transform", "tool_transform"):
            set_(self, fname, _readonly(check_transform(getattr(self, fname), fname)))
        confs = {}
        for key, val in dict(self.configurations).items():
            vals = tuple(float(v) for v in val)
            if len(vals) != n or not np.all(np.isfinite(vals)):
                raise ConfigError(
                    f"robot {self.name}: configuration {key!r} needs {n} values"
                )
            confs[str(key)] = vals
        set_(self, "configurations", MappingProxyType(confs))

        a = np.array([r.a_m for r in self.dh])
        d = np.array([r.d_m for r in self.dh])
        alpha = np.array([r.alpha_rad for r in self.dh])
        ca, sa = np.cos(alpha), np.sin(alpha)
        # A_i = M0 + cos θ · Mc + sin θ · Ms (+ q·Md for prismatic): three array ops
        mc = np.zeros((n, 4, 4))
        ms = np.zeros((n, 4, 4))
        m0 = np.zeros((n, 4, 4))
        mc[:, 0, 0], mc[:, 0, 3], mc[:, 1, 1], mc[:, 1, 2] = 1.0, a, ca, -sa
        ms[:, 1, 0], ms[:, 1, 3], ms[:, 0, 1], ms[:, 0, 2] = 1.0, a, -ca, sa
        m0[:, 2, 1], m0[:, 2, 2], m0[:, 2, 3], m0[:, 3, 3] = sa, ca, d, 1.0
        set_(self, "_mc", _readonly(mc))
        set_(self, "_ms", _readonly(ms))
        set_(self, "_m0", _readonly(m0))
        set_(self, "sign", _readonly([r.sign for r in self.dh]))
        set_(
            self,
            "prismatic",
            _readonly([r.joint_type == "prismatic" for r in self.dh], bool),
        )
        set_(self, "theta_offset", _readonly([r.theta_offset_rad for r in self.dh]))
        # (n+1, n): row L holds sign_j where joint j+1 moves link L (j < L), else 0
        lw = (np.arange(n)[None, :] < np.arange(n + 1)[:, None]) * self.sign[None, :]
        set_(self, "_link_weight", _readonly(lw))

        for c in self.capsules:
            if not 0 <= c.link <= n or not c.radius_m > 0:
                raise ConfigError(
                    f"robot {self.name}: capsule {c.name!r} has a bad link/radius"
                )
        for p in self.collision_points:
            if not 0 <= p.link <= n or not p.min_distance_m >= 0:
                raise ConfigError(
                    f"robot {self.name}: point {p.name!r} has a bad link/distance"
                )
        k = len(self.capsules)
        set_(self, "capsule_links", _readonly([c.link for c in self.capsules], np.int64))
        set_(
            self,
            "capsule_segments_local_m",
            _readonly(
                np.array([[c.p0_m, c.p1_m] for c in self.capsules]).reshape(k, 2, 3)
            ),
        )
        set_(self, "capsule_radii_m", _readonly([c.radius_m for c in self.capsules]))
        m = len(self.collision_points)
        set_(
            self,
            "point_links",
            _readonly([p.link for p in self.collision_points], np.int64),
        )
        set_(
            self,
            "points_local_m",
            _readonly(np.array([p.p_m for p in self.collision_points]).reshape(m, 3)),
        )
        set_(
            self,
            "point_min_distance_m",
            _readonly([p.min_distance_m for p in self.collision_points]),
        )
        set_(self, "has_prismatic", bool(np.any(self.prismatic)))
        # capsule ends (2k) then collision points (m): one gather per cycle
        set_(
            self,
            "geometry_links",
            _readonly(
                np.r_[np.repeat(self.capsule_links, 2), self.point_links], np.int64
            ),
        )
        local = np.vstack(
            (self.capsule_segments_local_m.reshape(2 * k, 3), self.points_local_m)
        )
        set_(self, "geometry_local_m", _readonly(local))

    @property
    def n_joints(self) -> int:
        """Number of joints n."""
        return len(self.dh)

    def configuration(self, name: str) -> np.ndarray:
        """(n,) float64 joint values of a named configuration; ConfigError if unknown."""
        if name not in self.configurations:
            raise ConfigError(
                f"robot {self.name}: no configuration {name!r} "
                f"(known: {', '.join(self.configurations)})"
            )
        return np.array(self.configurations[name], dtype=np.float64)


def with_base(model: RobotModel, base2world: np.ndarray) -> RobotModel:
    """A copy of `model` whose base frame is placed at `base2world` (4, 4) in a world.

    All kinematics of the returned model are in that world frame.
    """
    b2w = check_transform(base2world, "base2world")
    return dataclasses.replace(model, base_transform=b2w @ model.base_transform)


def check_q(model: RobotModel, q: Any) -> np.ndarray:
    """Return joint values as a (..., n) float64 array; ValueError naming the shape."""
    arr = np.asarray(q, dtype=np.float64)
    if arr.ndim == 0 or arr.shape[-1] != model.n_joints:
        raise ValueError(
            f"q: expected shape (..., {model.n_joints}) for {model.name}, got {arr.shape}"
        )
    if not np.isfinite(arr.sum()):  # one reduction: NaN/inf propagate into the sum
        raise ValueError(f"q: holds NaN or inf: {arr.tolist()}")
    return arr


def joint_angles(model: RobotModel, q: Any) -> np.ndarray:
    """DH angles θ (..., n) for joint values q (..., n): θ = sign·q + offset."""
    q = check_q(model, q)
    return np.where(
        model.prismatic, model.theta_offset, model.sign * q + model.theta_offset
    )


def forward_kinematics(model: RobotModel, q: Any) -> np.ndarray:
    """All DH frames in the base frame.

    q : (n,) or (..., n) joint values (rad; m for prismatic joints).
    Returns (n+1, 4, 4) (or (..., n+1, 4, 4)) float64: frames[0] = base_transform
    (DH frame 0 → base), frames[i] = DH frame i → base. The tool pose is
    `frames[-1] @ model.tool_transform` (see `ee_pose`).
    """
    q = check_q(model, q)
    if model.has_prismatic:
        theta = np.where(
            model.prismatic, model.theta_offset, model.sign * q + model.theta_offset
        )
    else:
        theta = model.sign * q + model.theta_offset
    c = np.cos(theta)[..., None, None]
    s = np.sin(theta)[..., None, None]
    mats = model._m0 + c * model._mc + s * model._ms
    if model.has_prismatic:
        mats[..., :, 2, 3] += np.where(model.prismatic, model.sign * q, 0.0)
    # inclusive prefix product [base, A1, ..., An] -> [base, base A1, ...] in
    # ceil(log2(n+1)) batched matmuls (Hillis-Steele scan) instead of n small ones
    n = model.n_joints
    if q.ndim == 1:
        base = model.base_transform[None]
    else:
        base = np.broadcast_to(model.base_transform, q.shape[:-1] + (1, 4, 4))
    frames = np.concatenate((base, mats), axis=-3)
    step = 1
    while step <= n:
        head = frames[..., :step, :, :]
        tail = frames[..., :-step, :, :] @ frames[..., step:, :, :]
        frames = np.concatenate((head, tail), axis=-3)
        step *= 2
    return frames


def ee_pose(model: RobotModel, q: Any, frames: np.ndarray | None = None) -> np.ndarray:
    """(4, 4) (or (..., 4, 4)) tool frame → base frame at joint values q.

    frames : optional (n+1, 4, 4) output of `forward_kinematics(model, q)` to reuse.
    """
    if frames is None:
        frames = forward_kinematics(model, q)
    return frames[..., -1, :, :] @ model.tool_transform


def _check_links(model: RobotModel, links: Any, m: int) -> np.ndarray:
    li = np.asarray(links)
    if li.ndim == 0:
        li = np.full(m, int(li))
    if li.shape != (m,) or not np.issubdtype(li.dtype, np.integer):
        raise ValueError(f"links: expected ({m},) integers, got {li.dtype} {li.shape}")
    if m and (li.min() < 0 or li.max() > model.n_joints):
        raise ValueError(
            f"links: indices must be in 0..{model.n_joints}, got {li.tolist()}"
        )
    return li.astype(np.int64, copy=False)


def _as_points(p: Any, name: str) -> tuple[np.ndarray, bool]:
    arr = np.asarray(p, dtype=np.float64)
    single = arr.ndim == 1
    arr = arr.reshape(-1, 3) if arr.size or single else arr.reshape(0, 3)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"{name}: expected shape (3,) or (m, 3), got {np.shape(p)}")
    return arr, single


def _positions(frames: np.ndarray, li: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Unchecked: (m, 3) base-frame positions of link-local points."""
    sel = frames[li]
    return (sel[:, :3, :3] @ pts[:, :, None])[:, :, 0] + sel[:, :3, 3]


# vec(skew(z)) = _SKEW @ z, so that skew(z) @ r = z × r
_SKEW = np.zeros((9, 3))
_SKEW[[7, 2, 3], [0, 1, 2]] = 1.0
_SKEW[[5, 6, 1], [0, 1, 2]] = -1.0
_SKEW.setflags(write=False)


# a × b = a[_C1] * b[_C2] - a[_C2] * b[_C1] (component permutations)
_C1 = np.array([1, 2, 0])
_C2 = np.array([2, 0, 1])
_C1.setflags(write=False)
_C2.setflags(write=False)


def _joint_axes(frames: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unchecked: (z, o, z × o), each (n, 3): axis, a point on it and their cross
    product for every joint (joint j+1 turns about z of frame j through its origin).

    Depends on the frames only, so a cycle computes it once and hands it to every
    `_linear_jacobians` call (the `axes` argument)."""
    z = frames[:-1, :3, 2]
    o = frames[:-1, :3, 3]
    zxo = z[:, _C1] * o[:, _C2] - z[:, _C2] * o[:, _C1]
    return z, o, zxo


def _linear_jacobians(
    model: RobotModel,
    frames: np.ndarray,
    li: np.ndarray,
    pts: np.ndarray,
    axes: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> np.ndarray:
    """Unchecked: (m, 3, n) Jacobians of base-frame points rigid with links li.

    axes : optional `_joint_axes(frames)` to reuse within one cycle.
    """
    z, _, zxo = _joint_axes(frames) if axes is None else axes
    m = pts.shape[0]
    # column j = z_j × (p - o_j) = -(p × z_j + z_j × o_j); p × z_j = skew(p) z_j for
    # all points and joints in one batched product
    pxz = (pts @ _SKEW.T).reshape(m, 3, 3) @ z.T  # (m, 3, n)
    cols = -(pxz + zxo.T[None])
    if model.has_prismatic:
        cols = np.where(model.prismatic[None, None, :], z.T[None], cols)
    # joint j+1 moves link li iff j < li; the sign of q_j enters every column
    return cols * model._link_weight[li][:, None, :]


def _rows_along(
    model: RobotModel,
    frames: np.ndarray,
    li: np.ndarray,
    pts: np.ndarray,
    dirs: np.ndarray,
    axes: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> np.ndarray:
    """Unchecked: (m, n) rows dirs_k · J_p_k (the rate of p_k along dirs_k per q̇).

    Same as `einsum("kj,kjn->kn", dirs, _linear_jacobians(...))` without the (m, 3, n)
    intermediate: (z_j × (p - o_j)) · d = z_j · (p × d) - d · (z_j × o_j).
    """
    z, _, zxo = _joint_axes(frames) if axes is None else axes
    pxd = pts[:, _C1] * dirs[:, _C2] - pts[:, _C2] * dirs[:, _C1]
    rows = pxd @ z.T - dirs @ zxo.T
    if model.has_prismatic:
        rows = np.where(model.prismatic[None, :], dirs @ z.T, rows)
    return rows * model._link_weight[li]


def points_positions(
    model: RobotModel, q: Any, links: Any, p_local: Any, frames: np.ndarray | None = None
) -> np.ndarray:
    """Base-frame positions (m, 3) of points p_local (m, 3) rigid with `links` (m,).

    p_local : metres, each in the DH frame of its link. links : ints 0..n.
    frames : optional `forward_kinematics(model, q)` to reuse (q must be (n,)).
    """
    pts, _ = _as_points(p_local, "p_local")
    li = _check_links(model, links, pts.shape[0])
    if frames is None:
        frames = forward_kinematics(model, q)
    return _positions(frames, li, pts)


def points_jacobians_world(
    model: RobotModel,
    q: Any,
    links: Any,
    points_base: Any,
    frames: np.ndarray | None = None,
) -> np.ndarray:
    """Linear-velocity Jacobians (m, 3, n) of base-frame points rigid with `links`.

    points_base : (m, 3) where the points are now (e.g. closest points on capsules),
    metres, base frame; each point moves with its link (ints 0..n). Column j is the
    velocity of the point per unit q̇_j; columns of joints beyond the link are zero
    (eq. 3.6: v_p = J_p θ̇).
    """
    pts, _ = _as_points(points_base, "points_base")
    li = _check_links(model, links, pts.shape[0])
    if frames is None:
        frames = forward_kinematics(model, q)
    return _linear_jacobians(model, frames, li, pts)


def points_positions_and_jacobians(
    model: RobotModel, q: Any, links: Any, p_local: Any, frames: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Positions (m, 3) and Jacobians (m, 3, n) of link-fixed points, in one pass.

    The per-cycle call of the controllers: one FK, then numpy over all points.
    links : (m,) ints 0..n; p_local : (m, 3) metres in the links' DH frames.
    """
    pts, _ = _as_points(p_local, "p_local")
    li = _check_links(model, links, pts.shape[0])
    if frames is None:
        frames = forward_kinematics(model, q)
    pos = _positions(frames, li, pts)
    return pos, _linear_jacobians(model, frames, li, pos)


def point_position(model: RobotModel, q: Any, link: int, p_local: Any) -> np.ndarray:
    """(3,) base-frame position of one point p_local (3,) on `link` (0..n)."""
    return points_positions(model, q, np.array([int(link)]), np.reshape(p_local, (1, 3)))[
        0
    ]


def point_jacobian(model: RobotModel, q: Any, link: int, p_local: Any) -> np.ndarray:
    """(3, n) linear-velocity Jacobian of one point p_local (3,) on `link` (0..n).

    Columns of joints beyond `link` are zero.
    """
    _, jac = points_positions_and_jacobians(
        model, q, np.array([int(link)]), np.reshape(p_local, (1, 3))
    )
    return jac[0]


def jacobian(model: RobotModel, q: Any, frames: np.ndarray | None = None) -> np.ndarray:
    """(6, n) geometric Jacobian of the tool: rows [v; ω] in the base frame.

    v is the velocity of the tool point (origin of the tool frame), eq. 3.5: v = J θ̇.
    """
    if frames is None:
        frames = forward_kinematics(model, q)
    return _jacobian(model, frames)


def _jacobian(
    model: RobotModel,
    frames: np.ndarray,
    axes: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> np.ndarray:
    """Unchecked `jacobian` from frames (axes: optional `_joint_axes(frames)`)."""
    tool = frames[-1, :3, :3] @ model.tool_transform[:3, 3] + frames[-1, :3, 3]
    jv = _linear_jacobians(model, frames, np.array([model.n_joints]), tool[None], axes)
    z = frames[:-1, :3, 2] if axes is None else axes[0]
    if model.has_prismatic:
        jw = np.where(model.prismatic[:, None], 0.0, z * model.sign[:, None]).T
    else:
        jw = (z * model.sign[:, None]).T
    return np.concatenate((jv[0], jw))


def point_twist_jacobian(
    model: RobotModel, q: Any, link: int, p_local: Any, frames: np.ndarray | None = None
) -> np.ndarray:
    """(6, n) Jacobian [v; ω] of the body `link` at the point p_local (3,) on it."""
    if frames is None:
        frames = forward_kinematics(model, q)
    link = int(link)
    pos = points_positions(
        model, q, np.array([link]), np.reshape(p_local, (1, 3)), frames
    )
    jv = points_jacobians_world(model, q, np.array([link]), pos, frames)[0]
    z = frames[:-1, :3, 2]
    active = (np.arange(model.n_joints) < link) & ~model.prismatic
    jw = (z * (model.sign * active)[:, None]).T
    return np.vstack((jv, jw))


def within_limits(model: RobotModel, q: Any, tol_rad: float = 0.0) -> np.ndarray:
    """bool (...,): whether q lies within the position limits widened by `tol_rad`."""
    q = check_q(model, q)
    return np.all(
        (q >= model.lower_rad - tol_rad) & (q <= model.upper_rad + tol_rad), axis=-1
    )
