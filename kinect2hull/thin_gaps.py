"""Bottom-up partition of one piece's visible points at the gaps the camera saw
through (the slats of a chair back, the posts of a door frame, the boards of a shelf).

A plane cut cannot separate a comb in one step: every cut across the slats keeps a
piece of the rail, and cutting the rail off first gains little by itself. Here the
points are instead over-segmented into small cells (farthest-point seeds, nearest-seed
assignment), and adjacent cells are merged, cheapest first, while the convex hull of
the merged visible points stays at most half of `max_free_fraction` seen-free (Monte-Carlo
samples in the hull against the depth image, `thin_split.seen_free`). Two slats
joined only through their rail never merge with each other directly: their hull
would span the gap; the rail cells end up with whichever slat they merge with first.
Cells left under `min_points` join the neighbour whose union is cheapest, and while
more than `max_clusters` remain the cheapest union is made anyway.

Only the visible points are used (no completion), so this finds gaps in the seen
surface; bridging that the completion adds (a part completed under an occluder) is
left to the plane cuts of `thin_split`.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import ConvexHull, QhullError, cKDTree

from .freespace import FreeSpace


def _fps(pts: np.ndarray, m: int) -> np.ndarray:
    """Indices of m farthest-point samples (first: the point farthest from the mean)."""
    d = np.linalg.norm(pts - pts.mean(axis=0), axis=1)
    out = [int(np.argmax(d))]
    dist = np.linalg.norm(pts - pts[out[0]], axis=1)
    for _ in range(m - 1):
        i = int(np.argmax(dist))
        out.append(i)
        dist = np.minimum(dist, np.linalg.norm(pts - pts[i], axis=1))
    return np.array(out)


def hull_free_fraction(
    pts: np.ndarray, space: FreeSpace, rng: np.random.Generator, n: int
) -> float:
    """Seen-free share of the convex hull of `pts` (0 for a flat or tiny set)."""
    from .thin_split import seen_free

    if len(pts) < 5:
        return 0.0
    try:
        ch = ConvexHull(pts)
    except QhullError:
        return 0.0
    c = pts[ch.vertices].mean(axis=0)
    tri = pts[ch.simplices]
    a, b, d = tri[:, 0] - c, tri[:, 1] - c, tri[:, 2] - c
    vol = np.abs(np.einsum("ij,ij->i", a, np.cross(b, d)))
    if vol.sum() <= 0:
        return 0.0
    f = rng.choice(len(vol), size=n, p=vol / vol.sum())
    w = rng.dirichlet(np.ones(4), size=n)  # uniform in a tetrahedron
    x = c + w[:, 1:2] * a[f] + w[:, 2:3] * b[f] + w[:, 3:4] * d[f]
    return float(seen_free(space, x).mean())


def gap_partition(
    pts: np.ndarray,
    space: FreeSpace,
    rng: np.random.Generator,
    max_free_fraction: float,
    min_points: int,
    max_clusters: int = 8,
    n_cells: int = 64,
    n_sub: int = 1500,
    n_samples: int = 200,
) -> np.ndarray | None:
    """(n,) cluster label per point, or None when the points form one cluster.

    `n_cells` seeds over a subsample of `n_sub` points; cells adjacent through the
    subsample's 6-nearest-neighbour graph; merge test on `n_samples` samples. Beyond
    `max_clusters` clusters the cheapest union is made even when it is too free.
    """
    n = len(pts)
    if n < 2 * min_points:
        return None
    # the visible points' hull leaves out what completion adds (depth, growth), which
    # bridges too: the merge test is twice as strict as the pieces' own target
    merge_free = 0.5 * max_free_fraction
    sub_i = np.sort(rng.choice(n, min(n, n_sub), replace=False))
    sub = pts[sub_i]
    m = int(min(n_cells, max(2, n // max(min_points, 1))))
    seeds = sub[_fps(sub, m)]
    _, cell = cKDTree(seeds).query(sub, k=1)
    _, nb = cKDTree(sub).query(sub, k=7)
    a = np.repeat(cell, 6)
    b = cell[nb[:, 1:]].reshape(-1)
    pair = np.unique(np.sort(np.stack([a, b], axis=1)[a != b], axis=1), axis=0)
    members = {i: np.flatnonzero(cell == i) for i in range(m)}
    adj = {i: set() for i in range(m)}
    for i, j in pair:
        adj[int(i)].add(int(j))
        adj[int(j)].add(int(i))
    cost: dict[tuple[int, int], float] = {}

    def pair_cost(i: int, j: int) -> float:
        key = (min(i, j), max(i, j))
        if key not in cost:
            q = sub[np.concatenate([members[i], members[j]])]
            cost[key] = hull_free_fraction(q, space, rng, n_samples)
        return cost[key]

    while True:
        cands = [(pair_cost(i, j), i, j) for i in adj for j in adj[i] if i < j]
        if not cands:
            break
        c, i, j = min(cands)
        small = [k for k in members if len(members[k]) * n < min_points * len(sub)]
        if c > merge_free and len(members) > max_clusters:
            small = small or [i]  # too many clusters: the cheapest union anyway
        if c > merge_free:
            if not small:
                break
            k = small[0]  # a cell too small to stand alone: its cheapest neighbour
            if not adj[k]:
                break
            i, j = k, min(adj[k], key=lambda o: pair_cost(k, o))
        # merge j into i
        members[i] = np.concatenate([members[i], members.pop(j)])
        for o in adj.pop(j):
            if o != i:
                adj[o].discard(j)
                adj[o].add(i)
                adj[i].add(o)
        adj[i].discard(j)
        for key in [key for key in cost if i in key or j in key]:
            del cost[key]
    if len(members) < 2:
        return None
    lab_sub = np.empty(len(sub), dtype=np.int64)
    for r, k in enumerate(sorted(members)):
        lab_sub[members[k]] = r
    _, near = cKDTree(sub).query(pts, k=1)
    return lab_sub[near]
