"""Exact segment distances (own implementation; the independent check uses python-fcl).

Part of the `kinect2hull.vhr` package (Borgolte's Virtual Hindrance Robot); see its
docstring for the source, frames and units.
"""

from __future__ import annotations

import math

from .robot import CylindricalRobot, arm_segment_world
from .tolerances import TINY_M, TWO_PI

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
