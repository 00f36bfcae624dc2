"""The characteristic triangle and the VHR geometry of a robot pair (eq. 1-14).

Part of the `kinect2hull.vhr` package (Borgolte's Virtual Hindrance Robot); see its
docstring for the source, frames and units.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..errors import ConfigError
from .distances import _point_segment_2d, cos_side, lambda_angle, wrap_angle
from .robot import CylindricalRobot
from .tolerances import PARALLEL_TOL, TINY_M

# --------------------------------------------------------------------------------------
# §2 The Virtual Hindrance Robot
# --------------------------------------------------------------------------------------

#: Labels of the feature that realises the shortest distance between the third axes.
CASES = (
    "crossing",  # the third axes intersect (both r* < 0): VHR aims at the crossing point
    "end-end",  # d_kj, eq. 7: end of arm j to end of arm k
    "end-back",  # e_kj / e_jk: end of one arm to the backpoint of the other
    "back-back",  # both backpoints (not in fig. 2; general case)
    "perp-on-k",  # l_jk: perpendicular from an endpoint of arm j dropped on arm k
    "perp-on-j",  # l_kj, eq. 8: perpendicular from an endpoint of arm k dropped on arm j
    "parallel",  # third axes parallel: VHR rotation along a_kj (seed §2.3)
    "endpoints",  # hot path (pair_step): an endpoint pair, end/back not told apart
)


@dataclass(frozen=True)
class VhrGeometry:
    """The characteristic triangle and the VHR of robot k with respect to robot j.

    Angles in radians, lengths in metres; angles phi_* are relative to the baseline
    a_kj (eq. 1), phi_vhr_rad and psi_kj_rad are in robot j's local frame.
    """

    a_kj_m: float
    """Baseline length between the column axes."""
    psi_kj_rad: float
    """Direction of a_kj (from j towards k) in robot j's local frame."""
    phi_kj_rad: float
    """Eq. 1: arm j relative to a_kj, N(phi_j - psi_kj)."""
    phi_jk_rad: float
    """Eq. 1 with indices reversed: arm k relative to a_jk."""
    triangle: bool
    """The characteristic triangle exists (no parallel axes, none aligned with a_kj)."""
    parallel: bool
    """The third axes are parallel."""
    aligned_j: bool
    """The third axis of robot j lies on the baseline."""
    aligned_k: bool
    """The third axis of robot k lies on the baseline."""
    phi_p_kj_rad: float
    """Eq. 2: angle between a_kj and the part of arm j in the triangle (nan if none)."""
    phi_p_jk_rad: float
    """Eq. 2, indices reversed."""
    alpha_kj_rad: float
    """Eq. 5: the triangle's angle opposite a_kj (nan if no triangle)."""
    r_lat_kj_m: float
    """Eq. 4: lateral length of the triangle on robot j's side (nan if no triangle)."""
    r_lat_jk_m: float
    """Eq. 4, indices reversed."""
    r_p_kj_m: float
    """Eq. 3: translational coefficient of arm j inside the triangle (r or r^t - r)."""
    r_p_jk_m: float
    """Eq. 3, indices reversed."""
    r_star_kj_m: float
    """Eq. 6: r_lat_kj - r_p_kj; negative when arm j reaches past the apex."""
    r_star_jk_m: float
    """Eq. 6, indices reversed."""
    crossing: bool
    """The third axes cross in the (x, y) projection."""
    d_xy_m: float
    """Exact shortest distance between the third axes projected on the (x, y) plane."""
    case: str
    """Which feature realises d_xy_m, one of CASES."""
    point_k_xy_m: tuple[float, float]
    """The point on arm k nearest to arm j (world x, y): the VHR's target."""
    phi_vhr_rad: float
    """Eq. 9-10: VHR rotation, robot j local frame."""
    z_vhr_m: float
    """Eq. 12: VHR height = robot k's arm height, in robot j's z coordinate."""
    r_vhr_m: float
    """Eq. 13 (our reading): distance from robot j's column to the VHR point (x, y)."""
    r_min_m: float
    """Minimal distance from robot j's column to arm k (x, y), the OCR's wording."""
    half_j: int
    """+1 if the TCP half of arm j faces the VHR point, -1 if the backpoint half does."""
    dphi_rad: float
    """phi_vhr - phi'_j (phi'_j the facing half's direction), wrapped."""
    dz_m: float
    """z_vhr - z_j."""
    dr_m: float
    """r_vhr - r'_j (r'_j the facing half's length)."""


def _vhr_core(rj: CylindricalRobot, qj, rk: CylindricalRobot, qk, half_j: int = 0):
    """Hot path of :func:`vhr_geometry`: returns a plain tuple (see VhrGeometry order)."""
    phij, zj, rrj = qj
    phik, zk, rrk = qk
    ojx, ojy = rj.base_xy_m
    okx, oky = rk.base_xy_m
    angj = rj.base_yaw_rad + phij
    angk = rk.base_yaw_rad + phik
    ujx, ujy = math.cos(angj), math.sin(angj)
    ukx, uky = math.cos(angk), math.sin(angk)
    bx, by = okx - ojx, oky - ojy
    a = math.sqrt(bx * bx + by * by)
    if a <= TINY_M:
        raise ConfigError(f"{rj.name}, {rk.name}: columns coincide (baseline a_kj = 0)")
    bx, by = bx / a, by / a
    base_ang = math.atan2(by, bx)
    psi_kj = wrap_angle(base_ang - rj.base_yaw_rad)
    psi_jk = wrap_angle(base_ang + math.pi - rk.base_yaw_rad)
    phi_kj = wrap_angle(phij - psi_kj)  # eq. 1
    phi_jk = wrap_angle(phik - psi_jk)  # eq. 1, indices reversed
    lj, lk = rj.arm_length_m, rk.arm_length_m

    # -- characteristic triangle (eq. 2-6) ------------------------------------------
    side_j = bx * ujy - by * ujx  # sin of arm j's angle to the baseline
    side_k = bx * uky - by * ukx
    cross_jk = ujx * uky - ujy * ukx
    parallel = abs(cross_jk) < PARALLEL_TOL
    aligned_j = abs(side_j) < PARALLEL_TOL
    aligned_k = abs(side_k) < PARALLEL_TOL
    triangle = not (parallel or aligned_j or aligned_k)
    nan = math.nan
    phi_p_kj = phi_p_jk = alpha = r_lat_kj = r_lat_jk = nan
    # Eq. 3 without a triangle: the TCP half (the seed's fig. 2 convention).
    s_j = s_k = 1
    if triangle:
        th_j = abs(phi_kj)  # angle at O_j between a_kj and +u_j
        th_k = abs(phi_jk)  # angle at O_k between a_jk and +u_k
        # The apex lies on one side of the baseline; exactly one choice of arm halves
        # (s_j, s_k) pointing there has interior angles summing to < pi.
        if side_j * side_k > 0.0:
            s_j = s_k = 1 if th_j + th_k < math.pi else -1
        else:
            if (math.pi - th_j) + th_k < math.pi:
                s_j, s_k = -1, 1
            else:
                s_j, s_k = 1, -1
        # eq. 2: phi'_kj = phi_kj, or N[phi_kj - pi] for the backpoint half.
        phi_p_kj = phi_kj if s_j > 0 else wrap_angle(phi_kj - math.pi)
        phi_p_jk = phi_jk if s_k > 0 else wrap_angle(phi_jk - math.pi)
        alpha = math.pi - abs(phi_p_jk) - abs(phi_p_kj)  # eq. 5
        sa = math.sin(alpha)
        r_lat_kj = a * abs(math.sin(phi_p_jk)) / sa  # eq. 4 (law of sines)
        r_lat_jk = a * abs(math.sin(phi_p_kj)) / sa
    r_p_kj = rrj if s_j > 0 else lj - rrj  # eq. 3 ("r_j if phi' = phi, r^t - r_j else")
    r_p_jk = rrk if s_k > 0 else lk - rrk
    r_star_kj = r_lat_kj - r_p_kj  # eq. 6 (nan without triangle)
    r_star_jk = r_lat_jk - r_p_jk

    # -- shortest distance between the third axes (eq. 7-10, general case) ----------
    # Arm endpoints: backpoint at r - r^t, TCP at r (xy, world).
    j0x, j0y = ojx + (rrj - lj) * ujx, ojy + (rrj - lj) * ujy
    j1x, j1y = ojx + rrj * ujx, ojy + rrj * ujy
    k0x, k0y = okx + (rrk - lk) * ukx, oky + (rrk - lk) * uky
    k1x, k1y = okx + rrk * ukx, oky + rrk * uky
    # Crossing: the seed's test (both r* < 0) when the triangle exists; the general
    # orientation test otherwise (collinear overlapping arms count as crossing).
    crossing = False
    px = py = 0.0
    if triangle:
        if r_star_kj <= 0.0 and r_star_jk <= 0.0:
            crossing = True
            px = ojx + s_j * r_lat_kj * ujx  # the apex of the triangle
            py = ojy + s_j * r_lat_kj * ujy
    elif parallel:
        # Parallel third axes: crossing only if collinear and overlapping.
        off = (okx - ojx) * ujy - (oky - ojy) * ujx
        if abs(off) < PARALLEL_TOL * max(1.0, a):
            t0 = (k0x - ojx) * ujx + (k0y - ojy) * ujy
            t1 = (k1x - ojx) * ujx + (k1y - ojy) * ujy
            lo, hi = min(t0, t1), max(t0, t1)
            if lo <= rrj and hi >= rrj - lj:
                crossing = True
                tm = 0.5 * (max(lo, rrj - lj) + min(hi, rrj))
                px, py = ojx + tm * ujx, ojy + tm * ujy
    else:
        # One arm on the baseline: lines still meet at a single point.
        den = cross_jk
        wx, wy = okx - ojx, oky - ojy
        tj = (wx * uky - wy * ukx) / den  # along u_j from O_j
        tk = (wx * ujy - wy * ujx) / den  # along u_k from O_k
        if rrj - lj <= tj <= rrj and rrk - lk <= tk <= rrk:
            crossing = True
            px, py = ojx + tj * ujx, ojy + tj * ujy
    if crossing:
        d_xy, case = 0.0, "crossing"
    else:
        # "end" is the endpoint inside the triangle (TCP if s = +1), "back" the other.
        ends_j = (
            ((j1x, j1y, "end"), (j0x, j0y, "back"))
            if s_j > 0
            else (
                (j0x, j0y, "end"),
                (j1x, j1y, "back"),
            )
        )
        ends_k = (
            ((k1x, k1y, "end"), (k0x, k0y, "back"))
            if s_k > 0
            else (
                (k0x, k0y, "end"),
                (k1x, k1y, "back"),
            )
        )
        d_xy = math.inf
        case = "end-end"
        for ex, ey, en in ends_j:  # endpoints of arm j against arm k: l_jk or d / e
            dist, t = _point_segment_2d(ex, ey, k0x, k0y, k1x, k1y)
            if dist < d_xy:
                d_xy = dist
                px, py = k0x + t * (k1x - k0x), k0y + t * (k1y - k0y)
                if 0.0 < t < 1.0:
                    case = "perp-on-k"
                else:
                    kn = "end" if (t >= 1.0) == (s_k > 0) else "back"
                    case = _pair_case(en, kn)
        for ex, ey, en in ends_k:  # endpoints of arm k against arm j: l_kj or d / e
            dist, t = _point_segment_2d(ex, ey, j0x, j0y, j1x, j1y)
            if dist < d_xy:
                d_xy = dist
                px, py = ex, ey
                if 0.0 < t < 1.0:
                    case = "perp-on-j"
                else:
                    jn = "end" if (t >= 1.0) == (s_j > 0) else "back"
                    case = _pair_case(jn, en)
    # -- VHR rotation (§2.3) -------------------------------------------------------
    vx, vy = px - ojx, py - ojy
    rho = math.sqrt(vx * vx + vy * vy)
    if parallel and not crossing:
        # Seed §2.3: "If the third axes are parallel, a_kj is chosen for the rotation."
        phi_vhr = psi_kj
        case = "parallel"
    elif rho <= TINY_M:
        phi_vhr = psi_kj  # the VHR point sits on robot j's column: use the baseline
    else:
        phi_vhr = wrap_angle(math.atan2(vy, vx) - rj.base_yaw_rad)
    # -- VHR z (eq. 12) and r (eq. 13) -----------------------------------------------
    z_vhr = zk + rk.base_z_m - rj.base_z_m
    # Eq. 13: the VHR's TCP is the point of arm k nearest arm j, so r_vhr = rho. The
    # OCR'd prose says "the minimal distance between the third axis of robot k and the
    # origin of robot j" (kept as r_min): the two agree in the fig. 2 configuration
    # when the perpendicular from O_j is the nearest feature; with r_min the VHR
    # flagged arms more than 1 m apart as dangerous (dphi ~ 0, dr <= 0) and held robots
    # off their goals, so we use rho. Reconstructed reading.
    r_min = _point_segment_2d(ojx, ojy, k0x, k0y, k1x, k1y)[0]
    r_vhr = rho
    # -- which half of arm j faces the VHR (the seed's phi'_kj / r'_kj) --------------
    if half_j == 0:
        half_j = 1 if math.cos(phi_vhr - phij) >= 0.0 else -1
    if half_j > 0:
        dphi = wrap_angle(phi_vhr - phij)
        dr = r_vhr - rrj
    else:
        dphi = wrap_angle(phi_vhr - phij - math.pi)
        dr = r_vhr - (lj - rrj)
    return (
        a, psi_kj, phi_kj, phi_jk, triangle, parallel, aligned_j, aligned_k,
        phi_p_kj, phi_p_jk, alpha, r_lat_kj, r_lat_jk, r_p_kj, r_p_jk,
        r_star_kj, r_star_jk, crossing, d_xy, case, (px, py), phi_vhr, z_vhr, r_vhr,
        r_min, half_j, dphi, z_vhr - zj, dr,
    )  # fmt: skip


def _vhr_fast(rj: CylindricalRobot, qj, rk: CylindricalRobot, qk, half_j: int = 0):
    """The per-cycle VHR: same result as :func:`_vhr_core` without the triangle's
    diagnostic quantities (eq. 2-6), in about a third of the operations.

    Returns (d_xy, case, px, py, phi_vhr, z_vhr, r_vhr, half_j, dphi, dz, dr). The
    crossing test is the parametric segment intersection (equivalent to both r* <= 0);
    the shortest distance the same four endpoint-to-arm distances (eq. 7-10, general
    case); tests check both paths agree.
    """
    phij, zj, rrj = qj
    phik, zk, rrk = qk
    ojx, ojy = rj.base_xy_m
    okx, oky = rk.base_xy_m
    angj = rj.base_yaw_rad + phij
    angk = rk.base_yaw_rad + phik
    ujx, ujy = math.cos(angj), math.sin(angj)
    ukx, uky = math.cos(angk), math.sin(angk)
    lj, lk = rj.arm_length_m, rk.arm_length_m
    bj, bk = rrj - lj, rrk - lk
    j0x, j0y = ojx + bj * ujx, ojy + bj * ujy  # backpoints
    k0x, k0y = okx + bk * ukx, oky + bk * uky
    cross = ujx * uky - ujy * ukx
    parallel = -PARALLEL_TOL < cross < PARALLEL_TOL
    wx, wy = k0x - j0x, k0y - j0y
    crossing = False
    px = py = 0.0
    if not parallel:
        sj = (wx * uky - wy * ukx) / cross  # along arm j from its backpoint, metres
        tk = (wx * ujy - wy * ujx) / cross
        if 0.0 <= sj <= lj and 0.0 <= tk <= lk:
            crossing = True
            px, py = j0x + sj * ujx, j0y + sj * ujy
    else:
        off = wx * ujy - wy * ujx
        if -PARALLEL_TOL * 2.0 < off < PARALLEL_TOL * 2.0:
            t0 = wx * ujx + wy * ujy
            t1 = t0 + lk * (ukx * ujx + uky * ujy)
            lo, hi = (t0, t1) if t0 <= t1 else (t1, t0)
            if lo <= lj and hi >= 0.0:
                crossing = True
                tm = 0.5 * ((lo if lo > 0.0 else 0.0) + (hi if hi < lj else lj))
                px, py = j0x + tm * ujx, j0y + tm * ujy
    if crossing:
        d_xy, case = 0.0, "crossing"
    else:
        # endpoints of arm j (TCP first, as the full core without a triangle) on arm k
        d_xy = math.inf
        case = "endpoints"
        for ex, ey in ((j0x + lj * ujx, j0y + lj * ujy), (j0x, j0y)):
            t = (ex - k0x) * ukx + (ey - k0y) * uky
            inner = 0.0 < t < lk
            t = 0.0 if t < 0.0 else (lk if t > lk else t)
            fx, fy = k0x + t * ukx, k0y + t * uky
            d = math.hypot(ex - fx, ey - fy)
            if d < d_xy:
                d_xy, px, py = d, fx, fy
                case = "perp-on-k" if inner else "endpoints"
        for ex, ey in ((k0x + lk * ukx, k0y + lk * uky), (k0x, k0y)):
            t = (ex - j0x) * ujx + (ey - j0y) * ujy
            inner = 0.0 < t < lj
            t = 0.0 if t < 0.0 else (lj if t > lj else t)
            d = math.hypot(ex - j0x - t * ujx, ey - j0y - t * ujy)
            if d < d_xy:
                d_xy, px, py = d, ex, ey
                case = "perp-on-j" if inner else "endpoints"
    vx, vy = px - ojx, py - ojy
    rho = math.hypot(vx, vy)
    if (parallel and not crossing) or rho <= TINY_M:
        bx, by = okx - ojx, oky - ojy
        phi_vhr = wrap_angle(math.atan2(by, bx) - rj.base_yaw_rad)  # psi_kj
        if parallel and not crossing:
            case = "parallel"
    else:
        phi_vhr = wrap_angle(math.atan2(vy, vx) - rj.base_yaw_rad)
    z_vhr = zk + rk.base_z_m - rj.base_z_m
    if half_j == 0:
        half_j = 1 if math.cos(phi_vhr - phij) >= 0.0 else -1
    if half_j > 0:
        dphi = wrap_angle(phi_vhr - phij)
        dr = rho - rrj
    else:
        dphi = wrap_angle(phi_vhr - phij - math.pi)
        dr = rho - (lj - rrj)
    return d_xy, case, px, py, phi_vhr, z_vhr, rho, half_j, dphi, z_vhr - zj, dr


def _pair_case(end_j: str, end_k: str) -> str:
    if end_j == end_k:
        return "end-end" if end_j == "end" else "back-back"
    return "end-back"


def vhr_geometry(
    robot_j: CylindricalRobot,
    q_j: tuple[float, float, float],
    robot_k: CylindricalRobot,
    q_k: tuple[float, float, float],
) -> VhrGeometry:
    """The VHR of robot k with respect to robot j (seed §2, eq. 1-13).

    q_j, q_k : (phi_rad, z_m, r_m) joint positions of each robot (local frames).
    Robot j is the one that may avoid; the VHR has robot j's column as first axis.
    """
    return VhrGeometry(*_vhr_core(robot_j, tuple(q_j), robot_k, tuple(q_k)))


def fig2_distances(
    geom: VhrGeometry, robot_j: CylindricalRobot, robot_k: CylindricalRobot
):
    """The seed's closed forms for the configuration of its fig. 2 (eq. 7-10).

    Returns a dict with e'_kj (eq. 9, column of j to the end of arm k), chi_kj (eq. 10,
    angle at column j between a_kj and that line, unsigned), d_kj (eq. 7, end of arm j
    to end of arm k) and l_kj (eq. 8, perpendicular from the end of arm k onto the line
    of arm j). Only meaningful when the triangle exists; used to cross-check the
    general computation in tests. Eq. 10's sign factor Pi_jk (OCR: "the sign of ...",
    the rest lost) is taken as the side of the baseline the apex is on; we return the
    magnitude because eq. 7-8 only use |phi'_kj - chi_kj| with both on that side.
    """
    if not geom.triangle:
        raise ValueError("fig2_distances: the characteristic triangle does not exist")
    a = geom.a_kj_m
    e_p = cos_side(a, geom.r_p_jk_m, abs(geom.phi_p_jk_rad))  # eq. 9
    chi = lambda_angle(e_p, a, geom.r_p_jk_m)  # eq. 10 (magnitude)
    ang = abs(geom.phi_p_kj_rad) - chi
    d = cos_side(geom.r_p_kj_m, e_p, ang)  # eq. 7
    l_perp = e_p * abs(math.sin(ang))  # eq. 8
    return {"e_p_kj_m": e_p, "chi_kj_rad": chi, "d_kj_m": d, "l_kj_m": l_perp}
