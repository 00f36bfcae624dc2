"""Conditioning of the Jacobian and per-robot singularity measures (seed eq. 3.1-3.4).

Each robot lists its singularity families as `SingularitySpec` data (robots/jaco.py,
robots/ur5.py). `singularity_states(model, q)` evaluates them: a signed measure that
is zero on the singular set, its gradient in q, the unit joint motion that reaches
the singularity fastest (the seed's θ̇, eq. 3.4: for the UR5 wrist [0,0,0,0,∓1,0]) and
the 6-D normal `l = J θ̇ / ||J θ̇||` of eq. 3.1 (base frame, rows [v; ω]).

Measures (all dimensionless except the shoulder one, metres):
- "wrist", joints (a, b, c): `(z_a × z_c) · z_b`, the sine of the angle between the
  axes of joints a and c about the axis of joint b. UR5: ±sin q5 (zero at q5 ∈ {0, π},
  eq. 3.2); JACO: zero when the 60° bends cancel (q5 = 0). Depends on q_b only.
- "elbow", joint j, points (shoulder s, elbow e, wrist w): the sine of the angle from
  `e − s` to `w − e` about the axis of joint j (both projected on the plane normal to
  it). UR5: sin q3. Depends on q_j only.
- "shoulder", joints (1, 2), point w (the wrist centre): `n · (w − o_0)` with
  `n = z_1 × z_2 / ||z_1 × z_2||` (joint axes), the distance of w from the plane that
  holds the joint-1 axis and is parallel to the joint-2 axis. UR5:
  a2 c2 + a3 c23 + d5 s234 up to sign. Independent of q_1.
The UR5's `det J = a2 a3 · s3 · s5 · (a2 c2 + a3 c23 + d5 s234)` is the product of its
three measures (checked in tests), so each family is an exact rank loss there.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from .dh import RobotModel, SingularitySpec, check_q, forward_kinematics, jacobian

#: |Jθ̇| below this (m/s or rad/s per rad/s) leaves the normal of eq. 3.1 undefined;
#: it is then returned as zeros. Far below any real link-length × joint-rate product.
NORMAL_EPS = 1e-12


def _scaled(jac: np.ndarray, length_m: float | None) -> np.ndarray:
    """Rows [v / L; ω]: translation in units of a characteristic length L (metres)."""
    jac = np.asarray(jac, dtype=np.float64)
    if length_m is None:
        return jac
    if not length_m > 0:
        raise ValueError(f"length_m: must be > 0, got {length_m!r}")
    out = jac.copy()
    out[..., :3, :] /= length_m
    return out


def singular_values(jac: np.ndarray, length_m: float | None = None) -> np.ndarray:
    """Singular values (descending) of a (6, n) Jacobian, rows [v / L; ω] if L given."""
    return np.linalg.svd(_scaled(jac, length_m), compute_uv=False)


def manipulability(jac: np.ndarray, length_m: float | None = None) -> float:
    """Yoshikawa manipulability `sqrt(det(J Jᵀ))` = product of the singular values.

    jac : (6, n). length_m : optional characteristic length; the translational rows
    are divided by it so that m/s and rad/s are comparable (None: raw rows).
    """
    return float(np.prod(singular_values(jac, length_m)))


def condition_number(jac: np.ndarray, length_m: float | None = None) -> float:
    """σ_max / σ_min of the Jacobian (inf at a singularity), as MoveIt Servo uses it."""
    s = singular_values(jac, length_m)
    return float(s[0] / s[-1]) if s[-1] > 0 else float("inf")


@dataclass(frozen=True)
class SingularityState:
    """One singularity family evaluated at one configuration.

    name, kind : from the model's SingularitySpec.
    measure : float, signed, zero on the singular set (units in the module doc).
    gradient : (n,) d measure / dq.
    qdot_toward : (n,) unit joint motion that decreases |measure| fastest (the seed's
        θ̇, eq. 3.4); when the gradient vanishes (farthest from the singularity),
        the unit vector of the moving joint.
    normal : (6,) `J θ̇ / ||J θ̇||` (eq. 3.1), base frame, rows [v; ω]; zeros when
        ||J θ̇|| < NORMAL_EPS.
    """

    name: str
    kind: str
    measure: float
    gradient: np.ndarray
    qdot_toward: np.ndarray
    normal: np.ndarray


# The measures work on a handful of 3-vectors: plain Python floats (one .tolist() of
# the frames) cost a fraction of the numpy calls they replace (~1 µs each).
def _cross(a, b):
    return (
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    )


def _dot(a, b) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def _axis(fl, j: int):
    # joint j (0-based) turns about z of frame j, through that frame's origin
    f = fl[j]
    return (f[0][2], f[1][2], f[2][2])


def _origin(fl, j: int):
    f = fl[j]
    return (f[0][3], f[1][3], f[2][3])


def _point(fl, link: int, p: tuple[float, float, float]):
    r0, r1, r2 = fl[link][:3]
    return (
        r0[0] * p[0] + r0[1] * p[1] + r0[2] * p[2] + r0[3],
        r1[0] * p[0] + r1[1] * p[1] + r1[2] * p[2] + r1[3],
        r2[0] * p[0] + r2[1] * p[1] + r2[2] * p[2] + r2[3],
    )


def _wrist(model: RobotModel, fl, joints: tuple[int, ...], top: float):
    a, b, c = (j - 1 for j in joints)
    za, zb, zc = _axis(fl, a), _axis(fl, b), _axis(fl, c)
    measure = _dot(_cross(za, zc), zb)
    if not abs(measure) < top:
        return measure, None, b
    # only joint b changes the angle between axes a and c: dz_c/dθ_b = z_b × z_c
    return measure, {b: _dot(_cross(za, _cross(zb, zc)), zb) * model.sign[b]}, b


def _elbow(model: RobotModel, fl, joints: tuple[int, ...], points, top: float):
    j = joints[0] - 1
    axis = _axis(fl, j)
    s, e, w = (_point(fl, link, p) for link, p in points)
    u = _sub(e, s)
    v = _sub(w, e)
    du, dv = _dot(u, axis), _dot(v, axis)
    u = (u[0] - du * axis[0], u[1] - du * axis[1], u[2] - du * axis[2])
    v = (v[0] - dv * axis[0], v[1] - dv * axis[1], v[2] - dv * axis[2])
    nu, nv = math.sqrt(_dot(u, u)), math.sqrt(_dot(v, v))
    if nu == 0 or nv == 0:
        raise ValueError(f"{model.name} elbow measure: a projected arm segment is zero")
    sin_phi = _dot(_cross(u, v), axis) / (nu * nv)
    if not abs(sin_phi) < top:
        return sin_phi, None, j
    cos_phi = _dot(u, v) / (nu * nv)
    return sin_phi, {j: cos_phi * model.sign[j]}, j  # joint j turns v by dθ_j


def _shoulder(model: RobotModel, fl, joints: tuple[int, ...], points, top: float):
    j1, j2 = (j - 1 for j in joints)
    n = _cross(_axis(fl, j1), _axis(fl, j2))
    norm = math.sqrt(_dot(n, n))
    if norm < 1e-9:
        raise ValueError(f"{model.name} shoulder measure: axes of joints 1, 2 parallel")
    n = (n[0] / norm, n[1] / norm, n[2] / norm)
    link, p = points[0]
    w = _point(fl, link, p)
    measure = _dot(n, _sub(w, _origin(fl, j1)))
    if not abs(measure) < top:
        return measure, None, j2
    # d measure / dq_j = n · J_w[:, j] = sign_j n · (z_j × (w - o_j)) for the joints
    # that move w (j < link); joint 1 turns n and w together: the measure is
    # invariant, so joints up to j1 contribute nothing
    grad = {
        j: _dot(n, _cross(_axis(fl, j), _sub(w, _origin(fl, j)))) * model.sign[j]
        for j in range(j1 + 1, min(link, model.n_joints))
    }
    return measure, grad, j2


def _evaluate(model: RobotModel, fl, spec: SingularitySpec, top: float = math.inf):
    """(measure, {joint: d measure / dq} or None, moving joint) of one family; the
    gradient only when |measure| < top (the measure alone is the cheap part)."""
    if spec.kind == "wrist":
        return _wrist(model, fl, spec.joints, top)
    if spec.kind == "elbow":
        return _elbow(model, fl, spec.joints, spec.points, top)
    if spec.kind == "shoulder":
        return _shoulder(model, fl, spec.joints, spec.points, top)
    raise ValueError(f"{model.name}: unknown singularity kind {spec.kind!r}")


def _dense(n: int, grad: dict[int, float]) -> np.ndarray:
    out = np.zeros(n)
    for j, g in grad.items():
        out[j] = g
    return out


def singularity_gradients(
    model: RobotModel, frames: np.ndarray, ranges: Mapping[str, float]
) -> tuple[tuple[str, float, np.ndarray], ...]:
    """(name, measure, gradient (n,)) of the families with |measure| < ranges[name].

    The controllers' per-cycle call: frames (n+1, 4, 4) from `forward_kinematics`;
    families not in `ranges` are skipped, and a gradient is only formed for a family
    whose (cheap) measure is within its range. Same values as `singularity_states`.
    """
    fl = frames.tolist()
    out = []
    for spec in model.singularities:
        top = ranges.get(spec.name)
        if top is None:
            continue
        measure, grad, _ = _evaluate(model, fl, spec, top)
        if grad is not None:
            out.append((spec.name, measure, _dense(model.n_joints, grad)))
    return tuple(out)


def singularity_states(
    model: RobotModel,
    q: Any,
    frames: np.ndarray | None = None,
    jac: np.ndarray | None = None,
) -> tuple[SingularityState, ...]:
    """Evaluate every SingularitySpec of `model` at joint values q (n,).

    frames, jac : optional `forward_kinematics(model, q)` and `jacobian(model, q)` to
    reuse. Returns one SingularityState per spec, in the model's order.
    """
    q = check_q(model, q)
    if frames is None:
        frames = forward_kinematics(model, q)
    if jac is None:
        jac = jacobian(model, q, frames)
    fl = frames.tolist()
    n = model.n_joints
    out = []
    for spec in model.singularities:
        measure, gdict, joint = _evaluate(model, fl, spec)
        grad = _dense(n, gdict)
        gnorm = math.sqrt(sum(g * g for g in gdict.values()))
        if gnorm > 1e-12:
            qdot = -np.sign(measure) * grad / gnorm if measure != 0 else grad / gnorm
        else:
            qdot = np.zeros(n)
            qdot[joint] = 1.0
        v = jac @ qdot  # eq. 3.1
        vn = math.sqrt(float(v @ v))
        normal = v / vn if vn >= NORMAL_EPS else np.zeros(6)
        out.append(
            SingularityState(
                name=spec.name,
                kind=spec.kind,
                measure=measure,
                gradient=grad,
                qdot_toward=qdot,
                normal=normal,
            )
        )
    return tuple(out)


def singularity_measures(model: RobotModel, q: Any) -> dict[str, float]:
    """name → signed measure, for quick checks and logging."""
    return {s.name: s.measure for s in singularity_states(model, q)}
