"""Danger-of-collision times and variable safety distances (eq. 15-24).

Part of the `kinect2hull.vhr` package (Borgolte's Virtual Hindrance Robot); see its
docstring for the source, frames and units.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..errors import ConfigError
from .robot import CylindricalRobot
from .tolerances import TINY_M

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
