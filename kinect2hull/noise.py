"""Kinect v1 noise model (Nguyen, Izadi, Lovell 2012; Khoshelham & Elberink 2012).

Used twice: by the flying-pixel filter (depth jumps are judged against the expected
noise at that depth) and by the simulated Kinect (to add realistic noise).
"""

from __future__ import annotations

import numpy as np

from .constants import KINECT_V1_BASELINE_M, KINECT_V1_DISPARITY_SUBPIXEL


def axial_sigma_m(z_m: np.ndarray, theta_rad: np.ndarray | float = 0.0) -> np.ndarray:
    """Axial (depth) noise standard deviation, metres (Nguyen et al. 2012, eq. 5).

    z_m : depth in metres; theta_rad : angle between the surface normal and the ray.
    sigma_z = 0.0012 + 0.0019 (z - 0.4)^2 + 0.0001 / sqrt(z) * theta^2 / (pi/2 - theta)^2
    Angles are clipped just below pi/2, where the model diverges.
    """
    z = np.asarray(z_m, dtype=np.float64)
    th = np.clip(np.asarray(theta_rad, dtype=np.float64), 0.0, np.pi / 2 - 1e-3)
    with np.errstate(divide="ignore", invalid="ignore"):
        ang = 0.0001 / np.sqrt(np.maximum(z, 1e-6)) * th**2 / (np.pi / 2 - th) ** 2
    return 0.0012 + 0.0019 * (z - 0.4) ** 2 + ang


def lateral_sigma_px(theta_rad: np.ndarray | float) -> np.ndarray:
    """Lateral noise standard deviation in pixels (Nguyen et al. 2012, eq. 4)."""
    th = np.clip(np.asarray(theta_rad, dtype=np.float64), 0.0, np.pi / 2 - 1e-3)
    return 0.8 + 0.035 * th / (np.pi / 2 - th)


def quantise_disparity(z_m: np.ndarray, fx_px: float) -> np.ndarray:
    """Round depths onto the Kinect v1 disparity grid (1/8 pixel steps, 7.5 cm baseline).

    z = b f / d with d in pixels; the sensor resolves d to 1/8 px, giving depth steps
    of about z^2 / (8 b f): ~3 mm at 1 m, ~11 mm at 2 m (REFERENCE §2).
    """
    z = np.asarray(z_m, dtype=np.float64)
    bf = KINECT_V1_BASELINE_M * fx_px
    with np.errstate(divide="ignore", invalid="ignore"):
        d = np.round(bf / z * KINECT_V1_DISPARITY_SUBPIXEL) / KINECT_V1_DISPARITY_SUBPIXEL
        out = np.where((z > 0) & (d > 0), bf / d, 0.0)
    return out
