"""The vertex cap of `hullops.bounded_hull`: which planes or corners stand for a hull.

A hull over the cap is replaced by (a) the hull of its corners, scaled just enough to
hold every point, when the excess vertices only lie on edges and flat sides, or else
(b) F = (max_vertices + 4) // 2 facet directions, each plane at the support value.
Both contain every point whatever they choose; this module makes the choice *stable*:
the result must not jump when the points move by ~1e-10 relative (a camera pose through
a quaternion, a re-encoded bag, the next frame of a still scene).

What moves a choice under such a perturbation, and the answer to each:
- points that lie on an edge or a flat side (grown copies of a completed part, points
  dropped to the support plane, duplicates) become hull vertices once jittered, with
  sliver facets whose normals sweep between the neighbouring sides: the sides are
  grouped within an angle (`merge_directions`, not rounding to a grid), slivers are not
  candidates (`CAP_MIN_AREA_SHARE`), and such vertices are not corners (`hull_corners`);
- near-ties in the farthest-point order (symmetric sides of equal area): ties go to a
  window (`CAP_COS_TIE`) where the larger area wins, then a fixed generic direction.

What this guarantees: the grouping, the candidate set, the corners and every tie only
change when a continuous quantity (an angle, an area share, a cosine, a distance) crosses
a fixed threshold, and those thresholds sit beyond the values a 1e-10 relative
perturbation produces. So jumps are *rare*, not impossible: a value that happens to sit
within the perturbation of a threshold still flips. Measured on the 2026 hull inputs of
bench/real_frames (783 capped) and on 795 synthetic completed parts (as in
tests/test_hull_cap.py), moved rigidly (1e-13..1e-9 rad) or jittered (1e-13..1e-9 of
the coordinates): no capped volume change over 1e-5 up to 1e-10; at 1e-9, 11 of the
783 real and 3 of the synthetic hulls change by 0.1..3 % (`CAP_COS_TIE`). Before: 416
to 471 of the 783 real capped hulls changed by over 0.1 % (up to 56 %) at every jitter
from 1e-13, and 299 of the 1243 uncapped ones jumped to the cap (up to 46 %); now none
(at most 8e-6).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import ConvexHull, QhullError, cKDTree

#: Facet normals within this angle (radians) of each other (single linkage) are one
#: direction: the triangles of one flat side, and the facets a 1e-9 relative jitter
#: splits a flat side into (tilted by ~1e-6 rad on a millimetre facet); two facets of a
#: measured (noisy) surface differ by 1e-3 rad or more.
CAP_MERGE_RAD = 1e-4

#: Directions whose facets make less than this share of the hull's area are not
#: candidates: the slivers a jitter creates along edges (area ~ edge x jitter, 1e-10 of
#: the hull's) have normals anywhere between their neighbours', and a farthest-point
#: choice would pick them. Facets of measured surfaces are 1e-5 of the area or more.
CAP_MIN_AREA_SHARE = 1e-6

#: Farthest-point window: candidates whose largest cosine to the chosen directions is
#: within this of the smallest count as tied, and the largest area among them is taken.
#: It must exceed how far a perturbation moves those cosines: symmetric sides (grown
#: copies, rendered boxes) tie exactly, and a 1e-10 relative jitter separates them by
#: ~1e-7 on small facets. Real frames' 783 capped hulls, jittered by 1e-10 / 1e-9: at
#: 1e-7, 8 / 139 change volume by over 0.1 %; at 1e-6, 0 / 11; at 1e-3, 0 / 0. A wider
#: window also prefers large sides and is tighter (capped/exact median 1.067 at 1e-6,
#: 1.062 at 1e-3, 1.006 at 0.3; area order alone leaves holes 37 times the volume), but
#: from 1e-5 on, tests/test_occlusion's peer and control outcomes change (the box
#: beside the wall, the bottle top without its probe), and bench/layout_misses has 9
#: objects under 99 % covered from 0.03 on, not 7: the outcomes downstream of the cap move
#: with its choices. 1e-6, the smallest window that absorbs the ties a 1e-10 jitter
#: makes, keeps those tests and has 8 (one object at 98.96 %; 6 at 1e-3).
CAP_COS_TIE = 1e-6

#: Areas within this relative difference are tied; the larger projection on
#: `_TIE_DIRECTION` (a fixed direction of no symmetry) then decides.
CAP_AREA_TIE = 1e-6
_TIE_DIRECTION = np.array([0.5377, 0.2291, 0.8113])  # only compared: not normalised

#: A hull vertex whose facet normals all lie within this angle (radians) of one great
#: circle is no corner: it sits on an edge or a flat side, as the middle copies of a
#: grown part and points dropped to the support plane do once a jitter lifts them off
#: it (1e-9 relative: 1e-8..1e-5 rad). Corners of measured surfaces spread 1e-3 or more.
CORNER_RAD = 1e-4

#: Corners closer than this (metres) are one: grown copies and dropped points repeat
#: positions to the last bits, and a jitter makes both copies hull vertices.
CORNER_MERGE_M = 1e-6

#: Hull vertices farther than this (metres) outside the corners' hull join it (real
#: corners whose facets happen to be nearly aligned). A 1e-9 relative jitter lifts edge
#: points by a few nanometres; the scale that then covers them adds ~1e-6 to the size.
CORNER_OUT_M = 1e-7

#: The corners' hull stands for the points' hull only if a scale of at most 1 + this
#: makes it contain every point.
CORNER_REACH = 1e-3


def _unique_rows(key: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distinct rows of (m, c) `key` in order of first occurrence.

    Returns `first` (u,) int64, the index of each distinct row's first occurrence,
    increasing, and `group` (m,) int64, the position in `first` of each row's value.
    The same grouping as np.unique(key, axis=0, return_index=True,
    return_inverse=True), by one lexsort instead of a structured-dtype sort (that
    call costs ~0.3 ms per hull, a tenth of a hull's budget).
    """
    m = len(key)
    order = np.lexsort(key.T[::-1])  # stable: equal rows keep their input order
    ks = key[order]
    new = np.ones(m, dtype=bool)
    new[1:] = np.any(ks[1:] != ks[:-1], axis=1)
    gid_sorted = np.cumsum(new) - 1  # group of each sorted row
    first_of_group = order[new]  # first occurrence of each group (stable sort)
    rank = np.argsort(np.argsort(first_of_group, kind="stable"), kind="stable")
    group = np.zeros(m, dtype=np.int64)
    group[order] = rank[gid_sorted]
    return np.sort(first_of_group), group


def _components(n: int, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    """(n,) int64: the lowest node index of each node's connected component in the
    graph of edges (i, j), by min-label propagation (a few passes: the chains are
    short)."""
    lab = np.arange(n)
    while True:
        low = np.minimum(lab[i], lab[j])
        new = lab.copy()
        np.minimum.at(new, i, low)
        np.minimum.at(new, j, low)
        new = new[new]
        if np.array_equal(new, lab):
            return lab
        lab = new


def merge_directions(
    normals: np.ndarray, areas: np.ndarray, tol_rad: float = CAP_MERGE_RAD
) -> tuple[np.ndarray, np.ndarray]:
    """Group (m, 3) unit facet normals within `tol_rad` of each other (single linkage).

    Returns the groups' unit area-weighted mean normals (g, 3) and total areas (g,),
    in order of each group's first facet. Unlike rounding the plane equations to a grid
    (which splits two facets a hair apart when they straddle a grid line), two facets
    closer than `tol_rad` are always one group, and a group's normal moves continuously
    with its facets.
    """
    # bit-identical normals first (Qhull gives the triangles of a merged facet one
    # hyperplane): cheap, and leaves few pairs for the angle test
    first, group = _unique_rows(normals)
    u = normals[first]
    if len(u) <= 600:
        gram = u @ u.T
        np.fill_diagonal(gram, -2.0)
        i, j = np.nonzero(gram >= np.cos(tol_rad))
    else:  # a k-d tree on the sphere instead of the (u, u) matrix
        tree = cKDTree(u)
        ij = tree.query_pairs(2.0 * np.sin(0.5 * tol_rad), output_type="ndarray")
        i, j = ij[:, 0], ij[:, 1]
    if len(i):
        # components labelled by their lowest index: still in order of first facet
        first2, group2 = np.unique(_components(len(u), i, j), return_inverse=True)
        group, first = group2[group], first[first2]
    g = len(first)
    area = np.bincount(group, weights=areas, minlength=g)
    if g == len(normals):
        return normals, area
    wn = areas[:, None] * normals
    mean = np.stack(
        [np.bincount(group, weights=wn[:, k], minlength=g) for k in range(3)], 1
    )
    norm = np.linalg.norm(mean, axis=1)
    ok = norm > 0
    mean[ok] /= norm[ok, None]
    mean[~ok] = normals[first[~ok]]  # zero-area groups keep their first facet's normal
    return mean, area


def select_normals(normals: np.ndarray, weights: np.ndarray, k: int) -> np.ndarray:
    """Pick `k` of (m, 3) unit normals spread over the sphere, large sides first.

    Farthest-point order with a window: each step takes, among the normals whose
    largest cosine to those already chosen is within CAP_COS_TIE of the smallest, the
    one of largest weight (facet area); weights tied within CAP_AREA_TIE go to the
    larger projection on a fixed generic direction. So flat sides keep their exact
    plane, curved regions get spread planes, and a choice flips only when a cosine or
    an area crosses a window's edge (not on rounding). Deterministic.
    Returns indices (k,) int64 into `normals`.
    """
    m = len(normals)
    if k >= m:
        return np.arange(m, dtype=np.int64)
    # work in order of decreasing weight: the first candidate is the heaviest
    perm = np.argsort(-np.asarray(weights, dtype=np.float64), kind="stable")
    w = np.asarray(weights, dtype=np.float64)[perm]
    nrm = normals[perm]
    key = nrm @ _TIE_DIRECTION
    gram = nrm @ nrm.T
    # weights with a neighbour within CAP_AREA_TIE (only those can tie)
    close = w[1:] >= w[:-1] * (1.0 - CAP_AREA_TIE)
    twin = np.zeros(m, dtype=bool)
    twin[1:] |= close
    twin[:-1] |= close
    chosen = np.zeros(k, dtype=np.int64)
    best_cos = np.full(m, -2.0)  # largest cosine to a chosen normal
    for i in range(k):
        cand = best_cos <= best_cos.min() + CAP_COS_TIE
        nxt = int(np.argmax(cand))
        if twin[nxt]:
            tied = cand & (w >= w[nxt] * (1.0 - CAP_AREA_TIE))
            if np.count_nonzero(tied) > 1:
                nxt = int(np.argmax(np.where(tied, key, -np.inf)))
        chosen[i] = perm[nxt]
        np.maximum(best_cos, gram[nxt], out=best_cos)
        best_cos[nxt] = np.inf  # chosen: never a candidate again
    return chosen


def hull_corners(ch: ConvexHull) -> np.ndarray:
    """Indices (c,) int64 into `ch.points` of the hull's corners: the vertices whose
    facet normals do not all lie within CORNER_RAD of one great circle (the smallest
    eigenvalue of the sum of n n^T over the vertex's facets), one per cluster within
    CORNER_MERGE_M (its lowest index: input order, which a perturbation keeps)."""
    v = ch.simplices.reshape(-1).astype(np.int64)
    n = np.repeat(ch.equations[:, :3], 3, axis=0)
    verts, inv = np.unique(v, return_inverse=True)
    k = len(verts)
    mom = np.zeros((k, 3, 3))
    for a in range(3):
        for b in range(a, 3):
            mom[:, a, b] = np.bincount(inv, weights=n[:, a] * n[:, b], minlength=k)
            mom[:, b, a] = mom[:, a, b]
    corners = verts[np.linalg.eigvalsh(mom)[:, 0] > CORNER_RAD * CORNER_RAD]
    if len(corners) > 1:
        tree = cKDTree(ch.points[corners])
        ij = tree.query_pairs(CORNER_MERGE_M, output_type="ndarray")
        if len(ij):
            corners = corners[np.unique(_components(len(corners), ij[:, 0], ij[:, 1]))]
    return corners


def corner_hull(
    corners: np.ndarray, hv: np.ndarray, max_vertices: int
) -> tuple[np.ndarray, ConvexHull] | None:
    """(vertices (k, 3), their ConvexHull) of the hull of the (c, 3) `corners` and of
    the points of (p, 3) `hv` more than CORNER_OUT_M outside it, scaled about its
    vertices' mean just enough to contain every point of `hv`; None when the corners
    are degenerate, the scale exceeds 1 + CORNER_REACH or the result has more than
    `max_vertices` vertices.

    The points left out lie within CORNER_OUT_M of the hull, so the scale is
    1 + O(CORNER_OUT_M / size), and a point crossing that distance changes the volume by
    as little: the volume follows the points continuously, where switching to the
    capped choice of planes would jump by the cap's looseness."""
    try:
        ch = ConvexHull(corners)
        eq = ch.equations
        out = (hv @ eq[:, :3].T + eq[:, 3]).max(axis=1) > CORNER_OUT_M
        if out.any():
            corners = np.vstack([corners[ch.vertices], hv[out]])
            ch = ConvexHull(corners)
    except QhullError:
        return None
    if len(ch.vertices) > max_vertices:
        return None
    c = corners[ch.vertices].mean(axis=0)
    n, d = ch.equations[:, :3], ch.equations[:, 3]
    depth = -(n @ c + d)  # distance of the centre inside each facet plane
    if not np.all(depth > 0):
        return None
    reach = float(((hv - c) @ n.T / depth).max())  # the scale that puts hv inside
    if reach > 1.0 + CORNER_REACH:
        return None
    s = max(1.0, reach * (1.0 + 1e-12))  # 1e-12: the scaling's own rounding
    verts = c + s * (corners[ch.vertices] - c)
    try:
        ch2 = ConvexHull(verts)
    except QhullError:
        return None
    if len(ch2.vertices) > max_vertices:
        return None
    return verts, ch2
