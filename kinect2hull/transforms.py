"""Rigid transforms. Convention: `a2b` maps coordinates in frame a to frame b.

`points_world = transform_points(camera2world, points_camera)`.
"""

from __future__ import annotations

import numpy as np


def transform_points(a2b: np.ndarray, points_a: np.ndarray) -> np.ndarray:
    """Apply a (4, 4) transform to (n, 3) points; returns (n, 3) float64 in frame b."""
    pts = np.asarray(points_a, dtype=np.float64)
    return pts @ a2b[:3, :3].T + a2b[:3, 3]


def rotate_vectors(a2b: np.ndarray, vectors_a: np.ndarray) -> np.ndarray:
    """Rotate (n, 3) direction vectors by the rotation block of a (4, 4) transform."""
    return np.asarray(vectors_a, dtype=np.float64) @ a2b[:3, :3].T


def invert_transform(a2b: np.ndarray) -> np.ndarray:
    """Inverse of a rigid (4, 4) transform (b2a), computed without a general inverse."""
    rot = a2b[:3, :3]
    out = np.eye(4)
    out[:3, :3] = rot.T
    out[:3, 3] = -rot.T @ a2b[:3, 3]
    return out


def rotation_about_axis(axis: np.ndarray, angle_rad: float) -> np.ndarray:
    """(3, 3) rotation matrix about a unit axis by `angle_rad` (Rodrigues)."""
    a = np.asarray(axis, dtype=np.float64)
    a = a / np.linalg.norm(a)
    k = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    return np.eye(3) + np.sin(angle_rad) * k + (1.0 - np.cos(angle_rad)) * (k @ k)


def look_at(eye: np.ndarray, target: np.ndarray, up: np.ndarray) -> np.ndarray:
    """camera2world for a camera at `eye` looking at `target` (optical frame).

    Optical frame convention (as OpenCV/Open3D/ROS `*_optical_frame`): +z forward,
    +x right, +y down in the image.
    """
    eye = np.asarray(eye, dtype=np.float64)
    z = np.asarray(target, dtype=np.float64) - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, np.asarray(up, dtype=np.float64))
    if np.linalg.norm(x) < 1e-9:
        raise ValueError("look_at: up vector is parallel to the viewing direction")
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    out = np.eye(4)
    out[:3, 0], out[:3, 1], out[:3, 2], out[:3, 3] = x, y, z, eye
    return out
