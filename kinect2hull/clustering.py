"""Grouping points into objects: connected components of close points.

`euclidean_clusters` links points of an unorganised cloud by a KD-tree; on organised
frames the image grid gives the neighbours (`organised_neighbor_distances`), the
statistical outlier test runs on those distances, and `organised_clusters` links grid
neighbours closer than a depth-adaptive tolerance (`cluster_tolerance_m`: the Kinect's
noise and disparity step at that depth, with a fixed floor). Used by `filters`.
"""

from __future__ import annotations

from itertools import chain

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from .constants import KINECT_V1_BASELINE_M, KINECT_V1_DISPARITY_SUBPIXEL
from .noise import axial_sigma_m


def euclidean_clusters(
    points: np.ndarray, tolerance_m: float, min_points: int, max_points: int | None = None
) -> list[np.ndarray]:
    """Connected components of the graph linking points closer than `tolerance_m`.

    Returns index arrays (sorted), largest first, ties by lowest index; clusters with
    fewer than `min_points` (or more than `max_points`) are dropped.
    """
    n = len(points)
    if n == 0:
        return []
    pairs = cKDTree(points).query_pairs(tolerance_m, output_type="ndarray")
    graph = coo_matrix(
        (np.ones(len(pairs), dtype=np.int8), (pairs[:, 0], pairs[:, 1])), shape=(n, n)
    )
    _, labels = connected_components(graph, directed=False)
    return _order_clusters(labels, min_points, max_points)


# --------------------------------------------------------------------------- organised
_WINDOW_CACHE: dict[int, np.ndarray] = {}


def _window_offsets(radius_px: int) -> np.ndarray:
    """(m, 2) (dv, du) offsets of a (2r+1)^2 window without the centre."""
    if radius_px not in _WINDOW_CACHE:
        r = np.arange(-radius_px, radius_px + 1)
        dv, du = np.meshgrid(r, r, indexing="ij")
        off = np.stack([dv.ravel(), du.ravel()], 1)
        _WINDOW_CACHE[radius_px] = off[np.any(off != 0, axis=1)]
    return _WINDOW_CACHE[radius_px]


def organised_neighbor_distances(
    points: np.ndarray, shape: tuple[int, int], idx: np.ndarray, radius_px: int
) -> np.ndarray:
    """(len(idx), m) 3-D distances from grid nodes `idx` to their image-window
    neighbours that are also in `idx` (inf where absent).

    points : (h*w, 3) grid points (row-major); idx : (n,) candidate flat indices.
    On an organised cloud the image window holds a point's nearest surface neighbours,
    which is how PCL's OrganizedNeighbor search avoids a KD-tree.
    """
    h, w = shape
    member = np.zeros(h * w, dtype=bool)
    member[idx] = True
    v, u = np.divmod(idx, w)
    offs = _window_offsets(radius_px)
    out = np.full((len(idx), len(offs)), np.inf)
    p0 = np.take(points, idx, axis=0)
    for j, (dv, du) in enumerate(offs):
        vv, uu = v + dv, u + du
        inb = (vv >= 0) & (vv < h) & (uu >= 0) & (uu < w)
        nb = np.where(inb, vv * w + uu, 0)
        ok = inb & member[nb]
        diff = np.take(points, nb, axis=0) - p0
        d = np.sqrt(np.einsum("ij,ij->i", diff, diff))
        out[:, j] = np.where(ok, d, np.inf)
    return out


def organised_statistical_keep(dists: np.ndarray, k: int, std_ratio: float) -> np.ndarray:
    """(n,) bool keep mask: mean distance to the k nearest window neighbours is at most
    mean + std_ratio * std over all nodes (nodes with fewer than k neighbours use the
    ones they have; nodes with none are removed)."""
    k = min(k, dists.shape[1])
    part = np.partition(dists, k - 1, axis=1)[:, :k]
    finite = np.isfinite(part)
    cnt = finite.sum(axis=1)
    md = np.where(
        cnt > 0, np.where(finite, part, 0).sum(axis=1) / np.maximum(cnt, 1), np.inf
    )
    ok = np.isfinite(md)
    if not np.any(ok):
        return ok
    thr = md[ok].mean() + std_ratio * md[ok].std()
    return ok & (md <= thr)


def organised_clusters(
    points: np.ndarray,
    shape: tuple[int, int],
    idx: np.ndarray,
    tolerance_m: float,
    radius_px: int = 2,
    node_tolerance_m: np.ndarray | None = None,
    compiled: bool = True,
) -> np.ndarray:
    """(len(idx),) component labels of grid nodes linked when image-window neighbours
    (offset <= radius_px, which bridges one missing pixel) are closer than tolerance_m,
    or, with `node_tolerance_m` ((len(idx),) per node), than the larger tolerance of
    the two nodes of each pair (the depth-adaptive tolerance at the farther one).
    `compiled=False`: the edges in numpy (the reference of `_cluster_kernel`)."""
    h, w = shape
    n = len(idx)
    member = -np.ones(h * w, dtype=np.int64)
    member[idx] = np.arange(n)
    if compiled:
        from ._cluster_kernel import window_edges

        per_node = node_tolerance_m is not None
        node_tol = node_tolerance_m if per_node else np.zeros(1)
        r, c = window_edges(
            np.ascontiguousarray(points, dtype=np.float64),
            np.ascontiguousarray(idx, dtype=np.int64),
            member,
            int(h),
            int(w),
            np.ascontiguousarray(_window_offsets(radius_px), dtype=np.int64),
            np.ascontiguousarray(node_tol, dtype=np.float64),
            per_node,
            0.0 if per_node else float(tolerance_m**2),
        )
        graph = coo_matrix((np.ones(len(r), dtype=np.int8), (r, c)), shape=(n, n))
        return connected_components(graph, directed=False)[1]
    v, u = np.divmod(idx, w)
    rows, cols = [], []
    for dv, du in _window_offsets(radius_px):
        if dv < 0 or (dv == 0 and du <= 0):
            continue  # each undirected edge once
        vv, uu = v + dv, u + du
        inb = (vv >= 0) & (vv < h) & (uu >= 0) & (uu < w)
        nb = np.where(inb, vv * w + uu, 0)
        j = np.where(inb, member[nb], -1)
        ok = j >= 0
        diff = points[nb[ok]] - points[idx[ok]]
        if node_tolerance_m is None:
            tol2 = tolerance_m**2
        else:
            tol2 = np.maximum(node_tolerance_m[ok], node_tolerance_m[j[ok]]) ** 2
        close = np.einsum("ij,ij->i", diff, diff) <= tol2
        rows.append(np.flatnonzero(ok)[close])
        cols.append(j[ok][close])
    r = np.concatenate(rows) if rows else np.zeros(0, np.int64)
    c = np.concatenate(cols) if cols else np.zeros(0, np.int64)
    graph = coo_matrix((np.ones(len(r), dtype=np.int8), (r, c)), shape=(n, n))
    return connected_components(graph, directed=False)[1]


def grid_normals(
    points: np.ndarray, valid: np.ndarray, shape: tuple[int, int], idx: np.ndarray, k: int
) -> np.ndarray:
    """(len(idx), 3) unit surface normals at grid nodes idx from the cross product of
    the central differences k nodes apart along rows and columns (NaN where one of the
    four neighbours is missing). points : (h*w, 3) grid points; valid : (h*w,) bool."""
    h, w = shape
    v, u = np.divmod(idx, w)
    ok = (u >= k) & (u < w - k) & (v >= k) & (v < h - k)
    i = np.where(ok, idx, k * w + k)
    nb = [i + k, i - k, i + k * w, i - k * w]
    for j in nb:
        ok &= valid[j]
    a = np.take(points, nb[0], axis=0) - np.take(points, nb[1], axis=0)
    b = np.take(points, nb[2], axis=0) - np.take(points, nb[3], axis=0)
    n = np.cross(a, b)
    ln = np.linalg.norm(n, axis=1)
    ok &= ln > 1e-12
    out = np.full((len(idx), 3), np.nan)
    out[ok] = n[ok] / ln[ok, None]
    return out


def cluster_tolerance_m(
    depth_m: np.ndarray,
    floor_m: float,
    fx_px: float,
    spacing_px: float,
    k_sigma: float = 3.0,
) -> np.ndarray:
    """(n,) depth-adaptive cluster tolerance: max(floor_m, k sigma_z(z) + q(z) +
    2 s(z)), with sigma_z the Kinect axial noise, q(z) = z^2 / (8 b fx) the disparity
    step (as in the flying-pixel test) and s(z) = spacing_px z / fx the lateral
    distance of neighbouring samples. ~2 cm (the floor) up to ~1.2 m, ~5 cm at 2 m,
    ~10 cm at 3 m, where the Kinect's depth steps are 1.3 and 2.9 cm."""
    z = np.asarray(depth_m, dtype=np.float64)
    q = z * z / (KINECT_V1_DISPARITY_SUBPIXEL * KINECT_V1_BASELINE_M * fx_px)
    t = k_sigma * axial_sigma_m(z) + q + 2.0 * spacing_px * z / fx_px
    return np.maximum(floor_m, t)


def _order_clusters(
    labels: np.ndarray, min_points: int, max_points: int | None
) -> list[np.ndarray]:
    """Index arrays per label, largest first (ties: lowest first index), size-filtered."""
    if len(labels) == 0:
        return []
    counts = np.bincount(labels)
    firsts = np.full(len(counts), len(labels))
    np.minimum.at(firsts, labels, np.arange(len(labels)))
    order = np.lexsort((firsts, -counts))
    out = []
    sort_idx = np.argsort(labels, kind="stable")
    starts = np.concatenate([[0], np.cumsum(counts)])
    for lab in order:
        c = counts[lab]
        if c < min_points:
            break
        if max_points is not None and c > max_points:
            continue
        out.append(np.sort(sort_idx[starts[lab] : starts[lab + 1]]))
    return out


def _nearest_other(points, tol, owner, inside, tree, c, k, r_max) -> int:
    """The cluster (owner) of the nearest point of another cluster within the
    tolerance of a member of cluster `k` (members `c`), -1 when there is none.

    All members' ball neighbours at once; on equal distances the earlier member, and
    its earlier neighbour in the ball's order, wins (as a loop over the members that
    keeps a strictly smaller distance would)."""
    near = tree.query_ball_point(points[c], r_max)
    lens = np.fromiter(map(len, near), dtype=np.int64, count=len(near))
    nb = inside[np.fromiter(chain.from_iterable(near), dtype=np.int64, count=lens.sum())]
    a = np.repeat(c, lens)
    other = owner[nb] != k
    nb, a = nb[other], a[other]
    if len(nb) == 0:
        return -1
    d = np.linalg.norm(points[nb] - points[a], axis=1)
    ok = np.flatnonzero(d <= np.maximum(tol[a], tol[nb]))
    if len(ok) == 0:
        return -1
    return int(owner[nb[ok[np.argmin(d[ok])]]])


def attach_small_clusters(
    points: np.ndarray,
    clusters: list[np.ndarray],
    small: int,
    tolerance_m: float | np.ndarray,
) -> list[np.ndarray]:
    """Clusters with a small one (< `small` members) joined to the cluster it touches.

    The organised pass links only image-window neighbours, so a sliver that meets an
    object in 3-D across a few missing pixels (a chair-back edge behind a mixed-pixel
    seam) comes out as its own object on some frames and not on others. A small
    cluster whose nearest point of another cluster is within the cluster tolerance
    (`tolerance_m`: scalar, or per member of `points`; the larger of the two points)
    joins the nearest such cluster, as 3-D Euclidean clustering would join them.
    points : (m, 3) positions that `clusters` (index arrays into them) refer to.
    Returns the clusters, largest first (ties: lowest first index).
    """
    if len(clusters) < 2 or not any(len(c) < small for c in clusters):
        return clusters
    tol = np.broadcast_to(np.asarray(tolerance_m, dtype=np.float64), (len(points),))
    owner = -np.ones(len(points), dtype=np.int64)
    for k, c in enumerate(clusters):
        owner[c] = k
    members = [np.asarray(c) for c in clusters]
    inside = np.flatnonzero(owner >= 0)
    tree = cKDTree(points[inside])  # owners change below, positions do not
    r_max = float(tol[inside].max())
    for k in sorted(range(len(clusters)), key=lambda k: len(clusters[k])):
        c = members[k]
        if len(c) == 0 or len(c) >= small:
            continue
        to = _nearest_other(points, tol, owner, inside, tree, c, k, r_max)
        if to < 0:
            continue
        members[to] = np.sort(np.concatenate([members[to], c]))
        owner[c] = to
        members[k] = c[:0]
    out = [c for c in members if len(c)]
    return sorted(out, key=lambda c: (-len(c), int(c[0])))


# --------------------------------------------------------------------------- the chain
