"""Refinement of wcseg's cut below the sample spacing (step 8 of `wcseg`).

The normalised cut labels the samples; nearest-sample transfer then puts the boundary
between two parts on the Voronoi bisector of their samples, up to half a sample spacing
(1-2 cm on a 20 cm object) from the crease where the parts really meet. Points in the
band around that bisector are tested by line of sight against samples of the parts on
either side and go to the part they see best.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from scipy.spatial import cKDTree

from .camera import Camera
from .lineofsight import NearestLookup, segments_visible

if TYPE_CHECKING:
    from .wcseg import LosParams


REFINE_NEIGHBOURS = 6
"""A sample is at the cut when its nearest samples (this many, itself included) carry
more than one part label, and the points whose nearest sample is at the cut form the
band that nearest-sample transfer may have put on the wrong side: the cut of the sample
graph is only as fine as the sample spacing, so the band is about one spacing wide on
each side."""
REFINE_MAX_POINTS = 64
"""Most band points tested per object (spread over the band by a grid, then an even
stride; the other band points take the label of the nearest tested one): on a 20 cm
object that is a tested point about every centimetre of the two-spacing-wide band, and
the cost stays a fraction of the sample graph's even for a desk with 10^4 points."""
REFINE_CELL_FRACTION = 0.25
"""Band points are tested on a grid of this fraction of the sample spacing (before the
cap `REFINE_MAX_POINTS`): the cut then lands within about that fraction of the spacing
of the line-of-sight boundary, 3-5 mm on a 20 cm object."""
REFINE_SAMPLES_PER_PART = 12
"""Samples of each part a band point is tested against (the first in farthest-point
order, hence spread over the part): enough for a stable visible fraction, and it bounds
the refinement's cost for large objects."""
REFINE_MARGIN = 0.05
"""A band point changes part only when it sees a larger fraction of the other part's
samples than of its own by more than this: below one sample's share (1 /
`REFINE_SAMPLES_PER_PART`), so one more visible sample decides and ties keep the sample
cut. Across a concave crease the fractions differ far more (about 1 against 0.3 or
less). Measured on the 24 random layouts (bench/wcseg_cuts.py): 0.05 and 0 give the
same cuts, 0.1 (two samples) leaves more points on the wrong side (median visible cut
error 1.77 against 1.45 cm)."""


def _grid_pick(points: np.ndarray, cell_m: float) -> np.ndarray:
    """Indices of one (the first) of the (n, 3) points in each cubic cell of `cell_m`:
    an even spread at the cost of one sort (no rng, no per-point loop)."""
    ijk = np.floor((points - points.min(axis=0)) / cell_m).astype(np.int64)
    dims = ijk.max(axis=0) + 1
    key = (ijk[:, 0] * dims[1] + ijk[:, 1]) * dims[2] + ijk[:, 2]
    return np.sort(np.unique(key, return_index=True)[1])


def refine_cut(
    points: np.ndarray,
    labels: np.ndarray,
    samples: np.ndarray,
    sample_labels: np.ndarray,
    nearest: np.ndarray,
    sample_tree: cKDTree,
    lookup: NearestLookup,
    surface: np.ndarray,
    surface_normals: np.ndarray,
    camera: Camera,
    free_depth: np.ndarray | None,
    p: LosParams,
) -> np.ndarray:
    """(n,) point labels with the cut moved onto the line-of-sight boundary.

    Nearest-sample transfer puts the boundary on the Voronoi bisector between samples
    of different parts, up to half a sample spacing (1-2 cm) from the crease where the
    parts meet. Points of the band around that bisector (`REFINE_NEIGHBOURS`) are
    tested against samples of each part: a point of part A sees all of A (weakly
    convex) but little of B across a concave crease, so it goes to the part whose
    samples it sees the largest fraction of (by more than `REFINE_MARGIN`).

    points : (n, 3) camera frame. labels : (n,) labels by nearest sample.
    nearest : (n,) index of each point's nearest sample; sample_tree : KD-tree of
        `samples`.
    lookup, surface, surface_normals : the smoothed surface of the normal test; a
        tested point is first moved onto its nearest smoothed point's tangent plane.
    """
    n_parts = int(sample_labels.max()) + 1
    kq = int(min(REFINE_NEIGHBOURS, len(samples)))
    sd, snb = sample_tree.query(samples, k=kq, workers=1)
    # (m, n_parts): the parts among each sample's neighbours (itself included)
    sample_parts = np.zeros((len(samples), n_parts), dtype=bool)
    rows_s = np.arange(len(samples))[:, None]
    sample_parts[rows_s, sample_labels[snb.reshape(-1, kq)]] = True
    band = np.flatnonzero(sample_parts.sum(axis=1)[nearest] > 1)
    if len(band) == 0 or n_parts < 2:
        return labels
    # tested points spread over the band at a fraction of the sample spacing, then
    # thinned by an even stride to the cap
    spacing = float(np.median(sd.reshape(len(samples), kq)[:, 1])) if kq > 1 else 0.0
    test = band
    if spacing > 0:
        test = band[_grid_pick(points[band], REFINE_CELL_FRACTION * spacing)]
    test = test[:: int(np.ceil(len(test) / REFINE_MAX_POINTS))]
    # each on the smoothed surface: moved along its nearest smoothed point's normal
    # onto that point's tangent plane (a raw point sits up to 3 sigma off the surface)
    nn = lookup(points[test])
    off = np.einsum("ij,ij->i", points[test] - surface[nn], surface_normals[nn])
    x = points[test] - off[:, None] * surface_normals[nn]
    # the first samples of each part in farthest-point order: spread over the part
    per = REFINE_SAMPLES_PER_PART
    pick = np.concatenate(
        [np.flatnonzero(sample_labels == c)[:per] for c in range(n_parts)]
    )
    ns = len(pick)
    # only against the parts among the point's nearest samples (the two sides of the
    # cut it lies at): on an object of many parts that is a fraction of the pairs
    near_parts = sample_parts[nearest[test]]
    ti, pj = np.nonzero(near_parts[:, sample_labels[pick]])
    vis = np.zeros((len(test), ns), dtype=bool)
    vis[ti, pj] = segments_visible(
        x[ti], samples[pick[pj]], lookup, surface, surface_normals, camera, free_depth, p
    )
    onehot = np.zeros((ns, n_parts))
    onehot[np.arange(ns), sample_labels[pick]] = 1.0
    frac = (vis @ onehot) / np.maximum(onehot.sum(axis=0), 1.0)
    frac[~near_parts] = -1.0
    best = np.argmax(frac, axis=1)
    cur = labels[test]
    rows = np.arange(len(test))
    move = frac[rows, best] > frac[rows, cur] + REFINE_MARGIN
    new_test = np.where(move, best, cur)
    out = labels.copy()
    # every band point takes the label of its nearest tested point
    _, near_test = cKDTree(points[test]).query(points[band], workers=1)
    out[band] = new_test[near_test]
    if len(np.unique(out)) < len(np.unique(labels)):  # a part vanished: keep the cut
        return labels
    return out


CREASE_NEIGHBOURS = 8
"""Neighbours per smoothed surface point in the crease graph."""
CREASE_CONCAVE = 0.2
"""An edge i-j of the crease graph is concave when (n_i - n_j) . (x_i - x_j) / |x_i -
x_j| < -this (the normals turn toward each other by more than about 11 degrees; plane
noise of the smoothed normals stays a few hundredths)."""
CREASE_PENALTY_M = 0.05
"""Extra length of a concave edge in the geodesic competition of `snap_to_creases`."""
CREASE_ZONE = 2.0
"""Points within this many sample spacings of another part's points may change part."""


def snap_to_creases(
    points: np.ndarray,
    labels: np.ndarray,
    surface: np.ndarray,
    surface_normals: np.ndarray,
    surface_index: np.ndarray,
    surface_tree: cKDTree,
    spacing: float,
) -> np.ndarray:
    """(n,) labels with the cut moved onto the concave crease between parts.

    The smoothed surface points near the cut form a k-nearest-neighbour graph; an edge
    is concave when the normals at its ends turn toward each other (`CREASE_CONCAVE`,
    the local convexity test of LCCP, Stein et al. 2014) and then costs
    `CREASE_PENALTY_M` more than its length. Surface points farther than
    `CREASE_ZONE` sample spacings from every point of another part keep their part
    (the cores); the others go to the core that reaches them by the shortest path
    (multi-source Dijkstra). Where a concave crease separates the parts the boundary
    lands in the band where the smoothed normals turn (about one normal-fit radius,
    ~1 cm: inside it the path lengths decide); where none is visible (flush faces) it
    stays about in the middle of the zone, where it was. Every input point takes the
    new label of its nearest surface point when that one is in the zone.

    points : (n, 3). labels : (n,) current labels. surface, surface_normals : (m, 3)
    smoothed surface points and outward normals, surface_index : (m,) their indices
    into `points`, surface_tree : KD-tree of points[surface_index]. spacing : sample
    spacing (m).
    """
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import dijkstra

    n_parts = int(labels.max()) + 1
    m = len(surface)
    if n_parts < 2 or m < CREASE_NEIGHBOURS + 2 or spacing <= 0:
        return labels
    lab_s = labels[surface_index]
    # distance of each surface point to the nearest surface point of another part
    near_other = np.full(m, np.inf)
    for c in range(n_parts):
        mine = lab_s == c
        if mine.all() or not mine.any():
            continue
        near_other[mine] = cKDTree(surface[~mine]).query(surface[mine], workers=1)[0]
    zone = np.flatnonzero(near_other <= CREASE_ZONE * spacing)
    if len(zone) == 0 or len(zone) == m:
        return labels
    # edges from every zone point to its neighbours (undirected below): the cores'
    # inner edges never matter, every core point is a source at distance 0
    k = CREASE_NEIGHBOURS
    dist, nb = cKDTree(surface).query(surface[zone], k=k + 1, workers=1)
    i = np.repeat(zone, k)
    j = nb[:, 1:].reshape(-1)
    length = np.maximum(dist[:, 1:].reshape(-1), 1e-9)
    dvec = (surface[i] - surface[j]) / length[:, None]
    conv = np.einsum("ij,ij->i", surface_normals[i] - surface_normals[j], dvec)
    w = length + CREASE_PENALTY_M * (conv < -CREASE_CONCAVE)
    graph = csr_matrix((w, (i, j)), shape=(m, m))
    in_zone = np.zeros(m, dtype=bool)
    in_zone[zone] = True
    d, _, src = dijkstra(
        graph,
        directed=False,
        indices=np.flatnonzero(~in_zone),
        min_only=True,
        return_predecessors=True,
    )
    new_s = lab_s.copy()
    ok = in_zone & np.isfinite(d) & (src >= 0)
    new_s[ok] = lab_s[src[ok]]
    # every point whose nearest surface point is in the zone takes its new label
    near = np.full(len(points), -1, dtype=np.int64)
    near[surface_index] = np.arange(m)
    rest = np.flatnonzero(near < 0)
    if len(rest):
        near[rest] = surface_tree.query(points[rest], workers=1)[1]
    out = labels.copy()
    moved = in_zone[near]
    out[moved] = new_s[near[moved]]
    if len(np.unique(out)) < n_parts:  # a part vanished: keep the cut
        return labels
    return out
