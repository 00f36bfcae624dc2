"""A support plane tracked over frames instead of re-estimated on every frame.

The plane is fitted by `plane_ransac.fit_plane_ransac` (same threshold, tilt and minimum
inlier rules as the batch filter) on the first frame and kept while its inlier count
on the current frame stays above `refit_fraction` of the count it had when fitted;
below that (the table was moved, the camera moved, or most of it is hidden) it is
re-fitted. Counting inliers of a known plane costs one dot product per grid point,
against 256 hypotheses scored for a RANSAC fit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import FilterConfig
from ..filters import fit_plane_ransac


@dataclass(frozen=True)
class PlaneTrackConfig:
    """When the tracked plane is re-fitted."""

    refit_fraction: float = 0.7
    """Re-fit when the inliers fall below this fraction of those at the last fit."""


@dataclass(frozen=True)
class PlaneState:
    """plane : (4,) [a, b, c, d] normal toward the camera, or None before the first fit.
    inliers_at_fit : int. fits : int, RANSAC fits so far. frames : int, frames seen."""

    plane: np.ndarray | None = None
    inliers_at_fit: int = 0
    fits: int = 0
    frames: int = 0


def track_plane(
    points: np.ndarray,
    state: PlaneState,
    fcfg: FilterConfig,
    tcfg: PlaneTrackConfig,
    rng: np.random.Generator,
    viewpoint: np.ndarray,
) -> tuple[np.ndarray | None, PlaneState, bool]:
    """(plane or None, new state, re-fitted?) for this frame's (n, 3) world points.

    points : candidate support points (e.g. the decimated valid pixels), metres.
    """
    if state.plane is not None and len(points):
        p = state.plane
        count = int(
            np.count_nonzero(np.abs(points @ p[:3] + p[3]) <= fcfg.plane_threshold_m)
        )
        if count >= max(
            tcfg.refit_fraction * state.inliers_at_fit, fcfg.plane_min_points
        ):
            return (
                p,
                PlaneState(p, state.inliers_at_fit, state.fits, state.frames + 1),
                False,
            )
    up = (
        None if fcfg.support_up is None else np.asarray(fcfg.support_up, dtype=np.float64)
    )
    fit = fit_plane_ransac(
        points,
        fcfg.plane_threshold_m,
        rng,
        iterations=fcfg.plane_iterations,
        up=up,
        max_tilt_deg=fcfg.plane_max_tilt_deg,
        viewpoint=viewpoint,
    )
    if fit is None or len(fit.inliers) < fcfg.plane_min_points:
        return None, PlaneState(None, 0, state.fits + 1, state.frames + 1), True
    eq = fit.equation
    return eq, PlaneState(eq, len(fit.inliers), state.fits + 1, state.frames + 1), True


def above_plane_mask(
    points: np.ndarray, plane: np.ndarray | None, fcfg: FilterConfig
) -> np.ndarray:
    """(n,) bool: clearly above the support (as the batch filter's `_above_support`:
    the plane, a clearance band above it and everything behind it are not objects)."""
    if plane is None:
        return np.ones(len(points), dtype=bool)
    sd = points @ plane[:3] + plane[3]
    return sd > max(fcfg.plane_threshold_m, fcfg.plane_clearance_m)
