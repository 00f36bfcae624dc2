"""The plane cuts `thin_split` tries on a piece: candidate planes through its visible
points, each scored before anything is completed again.

Candidate normals are the support normal (up), the horizontal directions across and
along the view and the points' principal axis; candidate offsets the widest gap in the
points' projection (a slat gap) and the median, each leaving `min_points` on either
side. A cut is scored by the parent hull's seen-free samples still inside the hull of
either side (its visible points and the parent hull's vertices on its side): the free
volume the cut would leave. A side's hull lies in its half-space, so it is tested only
on the samples on its side, and a candidate is dropped as soon as its first side
leaves as many as the best so far.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from scipy.spatial import QhullError

from .hullops import cross3
from .qhull_direct import hull_equations_volume_area, hull_vertex_index

if TYPE_CHECKING:
    from .thin_split import ThinSplitParams


def _halfspaces(pts: np.ndarray) -> np.ndarray | None:
    """(m, 4) outward facet planes of the hull of `pts`, None when flat or too few.

    Qhull joggles the input here ("QJ": each coordinate moved by ~1e-11 of the
    points' extent, deterministically; all facets simplicial, no merging), a third
    cheaper than the default precision handling on these surface point sets. The
    planes only decide which samples lie inside (1e-9 m tolerance), and no sample
    came within 1e-7 m of that bound on TUM desk, NYU dining 2 and synth dining
    (212818 tests, every answer the same as the unjoggled hull's). A set qhull
    would reject as flat is joggled into a sliver instead: a hull thinner than the
    tolerance on average (volume <= 1e-9 * area) counts as flat.
    """
    if len(pts) < 5:
        return None
    try:
        eq, volume, area = hull_equations_volume_area(pts, b"QJ")
    except QhullError:
        return None
    if not volume > _FLAT_M * area:
        return None
    return eq


_FLAT_M = 1e-9
"""Mean thickness (volume / area) under which a joggled hull is the flat set it came
from (the facet tolerance of `_inside`)."""


def _inside(eq: np.ndarray | None, x: np.ndarray) -> np.ndarray:
    if eq is None:
        return np.zeros(len(x), dtype=bool)
    return np.all(x @ eq[:, :3].T + eq[:, 3] <= 1e-9, axis=1)


def _axes(pts: np.ndarray, up: np.ndarray, view: np.ndarray) -> list[np.ndarray]:
    """Candidate cut normals: up, across and along the (horizontal) view, the points'
    principal axis; without near-duplicates."""
    flat = view - (view @ up) * up
    cands = [up]
    if np.linalg.norm(flat) > 1e-6:
        flat = flat / np.linalg.norm(flat)
        cands += [cross3(up, flat), flat]
    c = pts - pts.mean(axis=0)
    _, _, vt = np.linalg.svd(c[:: max(1, len(c) // 2000)], full_matrices=False)
    cands.append(vt[0])
    out: list[np.ndarray] = []
    for a in cands:
        a = a / np.linalg.norm(a)
        if all(abs(float(a @ b)) < 0.97 for b in out):
            out.append(a)
    return out


def _offsets(s: np.ndarray, min_points: int) -> list[float]:
    """Cut offsets along one axis: the widest gap between the points' projections (a
    slat gap) and the median, each leaving at least `min_points` on either side."""
    n = len(s)
    if n < 2 * min_points + 1:
        return []
    ss = np.sort(s)
    lo, hi = min_points - 1, n - min_points  # gaps between ss[i] and ss[i + 1]
    i = int(np.argmax(np.diff(ss[lo : hi + 1])))
    return [0.5 * (ss[lo + i] + ss[lo + i + 1]), float(ss[n // 2])]


def _score_points(q: np.ndarray, k: int, rng: np.random.Generator) -> np.ndarray:
    """At most k of the points plus their hull vertices (the same hull)."""
    if len(q) <= k:
        return q
    try:
        hv = q[hull_vertex_index(q)]
    except QhullError:
        hv = q[:0]
    return np.vstack([q[np.sort(rng.choice(len(q), k, replace=False))], hv])


def best_cut(
    pts: np.ndarray,
    vertices: np.ndarray,
    free_samples: np.ndarray,
    up: np.ndarray,
    view: np.ndarray,
    p: ThinSplitParams,
    rng: np.random.Generator,
) -> tuple[np.ndarray, float, int] | None:
    """(normal, offset, free samples left) of the cut of a piece's visible points `pts`
    leaving the fewest of the parent hull's seen-free samples `free_samples` inside
    the two sides' hulls (each side: its points and the parent hull's `vertices` on its
    side); None when no cut leaves both sides `min_points`."""
    best = None
    sub = _score_points(pts, p.score_points, rng)  # the sides: subsets of these
    for a in _axes(pts, up, view):
        s = sub @ a
        sv = vertices @ a
        fa = free_samples @ a
        for c in _offsets(pts @ a, p.min_points):
            left = _left(sub, vertices, free_samples, s <= c, sv <= c, fa, c,
                         None if best is None else best[2])  # fmt: skip
            if left is not None and (best is None or left < best[2]):
                best = (a, float(c), left)
    return best


def _left(sub, vertices, free, side, vside, fa, c, bound):
    """Free samples inside the two sides' hulls of the cut `a.x <= c` (`fa` = a.x of
    the samples), or None once they reach `bound` (the cut cannot win).

    Each side's hull lies in its half-space, so it can only hold the samples on its
    side (within `_SIDE_SLACK_M` of the plane for the 1e-9 facet tolerance); the side
    holding more samples is hulled first, so a losing cut is usually dropped before its
    second hull is built.
    """
    if bound is not None and bound <= 0:
        return None
    near = (fa <= c + _SIDE_SLACK_M, fa > c - _SIDE_SLACK_M)
    order = (0, 1) if np.count_nonzero(near[0]) >= np.count_nonzero(near[1]) else (1, 0)
    covered = np.zeros(len(free), dtype=bool)
    for j in order:
        m = near[j]
        if not m.any():
            continue
        ps = sub[side] if j == 0 else sub[~side]
        vs = vertices[vside] if j == 0 else vertices[~vside]
        idx = np.flatnonzero(m & ~covered)
        if len(idx):
            covered[idx] = _inside(_halfspaces(np.vstack([ps, vs])), free[idx])
        if bound is not None and np.count_nonzero(covered) >= bound:
            return None
    return int(np.count_nonzero(covered))


_SIDE_SLACK_M = 1e-6
"""Samples this close past a cut plane are still tested against that side's hull
(a hull's facet tolerance is 1e-9; this leaves room for sharp vertices)."""
