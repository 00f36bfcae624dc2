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

from dataclasses import dataclass
from typing import Any

import numpy as np

from .dh import RobotModel, _linear_jacobians, check_q, forward_kinematics, jacobian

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


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    # np.cross costs ~10x more than this for one pair of 3-vectors
    return np.array(
        (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])
    )


def _axes(frames: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    # joint j (1-based) turns about z of frame j-1, through that frame's origin
    return frames[:-1, :3, 2], frames[:-1, :3, 3]


def _point(frames: np.ndarray, link: int, p: tuple[float, float, float]) -> np.ndarray:
    return frames[link, :3, :3] @ np.asarray(p, dtype=np.float64) + frames[link, :3, 3]


def _wrist(model: RobotModel, frames: np.ndarray, joints: tuple[int, ...]):
    z, _ = _axes(frames)
    a, b, c = (j - 1 for j in joints)
    za, zb, zc = z[a], z[b], z[c]
    measure = float(np.dot(_cross(za, zc), zb))
    grad = np.zeros(model.n_joints)
    # only joint b changes the angle between axes a and c: dz_c/dθ_b = z_b × z_c
    grad[b] = float(np.dot(_cross(za, _cross(zb, zc)), zb)) * model.sign[b]
    return measure, grad, b


def _elbow(model: RobotModel, frames: np.ndarray, joints: tuple[int, ...], points):
    z, _ = _axes(frames)
    j = joints[0] - 1
    axis = z[j]
    s, e, w = (_point(frames, link, p) for link, p in points)
    u = e - s
    v = w - e
    u = u - np.dot(u, axis) * axis
    v = v - np.dot(v, axis) * axis
    nu, nv = np.linalg.norm(u), np.linalg.norm(v)
    if nu == 0 or nv == 0:
        raise ValueError(f"{model.name} elbow measure: a projected arm segment is zero")
    sin_phi = float(np.dot(_cross(u, v), axis) / (nu * nv))
    cos_phi = float(np.dot(u, v) / (nu * nv))
    grad = np.zeros(model.n_joints)
    grad[j] = cos_phi * model.sign[j]  # joint j turns v about the axis by dθ_j
    return sin_phi, grad, j


def _shoulder(model: RobotModel, q, frames: np.ndarray, joints: tuple[int, ...], points):
    z, o = _axes(frames)
    j1, j2 = (j - 1 for j in joints)
    n = _cross(z[j1], z[j2])
    norm = np.linalg.norm(n)
    if norm < 1e-9:
        raise ValueError(f"{model.name} shoulder measure: axes of joints 1, 2 parallel")
    n /= norm
    link, p = points[0]
    w = _point(frames, link, p)
    measure = float(np.dot(n, w - o[j1]))
    jw = _linear_jacobians(model, frames, np.array([link]), w[None])[0]
    grad = n @ jw
    grad[: j1 + 1] = 0.0  # joint 1 turns n and w together: the measure is invariant
    return measure, grad, j2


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
    out = []
    for spec in model.singularities:
        if spec.kind == "wrist":
            measure, grad, joint = _wrist(model, frames, spec.joints)
        elif spec.kind == "elbow":
            measure, grad, joint = _elbow(model, frames, spec.joints, spec.points)
        elif spec.kind == "shoulder":
            measure, grad, joint = _shoulder(model, q, frames, spec.joints, spec.points)
        else:
            raise ValueError(f"{model.name}: unknown singularity kind {spec.kind!r}")
        gnorm = np.linalg.norm(grad)
        if gnorm > 1e-12:
            qdot = -np.sign(measure) * grad / gnorm if measure != 0 else grad / gnorm
        else:
            qdot = np.zeros(model.n_joints)
            qdot[joint] = 1.0
        v = jac @ qdot  # eq. 3.1
        vn = np.linalg.norm(v)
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
