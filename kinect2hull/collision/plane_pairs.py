"""Distances of spheres and capsules to bounded planar obstacles (hulls.json "planes").

A planar obstacle is the half-space `n . x + offset <= 0` behind a measured surface,
bounded by its polygon: a primitive is checked against it only when its projection
lies within the polygon grown by the activation distance (the same rule as the
controllers' plane rows, `control.HalfSpace.polygon`). A capsule's distance to a plane
is the smaller of its two end spheres' (exact: the nearest point of a segment to a
plane is an end point).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..hulls import polygon_edge_distance


@dataclass(frozen=True)
class PlanePair:
    """One (primitive, plane) pair within the activation distance."""

    primitive: int
    plane: int
    distance_m: float
    point_robot: np.ndarray
    point_plane: np.ndarray
    normal: np.ndarray


def plane_pairs(
    planes,
    capsules: np.ndarray | None,
    capsule_radii: np.ndarray | None,
    points: np.ndarray | None,
    point_radii: np.ndarray | None,
    activation_m: float,
    exclude: np.ndarray | None = None,
) -> list[PlanePair]:
    """Pairs of primitives (capsules first, then points/spheres, as indexed by the
    caller) and planar obstacles with signed distance < activation_m; `exclude` (bool
    per primitive) skips primitives (e.g. a robot's base, mounted on the support)."""
    ends, radii, owner = [], [], []
    nc = 0
    if capsules is not None and len(capsules):
        c = np.asarray(capsules, dtype=np.float64).reshape(-1, 2, 3)
        nc = len(c)
        ends.append(c.reshape(-1, 3))
        radii.append(np.repeat(np.asarray(capsule_radii, dtype=np.float64), 2))
        owner.append(np.repeat(np.arange(nc), 2))
    if points is not None and len(points):
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        ends.append(p)
        radii.append(np.asarray(point_radii, dtype=np.float64).reshape(-1))
        owner.append(nc + np.arange(len(p)))
    if not ends or not len(planes):
        return []
    e, r, o = np.concatenate(ends), np.concatenate(radii), np.concatenate(owner)
    skip = np.zeros(int(o.max()) + 1, dtype=bool) if exclude is None else exclude
    out = []
    for j, pl in enumerate(planes):
        n = np.asarray(pl.normal, dtype=np.float64)
        d = e @ n + float(pl.offset) - r
        d[skip[o]] = np.inf
        d[polygon_edge_distance(pl.polygon, n, e) > activation_m] = np.inf
        best = np.full(int(o.max()) + 1, np.inf)
        np.minimum.at(best, o, d)
        for i in np.flatnonzero(best < activation_m):
            k = np.flatnonzero((o == i) & (d == best[i]))[0]
            proj = e[k] - (e[k] @ n + float(pl.offset)) * n
            out.append(PlanePair(int(i), j, float(best[i]), e[k] - r[k] * n, proj, n))
    return out
