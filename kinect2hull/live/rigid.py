"""Rigid tracking of a changed object: a small rigid motion of its key-frame points.

When an object's points changed (it was pushed), `register` looks for the rigid
transform T (key frame -> now) that maps the points its hulls were built from onto
the current points: point-to-point ICP (Besl & McKay 1992) with the closed-form
Kabsch/Umeyama step, started from the previous T shifted by the centroid change.
The motion is accepted when it explains the points in both directions within the
noise band:

- residual: the RMS nearest-neighbour distance of the current points to the moved key
  points is at most `residual_k` times the static-noise residual at that depth
  (sigma_z of the Kinect model plus the pixel pitch, both at the object's depth);
- coverage: at least `min_inlier_fraction` of the current points lie within
  `inlier_k` x that band of the moved key points (no new surface appeared), and as many
  of the moved key points lie within it of the current points (none vanished: a
  split, a cut or a merge is a re-segmentation);
- the rotation stays below `max_rotation_deg` (a tracked object turns slowly).

Then the key-frame hulls moved by T are published instead of re-segmenting. All
sampling is by fixed strides, so the result is deterministic.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from ..noise import axial_sigma_m
from ..validate import check_positive

_PROPER_DET_TOL = 1e-9


@dataclass(frozen=True)
class RigidConfig:
    """When a changed object is tracked rigidly instead of re-segmented."""

    enabled: bool = True
    """Track changed objects rigidly (False: every changed object is re-segmented)."""
    key_points: int = 1500
    """Key-frame points kept per object (stride sample) for the registration."""
    sample_points: int = 250
    """Current points used per ICP iteration (stride sample)."""
    iterations: int = 10
    """Largest number of ICP iterations."""
    converged_m: float = 1e-4
    """Stop when the transform's translation update is below this."""
    residual_k: float = 1.5
    """Accepted RMS residual, in units of the static noise band."""
    inlier_k: float = 3.0
    """Inlier distance, in units of the static noise band."""
    slide_k: float = 0.9
    """A translation whose RMS residual is within this many noise bands (static noise
    alone gives ~0.8) is taken without trying a rotation."""
    turn_gain: float = 0.9
    """Otherwise a rotation is taken when it lowers the residual to this share."""
    min_inlier_fraction: float = 0.9
    """Least share of points explained in each direction."""
    max_rotation_deg: float = 20.0
    """Largest rotation from the key frame."""
    max_tracked_frames: int = 900
    """Re-segment after this many tracked frames without a re-segmentation (30 s)."""
    refresh_rest_frames: int = 10
    """Re-segment a tracked object once it has been at rest this many frames."""

    def __post_init__(self) -> None:
        for name in ("key_points", "sample_points", "iterations", "converged_m",
                     "residual_k", "inlier_k", "slide_k", "turn_gain",
                     "min_inlier_fraction",
                     "max_rotation_deg", "max_tracked_frames",
                     "refresh_rest_frames"):  # fmt: skip
            check_positive(getattr(self, name), name)


@dataclass(frozen=True)
class KeyCloud:
    """The points an object's hulls were built from (a stride sample), with its tree."""

    points: np.ndarray
    tree: cKDTree
    band_m: float
    """Static-noise residual band at the object's depth, metres."""


@dataclass(frozen=True)
class Registration:
    """transform : (4, 4) key frame -> now. ok : the motion explains the points."""

    transform: np.ndarray
    ok: bool
    rms_m: float
    inliers_now: float
    inliers_key: float
    rotation_deg: float
    iterations: int


def stride_sample(points: np.ndarray, n: int) -> np.ndarray:
    """At most n of the (m, 3) points, evenly spaced by index (deterministic)."""
    if len(points) <= n:
        return points
    idx = np.linspace(0, len(points) - 1, n).astype(np.int64)
    return points[idx]


def noise_band_m(points: np.ndarray, camera_center: np.ndarray, fx_px: float) -> float:
    """Static-noise NN residual scale at the points' median depth: sigma_z(z) plus one
    pixel pitch z / fx (neighbouring samples of one surface are that far apart)."""
    z = float(np.median(np.linalg.norm(points - camera_center, axis=1)))
    return float(axial_sigma_m(z)) + z / fx_px


def key_cloud(points: np.ndarray, camera_center, fx_px: float, cfg: RigidConfig):
    """The KeyCloud of an object's (n, 3) world points."""
    p = np.ascontiguousarray(stride_sample(points, cfg.key_points), dtype=np.float64)
    return KeyCloud(p, cKDTree(p), noise_band_m(p, camera_center, fx_px))


def kabsch(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """(4, 4) proper rigid transform minimising sum |R src + t - dst|^2."""
    cs, cd = src.mean(axis=0), dst.mean(axis=0)
    h = (src - cs).T @ (dst - cd)
    u, _, vt = np.linalg.svd(h)
    d = np.sign(np.linalg.det(vt.T @ u.T))
    if abs(d) < _PROPER_DET_TOL:
        d = 1.0
    rot = vt.T @ np.diag([1.0, 1.0, d]) @ u.T
    t = np.eye(4)
    t[:3, :3] = rot
    t[:3, 3] = cd - rot @ cs
    return t


def _apply(t: np.ndarray, p: np.ndarray) -> np.ndarray:
    return p @ t[:3, :3].T + t[:3, 3]


def _inverse(t: np.ndarray) -> np.ndarray:
    inv = np.eye(4)
    inv[:3, :3] = t[:3, :3].T
    inv[:3, 3] = -t[:3, :3].T @ t[:3, 3]
    return inv


def rotation_deg(t: np.ndarray) -> float:
    c = (np.trace(t[:3, :3]) - 1.0) / 2.0
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


def _icp(key: KeyCloud, cur: np.ndarray, inv: np.ndarray, cfg: RigidConfig,
         rotate: bool) -> tuple[np.ndarray, int]:
    """ICP of the current samples onto the key points from `inv` (now -> key);
    translation only unless `rotate`."""
    gate = cfg.inlier_k * key.band_m
    it = 0
    while it < cfg.iterations:
        it += 1
        moved = _apply(inv, cur)
        d, j = key.tree.query(moved)
        keep = d <= max(gate, float(np.percentile(d, 90)))
        if rotate:
            step = kabsch(moved[keep], key.points[j[keep]])
        else:
            step = np.eye(4)
            step[:3, 3] = np.mean(key.points[j[keep]] - moved[keep], axis=0)
        inv = step @ inv
        if float(np.linalg.norm(step[:3, 3])) < cfg.converged_m:
            break
    return inv, it


def _check(key: KeyCloud, cur: np.ndarray, tree_now: cKDTree, inv: np.ndarray,
           it: int, cfg: RigidConfig) -> Registration:
    gate = cfg.inlier_k * key.band_m
    d, _ = key.tree.query(_apply(inv, cur))
    rms = float(np.sqrt(np.mean(d * d)))
    in_now = float(np.mean(d <= gate))
    t = _inverse(inv)
    d2, _ = tree_now.query(_apply(t, key.points[:: max(len(key.points) // 400, 1)]))
    in_key = float(np.mean(d2 <= gate))
    rot = rotation_deg(t)
    ok = (
        rms <= cfg.residual_k * key.band_m
        and in_now >= cfg.min_inlier_fraction
        and in_key >= cfg.min_inlier_fraction
        and rot <= cfg.max_rotation_deg
    )
    return Registration(t, ok, rms, in_now, in_key, rot, it)


def register(
    key: KeyCloud, points: np.ndarray, init: np.ndarray, cfg: RigidConfig
) -> Registration:
    """Rigid motion key -> now explaining the current (n, 3) `points` (see module doc).

    init : (4, 4) starting guess (the previous frame's transform). A translation is
    tried first (a pushed object mostly slides; a rotation about the axis of a round
    object is not observable and would only add noise), then a full rigid motion."""
    pts = np.asarray(points, dtype=np.float64)
    cur = stride_sample(pts, cfg.sample_points)
    tree_now = cKDTree(stride_sample(pts, cfg.key_points))
    # ICP on now -> key (the key tree is built once); T = inverse of that
    inv = _inverse(init)
    inv[:3, 3] += key.points.mean(axis=0) - _apply(inv, cur).mean(axis=0)
    inv_t, it = _icp(key, cur, inv, cfg, rotate=False)
    slide = _check(key, cur, tree_now, inv_t, it, cfg)
    if slide.ok and slide.rms_m <= cfg.slide_k * key.band_m:
        return slide
    inv_r, it2 = _icp(key, cur, inv_t, cfg, rotate=True)
    turn = _check(key, cur, tree_now, inv_r, it + it2, cfg)
    if turn.ok and (not slide.ok or turn.rms_m < cfg.turn_gain * slide.rms_m):
        return turn
    return slide if slide.ok or slide.rms_m <= turn.rms_m else turn
