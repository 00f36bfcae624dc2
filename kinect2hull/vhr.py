"""Borgolte's Virtual Hindrance Robot (VHR): online collision avoidance for R-P-P robots.

Source: U. Borgolte, "Real time, rule based collision avoidance for two robots",
Preprints 4th IFAC Symposium on Robot Control (SYROCO), Capri, 1994 (seed 001). The
robots are cylindrical R-P-P arms: axis 1 rotation ``phi`` about the vertical, axis 2
vertical translation ``z``, axis 3 radial translation ``r`` (REFERENCE.md §6). Each arm
is a wire model: the third axis is a horizontal rod of total length ``arm_length_m``
(the seed's r_j^t) sliding through the column at height ``z``; its TCP is at radius
``r`` in direction ``phi`` and its backpoint at ``r - arm_length_m`` (behind the
column). Per-axis safety distances cover the real arm volume and the tool.

Frames and units: world frame x, y horizontal, z up, metres; each robot's local frame
has its origin on the column axis at the base, rotated by ``base_yaw_rad`` about z;
``phi`` is measured in that local frame (radians, counter-clockwise). Joint vectors are
``(phi_rad, z_m, r_m)``; ``z`` is measured from the robot's base height.

What this module implements (equation numbers of the seed):

* the characteristic triangle (eq. 1-6), the candidate shortest distances between the
  third axes and the perpendiculars (eq. 7-10, generalised to every configuration by
  an exact 2-D segment distance, the seed's "general case" being in Hoyer 1993 which we
  do not have), the special cases (parallel third axes, an axis aligned with the
  baseline a_kj, crossing arms) and the VHR's state-space vector (eq. 11-14);
* the danger-of-collision vector T (eq. 15-18), variable safety distances (eq. 19-24,
  cosine interpolation), the z strategy with its three intermediate desired values and
  the decision rule (eq. 25-32), the limit clamp (eq. 33) and the modified desired
  vector (eq. 34);
* phi and r strategies, which the seed leaves to Borgolte 1991a (not available): our
  design, documented at :func:`plane_strategy`;
* an axis model (velocity/acceleration-limited follower) for simulation.

The seed text is OCR'd and several equations are garbled; where an equation had to be
reconstructed from the surrounding prose, the code says so at that line
("reconstructed"). Everything per cycle is scalar arithmetic on Python floats and the
``math`` module: numpy call overhead (~1 us per call) would dominate a handful of
scalars (see bench/vhr.py).

Controllers follow ``step(params, state, inputs) -> (outputs, state)`` with frozen
dataclasses; robot models are immutable data.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

from .errors import ConfigError

TWO_PI = 2.0 * math.pi

#: |sin| of the angle between two arm directions (or an arm and the baseline) below
#: which they count as parallel / aligned. 1e-9 rad is far below any encoder
#: resolution; the triangle's law of sines divides by sin(alpha), so this also keeps
#: the lateral lengths finite (< 1e9 * a_kj).
PARALLEL_TOL = 1e-9

#: Relative z speeds below this (m/s) are "constant distance" for eq. 27/32: one
#: encoder count per second on a metre-scale axis.
Z_SPEED_TOL_MPS = 1e-6

#: Separations within this of a target (m) count as reached in the decision rule: a
#: hysteresis band so that a robot holding exactly the secure distance does not
#: alternate between the program and the avoidance value every cycle. 1 mm is well
#: inside delta^0 - 1 = 10 % of a 0.2 m safety distance.
Z_BAND_M = 1e-3

#: A danger time must fall by more than this (s) to count as "growing" (eq. 32):
#: static arms give T values that differ only by rounding from cycle to cycle.
T_GROW_TOL_S = 1e-6

#: Floor for distances used as divisors (m).
TINY_M = 1e-12


# --------------------------------------------------------------------------------------
# Robot model
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class CylindricalRobot:
    """A cylindrical R-P-P robot (phi, z, r) with its wire model. Immutable data.

    Defaults are a generic 1.4 m workcell arm, not a catalogue robot: the seed gives no
    robot data beyond the 0.2 m safety distance of its example.
    """

    name: str = "robot"
    """Label used in outputs."""
    base_xy_m: tuple[float, float] = (0.0, 0.0)
    """Column axis position in the world (x, y), metres."""
    base_z_m: float = 0.0
    """Height of the z origin in the world, metres."""
    base_yaw_rad: float = 0.0
    """Rotation of the local frame about the world z axis, radians."""
    phi_limits_rad: tuple[float, float] = (-math.radians(170.0), math.radians(170.0))
    """Position limits of axis 1 (rotation), radians, local frame; no wrap-around."""
    z_limits_m: tuple[float, float] = (0.2, 1.8)
    """Position limits of axis 2 (vertical), metres above the base."""
    r_limits_m: tuple[float, float] = (0.4, 1.4)
    """Position limits of axis 3 (radial TCP distance from the column), metres."""
    v_max: tuple[float, float, float] = (2.0, 1.0, 1.0)
    """Maximum velocities (rad/s, m/s, m/s) of (phi, z, r)."""
    a_max: tuple[float, float, float] = (4.0, 3.0, 3.0)
    """Maximum accelerations (rad/s^2, m/s^2, m/s^2) of (phi, z, r)."""
    a_nominal: tuple[float, float, float] = (2.0, 1.5, 1.5)
    """Nominal accelerations the strategy plans with (eq. 28-29), below a_max so the
    plan keeps a reserve for the control error."""
    arm_length_m: float = 1.6
    """Total length of the third axis (the seed's r_j^t); backpoint at r - length."""
    arm_radius_m: float = 0.05
    """Radius of the arm's bounding capsule, for the independent validation only; the
    controller sees the wire model and the safety distances below."""
    safety_max: tuple[float, float, float] = (0.2, 0.2, 0.35)
    """Maximum safety distances (delta_phi^max, delta_z^max, delta_r^max), metres,
    covering arm volume and tool (eq. 19-24). delta_phi^max is tangential: it becomes
    an angle asin(delta / rho) at the distance rho of the VHR point (design choice:
    the seed gives it as an angle of unstated size). delta_r^max is larger than
    delta_z^max so that the cosine ramp in r stays above the circle
    sqrt(S^2 - dr^2) (needs ramp length >= pi S / sqrt 2)."""
    safety_min: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Minimum safety distances (metres), used when the danger is low."""

    def __post_init__(self) -> None:
        for name, (lo, hi) in (
            ("phi_limits_rad", self.phi_limits_rad),
            ("z_limits_m", self.z_limits_m),
            ("r_limits_m", self.r_limits_m),
        ):
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                raise ConfigError(
                    f"{self.name}.{name}: need finite lo < hi, got {(lo, hi)}"
                )
        if self.phi_limits_rad[0] < -math.pi or self.phi_limits_rad[1] > math.pi:
            raise ConfigError(
                f"{self.name}.phi_limits_rad: must lie within [-pi, pi], got "
                f"{self.phi_limits_rad}"
            )
        for name, vec in (
            ("v_max", self.v_max),
            ("a_max", self.a_max),
            ("a_nominal", self.a_nominal),
        ):
            if len(vec) != 3 or not all(math.isfinite(v) and v > 0 for v in vec):
                raise ConfigError(
                    f"{self.name}.{name}: need 3 finite values > 0, got {vec}"
                )
        if any(n > m for n, m in zip(self.a_nominal, self.a_max, strict=True)):
            raise ConfigError(
                f"{self.name}.a_nominal: must not exceed a_max {self.a_max}"
            )
        if self.r_limits_m[0] < 0:
            raise ConfigError(
                f"{self.name}.r_limits_m: must be >= 0, got {self.r_limits_m}"
            )
        if not self.arm_length_m >= self.r_limits_m[1]:
            raise ConfigError(
                f"{self.name}.arm_length_m: must be >= r max {self.r_limits_m[1]} so the "
                f"backpoint stays behind the column, got {self.arm_length_m}"
            )
        if not self.arm_radius_m >= 0:
            raise ConfigError(f"{self.name}.arm_radius_m: must be >= 0")
        for name, vec in (
            ("safety_max", self.safety_max),
            ("safety_min", self.safety_min),
        ):
            if len(vec) != 3 or not all(math.isfinite(v) and v >= 0 for v in vec):
                raise ConfigError(
                    f"{self.name}.{name}: need 3 finite values >= 0, got {vec}"
                )
        if any(lo > hi for lo, hi in zip(self.safety_min, self.safety_max, strict=True)):
            raise ConfigError(f"{self.name}.safety_min: must not exceed safety_max")

    @property
    def limits(
        self,
    ) -> tuple[tuple[float, float], tuple[float, float], tuple[float, float]]:
        """((phi_lo, phi_hi), (z_lo, z_hi), (r_lo, r_hi)) in rad, m, m."""
        return (self.phi_limits_rad, self.z_limits_m, self.r_limits_m)


def arm_segment_world(
    robot: CylindricalRobot, q: tuple[float, float, float]
) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """Wire model of the third axis: (backpoint, TCP), each (x, y, z) metres, world."""
    phi, z, r = q
    ang = robot.base_yaw_rad + phi
    c, s = math.cos(ang), math.sin(ang)
    bx, by = robot.base_xy_m
    zw = robot.base_z_m + z
    back = r - robot.arm_length_m
    return (bx + back * c, by + back * s, zw), (bx + r * c, by + r * s, zw)


# --------------------------------------------------------------------------------------
# Exact distances (own implementation; the independent check uses python-fcl)
# --------------------------------------------------------------------------------------


def _clamp01(x: float) -> float:
    return 0.0 if x < 0.0 else (1.0 if x > 1.0 else x)


def segment_distance_3d(
    p0: tuple[float, float, float],
    p1: tuple[float, float, float],
    q0: tuple[float, float, float],
    q1: tuple[float, float, float],
) -> tuple[float, float, float]:
    """Exact distance between segments p0-p1 and q0-q1 in 3-D; returns (d, s, t).

    s, t in [0, 1] are the parameters of the closest points p0 + s (p1-p0) and
    q0 + t (q1-q0). Ericson, Real-Time Collision Detection, §5.1.9, with the degenerate
    (point) segments handled.
    """
    d1x, d1y, d1z = p1[0] - p0[0], p1[1] - p0[1], p1[2] - p0[2]
    d2x, d2y, d2z = q1[0] - q0[0], q1[1] - q0[1], q1[2] - q0[2]
    rx, ry, rz = p0[0] - q0[0], p0[1] - q0[1], p0[2] - q0[2]
    a = d1x * d1x + d1y * d1y + d1z * d1z
    e = d2x * d2x + d2y * d2y + d2z * d2z
    f = d2x * rx + d2y * ry + d2z * rz
    eps = 1e-24
    if a <= eps and e <= eps:
        s = t = 0.0
    elif a <= eps:
        s, t = 0.0, _clamp01(f / e)
    else:
        c = d1x * rx + d1y * ry + d1z * rz
        if e <= eps:
            t, s = 0.0, _clamp01(-c / a)
        else:
            b = d1x * d2x + d1y * d2y + d1z * d2z
            den = a * e - b * b
            s = _clamp01((b * f - c * e) / den) if den > eps * a * e else 0.0
            t = (b * s + f) / e
            if t < 0.0:
                t, s = 0.0, _clamp01(-c / a)
            elif t > 1.0:
                t, s = 1.0, _clamp01((b - c) / a)
    dx = rx + d1x * s - d2x * t
    dy = ry + d1y * s - d2y * t
    dz = rz + d1z * s - d2z * t
    return math.sqrt(dx * dx + dy * dy + dz * dz), s, t


def arm_distance(
    robot_j: CylindricalRobot,
    q_j: tuple[float, float, float],
    robot_k: CylindricalRobot,
    q_k: tuple[float, float, float],
) -> float:
    """Exact 3-D distance between the two wire models (third axes), metres."""
    pj0, pj1 = arm_segment_world(robot_j, q_j)
    pk0, pk1 = arm_segment_world(robot_k, q_k)
    return segment_distance_3d(pj0, pj1, pk0, pk1)[0]


def _point_segment_2d(
    px: float, py: float, ax: float, ay: float, bx: float, by: float
) -> tuple[float, float]:
    """(distance, t) from point p to segment a-b in the plane; t in [0, 1]."""
    dx, dy = bx - ax, by - ay
    den = dx * dx + dy * dy
    t = 0.0 if den <= 1e-24 else _clamp01(((px - ax) * dx + (py - ay) * dy) / den)
    ex, ey = ax + t * dx - px, ay + t * dy - py
    return math.sqrt(ex * ex + ey * ey), t


def wrap_angle(a: float) -> float:
    """N(a) of eq. 1: the angle a mapped onto [-pi, +pi)."""
    return (a + math.pi) % TWO_PI - math.pi


def cos_side(a: float, b: float, angle: float) -> float:
    """COS(a, b, phi) of eq. 7: third side of a triangle with sides a, b enclosing phi."""
    return math.sqrt(max(0.0, a * a + b * b - 2.0 * a * b * math.cos(angle)))


def lambda_angle(a: float, b: float, c: float) -> float:
    """lambda(a, b, c) of eq. 10: the angle opposite side c in the triangle a, b, c."""
    if a <= TINY_M or b <= TINY_M:
        return 0.0
    x = (a * a + b * b - c * c) / (2.0 * a * b)
    return math.acos(-1.0 if x < -1.0 else (1.0 if x > 1.0 else x))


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


# --------------------------------------------------------------------------------------
# Per-cycle quantities: state-space vector (eq. 14), T (eq. 15-18), safety (eq. 19-24)
# --------------------------------------------------------------------------------------


def cosine_ramp(x: float, lo: float, hi: float) -> float:
    """1 for x <= lo, 0 for x >= hi, half a cosine in between (the seed's transition).

    Reconstructed: eq. 20/23 are lost in the OCR except "a feasible transition between
    the minimal and the maximal value ... can look like"; the text says the safety
    distance is "interpolated with a cosine function" between the two regions.
    """
    if x <= lo:
        return 1.0
    if x >= hi:
        return 0.0
    return 0.5 * (1.0 + math.cos(math.pi * (x - lo) / (hi - lo)))


def danger_time(delta: float, rate: float, v_max: float) -> float:
    """Eq. 15-17 (reconstructed): time until an axis of robot j meets the VHR's.

    T = |delta| / max(|rate|, v_max): the seed says T decreases with the distance and
    grows as the relative velocity slows down, and that "the usage of v_max resp. the
    relative velocity limits T to an upper bound" - the time robot j would need at its
    own full speed. Always finite and >= 0; the OCR'd signs of eq. 25/32 suggest the
    seed signs T_r negative, we keep every T >= 0 and compare magnitudes instead.
    """
    return abs(delta) / max(abs(rate), v_max)


@dataclass(frozen=True)
class VhrParams:
    """Parameters of the avoidance strategy shared by every robot pair."""

    dt_s: float = 0.01
    """Cycle time Delta t of the controller, seconds."""
    delta_0: float = 1.1
    """The seed's delta^0 >= 1: enlarges safety distances to cover the control error."""
    delta_prime: float = 1.5
    """The seed's delta' >= 1: enlarges the safety regions (where the distance ramps)."""
    pythagorean_floor: bool = True
    """Design addition: never let delta_z fall below delta^0 sqrt(S^2 - d_xy^2), S =
    delta_z^max and d_xy the exact (x, y) distance of the wire models. The seed's
    (dphi, dr) estimate is exact only in its fig. 2 configuration; this floor makes the
    z strategy safe in the others (e.g. arm k passing close to robot j's column)."""
    plane_avoidance: bool = True
    """Run the phi/r strategy (our design, see :func:`plane_strategy`). The paper's
    example avoids with z only ("no collision avoidance is done by the first and third
    axis")."""
    last_chance_factor: float = 2.0
    """Eq. 32: the max-safety value is chosen when T_phi and T_r are below this many
    times t_kj (the seed's "2 t_kj")."""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.dt_s) and self.dt_s > 0):
            raise ConfigError(f"dt_s: must be a finite number > 0, got {self.dt_s}")
        if not self.delta_0 >= 1.0:
            raise ConfigError(f"delta_0: must be >= 1, got {self.delta_0}")
        if not self.delta_prime >= 1.0:
            raise ConfigError(f"delta_prime: must be >= 1, got {self.delta_prime}")
        if not self.last_chance_factor > 0:
            raise ConfigError("last_chance_factor: must be > 0")


@dataclass(frozen=True)
class SafetyDistances:
    """Variable safety distances of eq. 19-24: delta_phi (rad), delta_z, delta_r (m)."""

    phi_rad: float
    z_m: float
    r_m: float
    phi_max_rad: float
    """delta_phi^max converted to an angle at the VHR point's distance."""


def safety_distances(
    robot_j: CylindricalRobot,
    dphi: float,
    dz: float,
    dr: float,
    rho: float,
    d_xy: float,
    params: VhrParams,
) -> SafetyDistances:
    """Eq. 19-24: safety distance of each axis from the danger in the other two.

    Each is the minimum delta^min when the other axes are far (beyond delta' times
    their secure distance), the maximum delta^0 delta^max when they are in danger
    (delta_z: dr <= 0 and |dphi| <= delta_phi^max, i.e. arm j reaches past arm k and
    points at it), and a product of cosine ramps in between. Reconstructed: the seed's
    case lists (eq. 21, 22, 24) survive in fragments ("delta^0 delta_z^max C",
    "... B C", "... A B", "... A C"); we read A, B, C as the ramps in |dz|, dr and
    |dphi| and interpolate delta^min + (delta^0 delta^max - delta^min) * ramps so the
    function is continuous at both ends (identical to the seed's delta^0 delta^max * A B
    when delta^min = 0).
    """
    return SafetyDistances(*_safety(robot_j, dphi, dz, dr, rho, d_xy, params))


def _safety(robot_j, dphi, dz, dr, rho, d_xy, params):
    """Hot path of :func:`safety_distances`: (d_phi, d_z, d_r, delta_phi^max angle)."""
    sp_m, sz_m, sr_m = robot_j.safety_max
    mp_m, mz_m, mr_m = robot_j.safety_min
    d0, dp = params.delta_0, params.delta_prime
    rho = max(rho, TINY_M)
    sp = math.asin(min(1.0, sp_m / rho))  # tangential metres -> angle at the VHR point
    mp = math.asin(min(1.0, mp_m / rho))
    ramp_a = cosine_ramp(abs(dz), sz_m, dp * sz_m)  # A: danger in z
    ramp_b = cosine_ramp(dr, 0.0, dp * sr_m)  # B: danger in r (max when dr <= 0)
    ramp_c = cosine_ramp(abs(dphi), sp, dp * sp)  # C: danger in phi
    d_z = mz_m + (d0 * sz_m - mz_m) * ramp_b * ramp_c  # eq. 21
    if params.pythagorean_floor and d_xy < sz_m:
        d_z = max(d_z, d0 * math.sqrt(sz_m * sz_m - d_xy * d_xy))
    d_phi = mp + (d0 * sp - mp) * ramp_a * ramp_b  # eq. 22
    d_r = mr_m + (d0 * sr_m - mr_m) * ramp_a * ramp_c  # eq. 24
    return d_phi, d_z, d_r, sp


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


# --------------------------------------------------------------------------------------
# More than two robots: pairwise
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class CellState:
    """Pair controller states of a work cell, keyed by (j, k) robot indices."""

    pairs: dict[tuple[int, int], PairState] = field(default_factory=dict)


def cell_step(
    params: VhrParams,
    robots: tuple[CylindricalRobot, ...],
    avoiding: tuple[bool, ...],
    state: CellState,
    q: tuple[tuple[float, float, float], ...],
    qd: tuple[tuple[float, float, float], ...],
    w: tuple[tuple[float, float, float], ...],
) -> tuple[
    tuple[tuple[float, float, float], ...], dict[tuple[int, int], PairOutputs], CellState
]:
    """One cycle for every robot against every other, pairwise (seed §1, fig. 1).

    For robot j the pair (j, k) whose output modifies the program and is most
    dangerous (smallest max(T_phi, T_r), then smallest |dz|) decides each axis; pairs
    that leave the program unchanged do not vote. Returns (desired vectors, outputs per
    pair, new state). Robots with ``avoiding[j] = False`` follow their program (the
    paper's robot 1).
    """
    n = len(robots)
    new_pairs: dict[tuple[int, int], PairState] = {}
    outs: dict[tuple[int, int], PairOutputs] = {}
    desired = []
    for j in range(n):
        if not avoiding[j]:
            desired.append(w[j])
            continue
        best: list[tuple[float, float, float] | None] = [None, None, None]
        for k in range(n):
            if k == j:
                continue
            prev = state.pairs.get((j, k), PairState())
            o, s = pair_step(
                params,
                robots[j],
                robots[k],
                prev,
                PairInputs(q[j], qd[j], q[k], qd[k], w[j]),
                tie_sign=1 if j < k else -1,
            )
            outs[(j, k)] = o
            new_pairs[(j, k)] = s
            key = max(o.danger[0], o.danger[2])
            for ax in range(3):
                if o.modified[ax]:
                    cand = (key, abs(o.delta[1]), o.w_kj[ax])
                    if best[ax] is None or cand[:2] < best[ax][:2]:
                        best[ax] = cand
        desired.append(
            tuple(w[j][ax] if best[ax] is None else best[ax][2] for ax in range(3))
        )
    return tuple(desired), outs, replace(state, pairs=new_pairs)


# --------------------------------------------------------------------------------------
# Axis dynamics for simulation
# --------------------------------------------------------------------------------------


def axis_step(
    q: float,
    qd: float,
    target: float,
    target_rate: float,
    v_max: float,
    a_max: float,
    dt: float,
) -> tuple[float, float]:
    """One cycle of a velocity/acceleration-limited follower of a desired value.

    Velocity command = feed-forward of the desired value's rate plus the fastest speed
    from which the axis can still stop at the target (sqrt(2 a e)), never more than the
    remaining error per cycle; then the acceleration limit; then the velocity limit.
    Semi-implicit Euler. Returns (q, qd) at t + dt.
    """  # noqa: D401
    e = target - q
    ae = abs(e)
    v_stop = min(math.sqrt(2.0 * a_max * ae), ae / dt)
    v_cmd = target_rate + (v_stop if e > 0.0 else -v_stop)
    if v_cmd > v_max:
        v_cmd = v_max
    elif v_cmd < -v_max:
        v_cmd = -v_max
    dv = v_cmd - qd
    lim = a_max * dt
    if dv > lim:
        dv = lim
    elif dv < -lim:
        dv = -lim
    qd_new = qd + dv
    return q + qd_new * dt, qd_new


def robot_step(
    robot: CylindricalRobot,
    q: tuple[float, float, float],
    qd: tuple[float, float, float],
    w: tuple[float, float, float],
    wd: tuple[float, float, float],
    dt: float,
) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """Advance the three axes of one robot by one cycle towards the desired vector w
    (rate wd), with its velocity/acceleration limits and hard position limits."""
    qn = [0.0, 0.0, 0.0]
    qdn = [0.0, 0.0, 0.0]
    for ax in range(3):
        lo, hi = robot.limits[ax]
        x, v = axis_step(
            q[ax], qd[ax], w[ax], wd[ax], robot.v_max[ax], robot.a_max[ax], dt
        )
        if x > hi:
            x, v = hi, 0.0
        elif x < lo:
            x, v = lo, 0.0
        qn[ax], qdn[ax] = x, v
    return (qn[0], qn[1], qn[2]), (qdn[0], qdn[1], qdn[2])
