"""Avoidance strategies of a robot pair: z (eq. 25-34), phi and r (our design).

Part of the `kinect2hull.vhr` package (Borgolte's Virtual Hindrance Robot); see its
docstring for the source, frames and units.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .distances import wrap_angle
from .geometry import _vhr_fast
from .robot import CylindricalRobot
from .safety import VhrParams, _safety, danger_time
from .tolerances import T_GROW_TOL_S, TINY_M, Z_BAND_M, Z_SPEED_TOL_MPS

# --------------------------------------------------------------------------------------
# §4 Collision avoidance: one robot pair
# --------------------------------------------------------------------------------------

#: Rules of eq. 32 (z) in the order they are tested.
Z_RULES = ("max", "keep", "normal", "program")


@dataclass(frozen=True)
class PairState:
    """What the pair controller remembers from t_{n-1} (the seed's "strategy used at
    the previous time")."""

    t_phi_s: float = math.inf
    """T_phi(t_{n-1}), seconds."""
    t_r_s: float = math.inf
    """T_r(t_{n-1}), seconds."""
    rule: str = "program"
    """Rule of eq. 32 chosen at t_{n-1}."""
    held_axis: int = 0
    """Plane axis held by the phi/r strategy at t_{n-1}: 0 none, 1 phi, 2 r."""


@dataclass(frozen=True)
class PairInputs:
    """Measured states of robots j and k and robot j's programmed desired values."""

    q_j: tuple[float, float, float]
    """Robot j (phi_rad, z_m, r_m)."""
    qd_j: tuple[float, float, float]
    """Robot j velocities (rad/s, m/s, m/s)."""
    q_k: tuple[float, float, float]
    """Robot k (phi_rad, z_m, r_m)."""
    qd_k: tuple[float, float, float]
    """Robot k velocities."""
    w_j: tuple[float, float, float]
    """Robot j's desired vector w_j(t_n) from the path interpolation."""


@dataclass(frozen=True)
class PairOutputs:
    """Result of one avoidance cycle of robot j against robot k."""

    w_kj: tuple[float, float, float]
    """Modified desired vector (eq. 34), limits applied (eq. 33)."""
    modified: tuple[bool, bool, bool]
    """Which axes of w_j were overwritten."""
    rule: str
    """Rule of eq. 32 chosen for z (one of Z_RULES)."""
    plane_hold: bool
    """The phi/r strategy overrode the program (our design)."""
    state_vhr: tuple[float, float, float, float, float, float]
    """Eq. 14: (phi, z, r, phi_dot, z_dot, r_dot) of the VHR (robot j's frame)."""
    danger: tuple[float, float, float]
    """Eq. 18: T = (T_phi, T_z, T_r), seconds."""
    safety: tuple[float, float, float]
    """(delta_phi rad, delta_z m, delta_r m) of eq. 19-24."""
    delta: tuple[float, float, float]
    """(dphi rad, dz m, dr m): VHR minus robot j (facing half)."""
    d_xy_m: float
    """Exact (x, y) distance between the wire models."""
    case: str
    """Geometric case of the VHR (one of CASES)."""
    t_secure_s: float
    """Eq. 28: time robot j's z needs to reach the maximal safety distance."""


def clamp_limits(value: float, lo: float, hi: float) -> float:
    """Eq. 33: restrict a desired value to the axis limits."""
    return hi if value > hi else (lo if value < lo else value)


def secure_time(sep: float, sep_rate: float, target: float, acc: float) -> float:
    """Eq. 28 (reconstructed): time for the z separation to reach target and stay.

    Robot j accelerates away from the VHR at its nominal acceleration while the
    separation changes at sep_rate now: sep + sep_rate t + acc t^2 / 2 = target, the
    later root. Zero when the separation is and stays secure (sep >= target and, if
    shrinking, its minimum sep - sep_rate^2 / (2 acc) too). The OCR keeps only
    "2 z_nom" and the prose "the time needed for the second axis of robot j to get into
    a safe distance from the second axis of the VHR"; counting the approach that must
    first be braked is our reading - without it a fast approach from just outside the
    safety distance is seen too late.
    """
    short = target - sep
    if sep_rate < 0.0:
        short_min = short + sep_rate * sep_rate / (2.0 * acc)
        if short_min <= 0.0:
            return 0.0
    elif short <= 0.0:
        return 0.0
    return (-sep_rate + math.sqrt(sep_rate * sep_rate + 2.0 * acc * short)) / acc


def z_strategy(
    robot_j: CylindricalRobot,
    params: VhrParams,
    prev: PairState,
    z_j: float,
    zd_j: float,
    z_vhr: float,
    zd_vhr: float,
    t_phi: float,
    t_r: float,
    delta_z: float,
    z_prog: float,
    tie_sign: int = 1,
) -> tuple[float, str, float, int]:
    """Eq. 25-32: the z desired value of robot j against one VHR.

    Returns (z desired before the clamp, rule, t_kj, zeta). ``tie_sign`` is the zeta
    used when robot j and the VHR are exactly level (callers pass opposite signs for
    the two robots of a pair so they part in opposite directions).
    """
    dt = params.dt_s
    a_nom = robot_j.a_nominal[1]
    d_max = params.delta_0 * robot_j.safety_max[1]  # delta^0 delta_z^max
    dz = z_vhr - z_j
    dzd = zd_vhr - zd_j
    # eq. 25 (reconstructed): T'_kj is the T of phi or r "which indicates the higher
    # danger of collision" - with T >= 0 the smaller one.
    t_p = t_phi if t_phi <= t_r else t_r
    # eq. 26: zeta < 0 if robot j's arm is above the VHR's, > 0 otherwise.
    zeta = (1 if dz > 0.0 else -1) if dz != 0.0 else tie_sign
    # eq. 27: eta = +1 if departing (sign of dz_dot equals zeta), -1 if approaching;
    # 0 for a constant distance (the seed tests "dz_dot = 0" separately in eq. 32).
    if abs(dzd) <= Z_SPEED_TOL_MPS:
        eta = 0
    else:
        eta = 1 if (dzd > 0.0) == (zeta > 0) else -1
    sep = abs(dz)
    # eq. 28 (reconstructed): time to reach the maximal safety distance.
    t_kj = secure_time(sep, zeta * dzd, d_max, a_nom)
    # eq. 29 (reconstructed from the prose on its four terms): VHR position when the
    # faster plane axis coincides; minus the distance robot j drives until it matches
    # the VHR's velocity at nominal acceleration (only when approaching); minus the way
    # driven towards the VHR during one cycle; minus the safety distance.
    brake = dzd * dzd / (2.0 * a_nom) if eta < 0 else 0.0
    drift = zeta * zd_j * dt
    z_normal = (
        z_vhr + zd_vhr * t_p - zeta * (brake + (drift if drift > 0.0 else 0.0) + delta_z)
    )
    z_keep = z_vhr + zd_vhr * dt - zeta * delta_z  # eq. 30
    z_max = z_vhr - zeta * d_max  # eq. 31
    # eq. 32 (reconstructed from the prose; the OCR keeps only fragments of the cases).
    growing = t_phi < prev.t_phi_s - T_GROW_TOL_S or t_r < prev.t_r_s - T_GROW_TOL_S
    k = params.last_chance_factor
    last_chance = t_phi <= k * t_kj and t_r <= k * t_kj
    # "criteria are the actual danger and the strategy used at t_{n-1}": once on the
    # max value, stay there while the plane danger lasts and z is not yet secure.
    staying = prev.rule == "max" and last_chance and sep < d_max - Z_BAND_M
    # "this position is better than the current one": judged at the point where robot
    # j would come to rest braking at nominal acceleration (design: with the current
    # position alone, an axis approaching fast from just outside is caught too late).
    z_stop = z_j + zd_j * abs(zd_j) / (2.0 * a_nom)
    if (growing or staying) and last_chance and zeta * (z_stop - z_max) > 0.0:
        # Design: the max value never relaxes the normal value when that one keeps
        # more distance (it accounts for the VHR's own motion, eq. 31 does not).
        rule, z_new = "max", (z_max if zeta * z_max <= zeta * z_normal else z_normal)
    elif delta_z > 0.0 and sep < delta_z + Z_BAND_M and eta >= 0:
        # constant (eta = 0) but within the secure distance, or growing but not secure
        rule, z_new = "keep", z_keep
    elif (
        eta < 0
        and delta_z > 0.0
        and sep - brake < delta_z + Z_BAND_M
        and zeta * (z_j - z_normal) > -Z_BAND_M
    ):
        # shrinking, not secure (judged where the approach would be braked) and robot
        # j already closer to the VHR than the normal value
        rule, z_new = "normal", z_normal
    else:
        rule, z_new = "program", z_prog
    # Design: overwrite the program only when it is worse (nearer the VHR) than the
    # avoidance value, or when robot j moves towards the VHR and would come to rest
    # beyond it ("the original path is altered ... only if ... necessary").
    approaching = zeta * zd_j > 0.0
    if (
        rule != "program"
        and zeta * (z_prog - z_new) <= 0.0
        and (not approaching or zeta * (z_stop - z_new) <= 0.0)
    ):
        rule, z_new = "program", z_prog
    return z_new, rule, t_kj, zeta


def plane_zones(
    robot_j: CylindricalRobot, rho: float, params: VhrParams
) -> tuple[float, float]:
    """Maximal plane safety distances (delta^0 delta_phi^max as an angle at rho, and
    delta^0 delta_r^max in metres) that the phi/r strategy keeps."""
    sp = math.asin(min(1.0, robot_j.safety_max[0] / max(rho, TINY_M)))
    return params.delta_0 * sp, params.delta_0 * robot_j.safety_max[2]


def plane_strategy(
    robot_j: CylindricalRobot,
    vhr_now: tuple[float, float, int, float, float],
    phid_vhr: float,
    rd_vhr: float,
    q_j: tuple[float, float, float],
    qd_j: tuple[float, float, float],
    w_j: tuple[float, float, float],
    z_critical: bool,
    params: VhrParams,
    prev_axis: int = 0,
) -> tuple[float, float, int]:
    """phi and r strategies (our design; the seed defers them to Borgolte 1991a).

    In the spirit of eq. 30-31 and of the seed's remark that "an examination has to be
    done for the other axes ... if z is critical": when the z axis cannot secure the
    pair in time (``z_critical``, see :func:`pair_step`), robot j keeps the maximal
    plane safety distance from the VHR (:func:`plane_zones`) with one of

    * phi* = phi_vhr + phi_vhr_dot t_h - zeta_phi delta^0 delta_phi^max (stay on the
      side of the VHR it is on now),
    * r*   = r_vhr + r_vhr_dot t_h - delta^0 delta_r^max (the facing half of arm j
      stays short of the VHR point),

    with t_h the time the held axis needs to stop at nominal deceleration (>= dt).

    A plane collision needs both dphi and dr small, so nothing is overwritten when the
    program and the point where the axis would come to rest at nominal deceleration
    keep either distance; otherwise the axis that is now outside its zone with the
    larger relative margin is held (r is retracted when both are inside), and stays
    held while z is critical (``prev_axis``: switching axes mid-brake wastes the
    braking already done). The follower brakes to the held value. The seed's other
    trigger ("the VHR very close to the column of robot k") concerns columns, which
    the wire model does not contain. Returns (phi desired, r desired, held axis: 0
    none, 1 phi, 2 r).
    """
    if not z_critical:
        return w_j[0], w_j[2], 0
    dt = params.dt_s
    phi_vhr, r_vhr, half, dphi, dr = vhr_now
    phi_j, r_j = q_j[0], q_j[2]
    lj = robot_j.arm_length_m
    zone_p, zone_r = plane_zones(robot_j, r_vhr, params)
    a_p, a_r = robot_j.a_nominal[0], robot_j.a_nominal[2]
    phi_stop = phi_j + qd_j[0] * abs(qd_j[0]) / (2.0 * a_p)
    r_stop = r_j + qd_j[2] * abs(qd_j[2]) / (2.0 * a_r)
    shift = 0.0 if half > 0 else math.pi
    dphi_prog = wrap_angle(phi_vhr - (w_j[0] + shift))
    dphi_stop = wrap_angle(phi_vhr - (phi_stop + shift))
    zeta_p = (
        (1.0 if dphi > 0.0 else -1.0)
        if dphi != 0.0
        else (1.0 if dphi_prog >= 0.0 else -1.0)
    )
    keeps_phi = zeta_p * dphi_prog >= zone_p and zeta_p * dphi_stop >= zone_p
    r_p_prog = w_j[2] if half > 0 else lj - w_j[2]
    r_p_stop = r_stop if half > 0 else lj - r_stop
    keeps_r = r_vhr - r_p_prog >= zone_r and r_vhr - r_p_stop >= zone_r
    if keeps_phi or keeps_r:
        return w_j[0], w_j[2], 0
    if prev_axis in (1, 2):
        axis = prev_axis
    else:
        margin_p = (abs(dphi) - zone_p) / max(zone_p, 1e-9)
        margin_r = (dr - zone_r) / max(zone_r, 1e-9)
        axis = 1 if margin_p >= 0.0 and margin_p >= margin_r else 2
    # The VHR is predicted over the time robot j needs to stop the held axis (at
    # least one cycle), like eq. 29's first term: a VHR moving towards robot j would
    # otherwise push the held value back faster than the axis can brake.
    if axis == 1:
        t_h = max(dt, abs(qd_j[0]) / a_p)
        target = phi_vhr + phid_vhr * t_h - zeta_p * zone_p  # phi*
        return phi_j + wrap_angle(target - (phi_j + shift)), w_j[2], 1
    t_h = max(dt, abs(qd_j[2]) / a_r)
    r_p = r_vhr + rd_vhr * t_h - zone_r  # r*
    return w_j[0], (r_p if half > 0 else lj - r_p), 2


def _brake_deadline(gap: float, closing: float, acc: float) -> float:
    """Time left before an axis closing a gap at `closing` must start braking at
    `acc` to stop short of it; 0 when inside or already too late, inf if not closing."""
    if gap <= 0.0:
        return 0.0
    if closing <= 0.0:
        return math.inf
    return max(0.0, gap - closing * closing / (2.0 * acc)) / closing


def pair_step(
    params: VhrParams,
    robot_j: CylindricalRobot,
    robot_k: CylindricalRobot,
    state: PairState,
    inputs: PairInputs,
    tie_sign: int = 1,
) -> tuple[PairOutputs, PairState]:
    """One avoidance cycle of robot j against robot k (VHR + T + strategy).

    ``step(params, state, inputs) -> (outputs, state)`` with the two robot models as
    extra parameters. The VHR's velocities (eq. 14) are the change of the VHR over one
    cycle when both robots keep their velocities (the geometry is evaluated again at
    q + qd dt with the same facing half); the seed does not say how it obtains them.
    """
    dt = params.dt_s
    qj, qdj, qk, qdk = inputs.q_j, inputs.qd_j, inputs.q_k, inputs.qd_k
    g = _vhr_fast(robot_j, qj, robot_k, qk)
    qj1 = (qj[0] + qdj[0] * dt, qj[1] + qdj[1] * dt, qj[2] + qdj[2] * dt)
    qk1 = (qk[0] + qdk[0] * dt, qk[1] + qdk[1] * dt, qk[2] + qdk[2] * dt)
    g1 = _vhr_fast(robot_j, qj1, robot_k, qk1, half_j=g[7])
    d_xy, case = g[0], g[1]
    phi_vhr, z_vhr, r_vhr, half = g[4], g[5], g[6], g[7]
    dphi, dz, dr = g[8], g[9], g[10]
    phid_vhr = wrap_angle(g1[4] - phi_vhr) / dt
    zd_vhr = qdk[1]
    rd_vhr = (g1[6] - r_vhr) / dt
    dphi_rate = wrap_angle(g1[8] - dphi) / dt
    dr_rate = (g1[10] - dr) / dt
    vmax = robot_j.v_max
    # eq. 15-18: danger-of-collision vector T
    t_phi = danger_time(dphi, dphi_rate, vmax[0])
    t_z = danger_time(dz, zd_vhr - qdj[1], vmax[1])
    t_r = 0.0 if dr <= 0.0 else danger_time(dr, dr_rate, vmax[2])  # past the VHR: met
    s_phi, s_z, s_r, s_pmax = _safety(robot_j, dphi, dz, dr, r_vhr, d_xy, params)
    z_new, rule, t_kj, _zeta = z_strategy(
        robot_j, params, state, qj[1], qdj[1], z_vhr, zd_vhr, t_phi, t_r, s_z,
        inputs.w_j[1], tie_sign,
    )  # fmt: skip
    lim = robot_j.limits
    z_cl = clamp_limits(z_new, *lim[1])  # eq. 33
    w = inputs.w_j
    phi_new, r_new, held, axis = w[0], w[2], False, 0
    if params.plane_avoidance:
        # z is critical (design): the separation, once a z approach is braked, is
        # short of delta^0 delta_z^max and the plane enters its maximal safety zone
        # before z can get there (t_kj) plus the time to brake the plane axes - or the
        # z value was cut by a limit (eq. 33).
        dzd = zd_vhr - qdj[1]
        a_z = robot_j.a_nominal[1]
        sep = abs(dz)
        closing = -dzd if dz > 0.0 else dzd
        sep_stop = sep - closing * closing / (2.0 * a_z) if closing > 0.0 else sep
        zone_p, zone_r = params.delta_0 * s_pmax, params.delta_0 * robot_j.safety_max[2]
        sgn = 1.0 if dphi >= 0.0 else -1.0
        an = robot_j.a_nominal
        # the plane must act when the later of its two axes must start braking
        tau = max(
            _brake_deadline(abs(dphi) - zone_p, -sgn * dphi_rate, an[0]),
            _brake_deadline(dr - zone_r, -dr_rate, an[2]),
        )
        d_max = params.delta_0 * robot_j.safety_max[1]
        z_critical = sep_stop < d_max - Z_BAND_M and (
            tau <= t_kj + dt or (z_cl != z_new and rule != "program")
        )
        phi_new, r_new, axis = plane_strategy(
            robot_j, (phi_vhr, r_vhr, half, dphi, dr), phid_vhr, rd_vhr, qj, qdj, w,
            z_critical, params, state.held_axis,
        )  # fmt: skip
        held = axis != 0
        phi_new = clamp_limits(phi_new, *lim[0])
        r_new = clamp_limits(r_new, *lim[2])
    w_kj = (phi_new, z_cl, r_new)  # eq. 34
    out = PairOutputs(
        w_kj=w_kj,
        modified=(phi_new != w[0], z_cl != w[1], r_new != w[2]),
        rule=rule,
        plane_hold=held,
        state_vhr=(phi_vhr, z_vhr, r_vhr, phid_vhr, zd_vhr, rd_vhr),
        danger=(t_phi, t_z, t_r),
        safety=(s_phi, s_z, s_r),
        delta=(dphi, dz, dr),
        d_xy_m=d_xy,
        case=case,
        t_secure_s=t_kj,
    )
    return out, PairState(t_phi_s=t_phi, t_r_s=t_r, rule=rule, held_axis=axis)
