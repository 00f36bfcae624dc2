"""Trim a piece's hull by planes that cut off space the camera saw empty.

A completed piece's hull is the convex hull of its visible points and of the points
the completion added in hidden space. Each added point lies where the camera could not
see, yet the hull between them can reach over seen-free space: the four legs of a
chair under its seat, completed backwards, span the gaps the camera looks through
between the legs; a box on the floor completed into its long shadow spans the floor
beside the shadow. Splitting (`thin_split`) cannot remove such volume when each side's
completion regrows it.

Here the hull is cut instead by half-spaces `n.x <= c` that keep every visible point
of the piece (with `keep_m` to spare) and remove Monte-Carlo samples of the hull that
are mostly seen-free:

- candidate normals: the hull's facet normals (cutting a facet back toward the visible
  points), and the direction from the visible points' centroid to the centroid of the
  seen-free samples;
- for each normal, the offset c >= max(n.visible) + keep_m maximising
  `free removed - cost * hidden removed` over the samples beyond it (one sort and a
  cumulative sum per normal);
- the best plane is kept when it removes at least `min_free_share` of the samples
  (seen-free ones) and the hidden (not seen-free) samples it removes are at most
  1 / cost of the free ones; the hull is rebuilt from the planes (the remaining
  samples stay uniform in the smaller hull), and the search repeats up to
  `max_planes` times.

Only seen-free samples can pay for a cut, and every hidden sample removed costs
`cost` of them: volume the camera could not see may be the object's hidden part, so
it is given up only where it is a thin skin of a mostly seen-free region. Every
visible point stays inside its hull.

When the seen-free volume lies between two hidden lobes (a wedge), no half-space
holding the visible points removes it. `cut_hull` then cuts the hull itself in two
(each side keeps the parent's volume there and its own visible points) and trims each
side; `lda_cut` places that cut between the seen-free and the hidden samples, and
`hull_kids` makes the two sides into `thin_split` children.

Measured (bench/real_frames.py, thin_split alone vs with hull cuts and trimming):
seen-free share per frame 0.147 -> 0.032 (synthetic dining), 0.141 -> 0.041 (its
static copy), 0.128 -> 0.095 (corridor with ceiling), 0.075 -> 0.069 (PCL), tabletop
coverage unchanged (dev seeds 1-12: full coverage min 0.9905, none below 99 %).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from .errors import ConfigError, DataError
from .freespace import FreeSpace
from .hullops import bounded_hull, polytope_from_planes
from .hulls import Hull


@dataclass(frozen=True)
class TrimParams:
    """When and how hulls are trimmed (lengths in metres)."""

    cost: float = 2.0
    """A hidden (not seen-free) sample removed costs this many seen-free ones."""
    min_free_share: float = 0.01
    """A plane must remove at least this share of the hull's samples, seen-free."""
    max_planes: int = 6
    """Most planes added to one hull."""
    keep_px: float = 1.25
    """Visible points are kept this many pixels (at the piece's depth) inside each
    cut, the silhouette a piece is widened by (`SegmentConfig.silhouette_px`)."""

    def __post_init__(self) -> None:
        if not self.cost >= 1.0:
            raise ConfigError(f"trim cost: must be >= 1, got {self.cost!r}")
        if not 0.0 < self.min_free_share < 1.0:
            raise ConfigError("trim min_free_share: must be in (0, 1)")
        if not isinstance(self.max_planes, int) or self.max_planes < 0:
            raise ConfigError("trim max_planes: must be an integer >= 0")
        if not self.keep_px >= 0.0:
            raise ConfigError("trim keep_px: must be >= 0")


def best_plane(
    visible: np.ndarray,
    normals: np.ndarray,
    samples: np.ndarray,
    free: np.ndarray,
    keep_m: float,
    cost: float,
    min_free: int = 1,
) -> tuple[np.ndarray, float, int, int] | None:
    """(normal, offset, free removed, hidden removed) of the best cut `n.x <= c` over
    the unit `normals` (k, 3): the one maximising `free removed - cost * hidden
    removed`, c at least max(n.visible) + keep_m; None when no cut removes at least
    `min_free` seen-free samples and more than it costs.

    Only the samples beyond a normal's c0 can be removed, so a normal with fewer than
    `min_free` free samples there is skipped without sorting."""
    if len(samples) == 0 or len(normals) == 0:
        return None
    c0 = (visible @ normals.T).max(axis=0) + keep_m  # (k,)
    s = samples @ normals.T  # (n, k)
    beyond = s > c0[None, :]
    n_free = np.count_nonzero(beyond & free[:, None], axis=0)
    best: tuple[float, int, float] | None = None  # (gain, normal, offset)
    for k in np.flatnonzero(n_free >= max(min_free, 1)):
        m = beyond[:, k]
        sk = s[m, k]
        order = np.argsort(-sk, kind="stable")
        ss = sk[order]
        gain = np.cumsum(np.where(free[m][order], 1.0, -cost))
        # a cut just below the j-th largest projection removes samples 0..j: it lies
        # midway to the next one (all beyond c0 here) or at c0 after the last, and
        # only between distinct projections (ties are cut together)
        nxt = np.append(ss[1:], c0[k])
        cj = np.maximum(0.5 * (ss + nxt), c0[k])
        ok = (ss > cj) & (ss > nxt)
        if not ok.any():
            continue
        g = np.where(ok, gain, -np.inf)
        j = int(np.argmax(g))
        if best is None or g[j] > best[0]:
            best = (float(g[j]), int(k), float(cj[j]))
    if best is None or best[0] <= 0:
        return None
    _, k, c = best
    removed = s[:, k] > c
    nf = int(np.count_nonzero(removed & free))
    if nf < min_free:
        return None
    return normals[k], c, nf, int(np.count_nonzero(removed & ~free))


def _candidates(h: Hull, visible: np.ndarray, x: np.ndarray, f: np.ndarray):
    """Unit normals to try: the hull's facets, both signs of the visible points'
    principal axes (a flat visible surface's normal cuts a completion grown off its
    face), and the direction from the visible points to the seen-free samples."""
    c = visible - visible.mean(axis=0)
    _, _, vt = np.linalg.svd(c[:: max(1, len(c) // 2000)], full_matrices=False)
    cands = [h.planes[:, :3], vt, -vt]
    if f.any():
        d = x[f].mean(axis=0) - visible.mean(axis=0)
        if np.linalg.norm(d) > 1e-9:
            cands.append(d[None, :])
        if np.count_nonzero(f) >= 4 and np.count_nonzero(~f) >= 4:
            cands.append(_lda(x[f], x[~f])[None, :])
            cands.append(_lda(x[f], np.vstack([x[~f], visible]))[None, :])
    n = np.vstack(cands)
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def _lda(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Fisher's discriminant direction from the points `b` toward the points `a`."""
    cov = np.cov(a, rowvar=False) + np.cov(b, rowvar=False)
    cov += np.eye(3) * (1e-9 + 1e-6 * np.trace(cov))
    return np.linalg.solve(cov, a.mean(axis=0) - b.mean(axis=0))


def clip_hull(h: Hull, planes: np.ndarray, vis: np.ndarray) -> Hull | None:
    """The hull of the polytope `planes @ [x, 1] <= 0` (h's planes and more) and of the
    points of `vis` outside it (raw positions h does not hold), named and labelled as
    `h`; None when `vis` has no point strictly inside or a visible point is lost."""
    inner = np.all(vis @ planes[:, :3].T + planes[:, 3] < -1e-9, axis=1)
    if not inner.any():
        return None
    try:
        verts = polytope_from_planes(planes, vis[inner].mean(axis=0))
        out = ~np.all(vis @ planes[:, :3].T + planes[:, 3] <= 0.0, axis=1)
        hh = bounded_hull(
            np.vstack([verts, vis[out]]),
            h.id,
            h.object,
            margin_m=0.0,
            max_vertices=int(h.meta.get("max_vertices", 64)),
            n_points=int(len(vis)),
            meta=dict(h.meta),
        )
    except DataError:
        return None
    if not np.all(hh.contains(vis, 1e-7)):
        return None  # a vertex cap or rounding lost a visible point
    return hh


def cut_hull(
    h: Hull,
    normal: np.ndarray,
    offset: float,
    vis: np.ndarray,
    side: np.ndarray,
    samples: np.ndarray,
    free: np.ndarray,
    pixel_m: float,
    params: TrimParams = TrimParams(),
) -> list[tuple[Hull, np.ndarray, np.ndarray]] | None:
    """The two sides of `h` cut by the plane `normal.x = offset` (no new completion:
    each side is the parent hull's own volume there), each trimmed (`trim_hull`)
    keeping its visible points `vis[side]` / `vis[~side]` (`side`: normal.x <= offset);
    with the parent's `samples` on that side. None when a side cannot be built."""
    n = np.asarray(normal, dtype=np.float64)
    below = samples @ n <= offset
    out = []
    for sgn, vs, sm in ((1.0, vis[side], below), (-1.0, vis[~side], ~below)):
        planes = np.vstack([h.planes, np.append(sgn * n, -sgn * offset)])
        hh = clip_hull(h, planes, vs)
        if hh is None:
            return None
        out.append(trim_hull(hh, vs, samples[sm], free[sm], pixel_m, params))
    return out


def trim_hull(
    h: Hull,
    visible: np.ndarray,
    samples: np.ndarray,
    free: np.ndarray,
    pixel_m: float,
    params: TrimParams = TrimParams(),
) -> tuple[Hull, np.ndarray, np.ndarray]:
    """(hull, samples, free) after up to `max_planes` trimming cuts (module docstring);
    `samples` (n, 3) uniform in `h` with their seen-free mask `free`, `visible` the
    points every cut keeps, `pixel_m` the size of a pixel at the piece's depth. The
    hull is returned unchanged (the same object) when no cut qualifies."""
    vis = np.asarray(visible, dtype=np.float64).reshape(-1, 3)
    x = np.asarray(samples, dtype=np.float64).reshape(-1, 3)
    f = np.asarray(free, dtype=bool)
    n0 = len(x)
    if n0 == 0 or len(vis) < 4 or not f.any():
        return h, x, f
    keep_m = params.keep_px * pixel_m
    planes = np.asarray(h.planes, dtype=np.float64)
    added = 0
    for _ in range(params.max_planes):
        min_free = int(np.ceil(params.min_free_share * n0))
        cands = _candidates(h, vis, x, f)
        cut = best_plane(vis, cands, x, f, keep_m, params.cost, min_free)
        if cut is None:
            break
        n, c, nf, nh = cut
        if nf < params.min_free_share * n0 or nh * params.cost > nf:
            break
        new = np.vstack([planes, np.append(n, -c)])
        hh = clip_hull(h, new, vis)
        if hh is None:
            break
        planes, h, added = new, dataclasses.replace(hh, n_points=h.n_points), added + 1
        keep = x @ n <= c
        x, f = x[keep], f[keep]
        if not f.any():
            break
    if added:
        h = dataclasses.replace(h, meta={**h.meta, "trim_planes": added})
    return h, x, f


def trim_pieces(
    labels: np.ndarray,
    hulls: list[Hull],
    hull_points: np.ndarray,
    points: np.ndarray,
    space: FreeSpace,
    seed: int,
    n_samples: int = 1200,
    min_free_volume_m3: float = 2e-4,
) -> list[Hull]:
    """Each hull trimmed by `thin_trim.trim_hull`, keeping its part's points (both the
    positions it was built from and the raw ones); samples seeded by `seed`."""
    from .thin_split import free_fraction

    rng = np.random.default_rng([seed, 1])
    cam = space.camera
    out = []
    for h in hulls:
        sel = labels == int(h.meta["part"])
        vis = np.vstack([hull_points[sel], points[sel]])
        frac, x, f = free_fraction(h, space, rng, n_samples)
        if frac * h.volume_m3 <= min_free_volume_m3 or len(vis) < 4:
            out.append(h)
            continue
        z = (vis - cam.center_world) @ cam.camera2world[:3, 2]
        hh, _, _ = trim_hull(h, vis, x, f, float(np.median(z)) / cam.fx)
        out.append(hh)
    return out


def hull_kids(sel, idx, side, h, x, f, pts, cut, space, rng, n_samples: int):
    """The children of a plane cut as the parent hull's two sides, each trimmed
    (`thin_trim.cut_hull`), their seen-free share measured afresh; None when a side
    cannot be built."""
    from .thin_split import free_fraction

    cam = space.camera
    z = (pts - cam.center_world) @ cam.camera2world[:3, 2]
    sides = cut_hull(h, cut[0], cut[1], pts, side, x, f, float(np.median(z)) / cam.fx)
    if sides is None:
        return None
    kids = []
    for s, (hh, _, _) in zip((side, ~side), sides, strict=True):
        m = np.zeros(len(sel), dtype=bool)
        m[idx[s]] = True
        fr, xx, ff = free_fraction(hh, space, rng, n_samples)
        kids.append((m, hh, fr, xx, ff))
    return kids


def lda_cut(
    pts: np.ndarray, samples: np.ndarray, free: np.ndarray, min_points: int
) -> tuple[np.ndarray, float] | None:
    """(normal, offset) of the plane best separating a hull's seen-free samples from
    its hidden ones: normal along Fisher's discriminant, offset where the fewest
    samples fall on the wrong side, with at least `min_points` of the visible points
    `pts` on either side; None when there is no such plane."""
    f = np.asarray(free, dtype=bool)
    if np.count_nonzero(f) < 4 or np.count_nonzero(~f) < 4 or len(pts) < 2 * min_points:
        return None
    w = _lda(samples[f], samples[~f])
    w = w / np.linalg.norm(w)
    s = samples @ w
    order = np.argsort(s, kind="stable")
    ss, ff = s[order], f[order]
    # threshold after sample j: hidden at or below it are right, free above it right
    right = np.cumsum(~ff) + (np.count_nonzero(ff) - np.cumsum(ff))
    t = 0.5 * (ss + np.append(ss[1:], ss[-1]))
    pv = np.sort(pts @ w)
    lo, hi = pv[min_points - 1], pv[len(pv) - min_points]  # both sides keep min_points
    ok = (t >= lo) & (t < hi) & (np.append(ss[1:], np.inf) > ss)
    if not ok.any():
        return None
    j = int(np.argmax(np.where(ok, right, -1)))
    return w, float(t[j])
