"""The cylindrical R-P-P robot model (immutable data) and its arm segment in the world.

Part of the `kinect2hull.vhr` package (Borgolte's Virtual Hindrance Robot); see its
docstring for the source, frames and units.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..errors import ConfigError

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
