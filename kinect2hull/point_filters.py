"""Point-space index filters: voxel downsampling, statistical and radius outliers,
an axis-aligned box.

Each takes (n, 3) float64 points in metres (any one frame) and returns sorted int64
indices of the points it keeps, so a caller composes them by indexing and every kept
point still traces back to its pixel.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree


def voxel_downsample_indices(points: np.ndarray, voxel_m: float) -> np.ndarray:
    """Indices of one representative point per occupied voxel (the first in order).

    Deterministic: the representative is the lowest index in its voxel and the output
    is sorted, so provenance follows pixel order. Voxel key and index are packed into
    one int64 so a single plain sort finds the first point of every voxel.
    """
    n = len(points)
    if voxel_m <= 0 or n == 0:
        return np.arange(n, dtype=np.int64)
    keys = np.floor(points / voxel_m).astype(np.int64)  # grid anchored at the origin
    keys -= np.array([keys[:, i].min() for i in range(3)])  # column-wise: fast
    dims = np.array([keys[:, i].max() for i in range(3)]) + 1
    flat = (keys[:, 0] * dims[1] + keys[:, 1]) * dims[2] + keys[:, 2]
    ibits = max(int(n - 1).bit_length(), 1)
    if int(flat.max()).bit_length() + ibits <= 62:
        packed = np.sort((flat << ibits) | np.arange(n, dtype=np.int64))
        key_sorted = packed >> ibits
        first = np.ones(n, dtype=bool)
        first[1:] = key_sorted[1:] != key_sorted[:-1]
        reps = packed[first] & ((1 << ibits) - 1)
    else:  # huge extent: fall back to a stable argsort
        order = np.argsort(flat, kind="stable")
        fs = flat[order]
        first = np.ones(n, dtype=bool)
        first[1:] = fs[1:] != fs[:-1]
        reps = order[first]
    return np.sort(reps).astype(np.int64)


def statistical_outlier_indices(
    points: np.ndarray, k: int = 16, std_ratio: float = 2.5
) -> np.ndarray:
    """Indices of points whose mean distance to their k nearest neighbours is at most
    mean + std_ratio * std over the cloud (PCL's StatisticalOutlierRemoval)."""
    n = len(points)
    if n <= k:
        return np.arange(n, dtype=np.int64)
    d, _ = cKDTree(points).query(points, k=k + 1)
    md = d[:, 1:].mean(axis=1)
    thr = md.mean() + std_ratio * md.std()
    return np.flatnonzero(md <= thr).astype(np.int64)


def radius_outlier_indices(
    points: np.ndarray, radius_m: float, min_neighbors: int
) -> np.ndarray:
    """Indices of points with at least `min_neighbors` others within `radius_m`."""
    if len(points) == 0 or min_neighbors <= 0:
        return np.arange(len(points), dtype=np.int64)
    counts = cKDTree(points).query_ball_point(points, radius_m, return_length=True) - 1
    return np.flatnonzero(counts >= min_neighbors).astype(np.int64)


def box_indices(points: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Indices of points inside the axis-aligned box [lo, hi] (metres, same frame)."""
    ok = np.all((points >= np.asarray(lo)) & (points <= np.asarray(hi)), axis=1)
    return np.flatnonzero(ok).astype(np.int64)
