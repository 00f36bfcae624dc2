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

- candidate normals (`trim_candidates.cut_normals`): the hull's facet normals (cutting
  a facet back toward the visible points), the visible points' principal axes, the
  planes through the camera centre along their silhouette (the sides of their own
  shadow cone), the direction from their centroid to the seen-free samples' and
  discriminants of the seen-free samples against the hidden ones;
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
holding the visible points removes it: `hull_cuts.py` then cuts the hull itself in two
and trims each side with `trim_cuts`.

Measured (bench/real_frames.py, thin_split alone vs with hull cuts and trimming):
seen-free share per frame 0.147 -> 0.032 (synthetic dining), 0.141 -> 0.041 (its
static copy), 0.128 -> 0.095 (corridor with ceiling), 0.075 -> 0.069 (PCL), tabletop
coverage unchanged (dev seeds 1-12: full coverage min 0.9905, none below 99 %).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from numba import njit

from .errors import ConfigError, DataError
from .freespace import FreeSpace
from .hullops import bounded_hull, polytope_from_planes
from .hulls import Hull
from .trim_candidates import VisiblePoints, cut_normals


@dataclass(frozen=True)
class TrimParams:
    """When and how hulls are trimmed (lengths in metres)."""

    cost: float = 2.0
    """A hidden (not seen-free) sample removed costs this many seen-free ones."""
    min_free_share: float = 0.01
    """A plane must remove at least this share of the hull's samples, seen-free."""
    max_planes: int = 6
    """Most planes added to one hull."""
    silhouette: bool = True
    """Also try the planes through the camera centre along the visible points'
    silhouette (`silhouette_normals`)."""
    keep_px: float = 1.25
    """Visible points are kept this many pixels (at the piece's depth) inside each
    cut, the silhouette a piece is widened by (`SegmentConfig.silhouette_px`)."""
    max_away: float = 1.0
    """Only cuts whose outward normal n has n . d <= max_away, d the unit direction
    from the camera to the visible points' mean (1.0: any cut). Near 0, no cut faces
    away from the camera: a plane through the camera along the silhouette (n . d =
    0) or one facing it may cut, one behind the visible surface may not, so no trim
    reaches into the piece's own shadow, where its hidden back is (a back-facing
    trim removes a sliver of it too thin for any Monte-Carlo sample to be found
    hidden in)."""

    def __post_init__(self) -> None:
        if not self.cost >= 1.0:
            raise ConfigError(f"trim cost: must be >= 1, got {self.cost!r}")
        if not 0.0 < self.min_free_share < 1.0:
            raise ConfigError("trim min_free_share: must be in (0, 1)")
        if not isinstance(self.max_planes, int) or self.max_planes < 0:
            raise ConfigError("trim max_planes: must be an integer >= 0")
        if not self.keep_px >= 0.0:
            raise ConfigError("trim keep_px: must be >= 0")
        if not -1.0 <= self.max_away <= 1.0:
            raise ConfigError("trim max_away: must be in [-1, 1]")


def best_plane(
    visible: np.ndarray,
    normals: np.ndarray,
    samples: np.ndarray,
    free: np.ndarray,
    keep_m: float,
    cost: float,
    min_free: int = 1,
    compiled: bool = True,
) -> tuple[np.ndarray, float, int, int] | None:
    """(normal, offset, free removed, hidden removed) of the best cut `n.x <= c` over
    the unit `normals` (k, 3): the one maximising `free removed - cost * hidden
    removed`, c at least max(n.visible) + keep_m; None when no cut removes at least
    `min_free` seen-free samples and more than it costs.

    A normal's gain is at most its free samples beyond c0, so the normals are scanned
    most promising first and the scan stops at one that cannot beat the best so far
    (ties: the lower index wins). `compiled` runs the scan in `_scan_kernel` (numba),
    else in numpy (`_scan_numpy`, the reference the tests compare it with)."""
    if len(samples) == 0 or len(normals) == 0:
        return None
    c0 = (visible @ normals.T).max(axis=0) + keep_m  # (k,)
    s = samples @ normals.T  # (n, k)
    n_free = np.count_nonzero((s > c0[None, :]) & free[:, None], axis=0)
    cand = np.flatnonzero(n_free >= max(min_free, 1))
    order = cand[np.argsort(-n_free[cand], kind="stable")]
    scan = _scan_kernel if compiled else _scan_numpy
    g, k, c = scan(s, free, c0, float(cost), n_free, order)
    if k < 0 or g <= 0:
        return None
    removed = s[:, k] > c
    nf = int(np.count_nonzero(removed & free))
    if nf < min_free:
        return None
    return normals[k], float(c), nf, int(np.count_nonzero(removed & ~free))


def _scan_numpy(s, free, c0, cost, n_free, order):
    """(gain, normal index, offset) of the best cut over the normals `order`; index -1
    when none."""
    best_g, best_k, best_c = -np.inf, -1, 0.0
    for k in order:
        if best_k >= 0 and (n_free[k] < best_g or (n_free[k] == best_g and k > best_k)):
            break
        m = s[:, k] > c0[k]
        sk = s[m, k]
        o = np.argsort(-sk, kind="stable")
        ss = sk[o]
        fo = free[m][o]
        gain = np.cumsum(fo) - cost * np.cumsum(~fo)  # (counts: exact for any cost)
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
        if best_k < 0 or g[j] > best_g or (g[j] == best_g and k < best_k):
            best_g, best_k, best_c = float(g[j]), int(k), float(cj[j])
    return best_g, best_k, best_c


_SCAN_BUCKETS = 64
"""Buckets per normal of `_scan_kernel`'s first pass (an upper bound on its gain)."""


@njit(cache=True)
def _scan_kernel(s, free, c0, cost, n_free, order):  # pragma: no cover - compiled
    """`_scan_numpy`, compiled: the same cut, the same ties, found with less sorting.

    A first pass bounds each normal's gain without sorting: its projections beyond c0
    go to `_SCAN_BUCKETS` equal buckets (monotone in the projection), and a cut whose
    lowest removed sample lies in bucket b removes at most the free samples of buckets
    >= b and at least the hidden ones of buckets > b. The normals are then searched
    exactly (free and hidden projections sorted apart and merged from the top) in
    decreasing bound, until a bound cannot beat the best gain (ties: lower index).
    Within a normal the walk stops once the free samples left cannot lift the gain
    above its best so far. (`n_free`, the numpy scan's bound, is not needed here.)
    """
    n = s.shape[0]
    nb = _SCAN_BUCKETS
    m = len(order)
    bound = np.empty(m)
    cf = np.zeros(nb, dtype=np.int64)
    ch = np.zeros(nb, dtype=np.int64)
    for q in range(m):
        k = order[q]
        c = c0[k]
        top = c
        for i in range(n):
            if s[i, k] > top:
                top = s[i, k]
        cf[:] = 0
        ch[:] = 0
        scale = nb / (top - c) if top > c else 0.0
        for i in range(n):
            v = s[i, k]
            if v > c:
                b = min(int((v - c) * scale), nb - 1)
                if free[i]:
                    cf[b] += 1
                else:
                    ch[b] += 1
        bb = -np.inf
        nf = 0
        nh = 0
        for b in range(nb - 1, -1, -1):
            nf += cf[b]
            bb = max(bb, nf - cost * nh)  # free in buckets >= b, hidden in > b
            nh += ch[b]
        bound[q] = bb
    best_g, best_k, best_c = -np.inf, -1, 0.0
    vf = np.empty(n)
    vh = np.empty(n)
    for q in np.argsort(-bound, kind="mergesort"):
        k = order[q]
        if best_k >= 0 and bound[q] < best_g:
            break
        if best_k >= 0 and bound[q] == best_g and k > best_k:
            continue
        c = c0[k]
        mf = 0
        mh = 0
        for i in range(n):
            v = s[i, k]
            if v > c:
                if free[i]:
                    vf[mf] = v
                    mf += 1
                else:
                    vh[mh] = v
                    mh += 1
        a = np.sort(vf[:mf])
        b = np.sort(vh[:mh])
        i, j = mf - 1, mh - 1
        nf = 0
        nh = 0
        kg, kc, found = -np.inf, 0.0, False
        while i >= 0 or j >= 0:
            # the next distinct projection from the top, all its samples together
            v = a[i] if j < 0 or (i >= 0 and a[i] >= b[j]) else b[j]
            while i >= 0 and a[i] == v:
                nf += 1
                i -= 1
            while j >= 0 and b[j] == v:
                nh += 1
                j -= 1
            if i >= 0 and (j < 0 or a[i] >= b[j]):
                nxt = a[i]
            elif j >= 0:
                nxt = b[j]
            else:
                nxt = c
            g = nf - cost * nh
            cj = max(0.5 * (v + nxt), c)
            if v > cj and v > nxt and (not found or g > kg):
                kg, kc, found = g, cj, True
            if found and nf + (i + 1) - cost * nh <= kg:
                break  # even every free sample left would not beat kg
        if found and (best_k < 0 or kg > best_g or (kg == best_g and k < best_k)):
            best_g, best_k, best_c = kg, k, kc
    return best_g, best_k, best_c


def clip_hull(h: Hull, planes: np.ndarray, vis: np.ndarray) -> Hull | None:
    """The hull of the polytope `planes @ [x, 1] <= 0` (h's planes and more) and of the
    points of `vis` outside it (raw positions h does not hold), named and labelled as
    `h`; None when `vis` has no point strictly inside or a visible point is lost."""
    dist = vis @ planes[:, :3].T + planes[:, 3]
    inner = np.all(dist < -1e-9, axis=1)
    if not inner.any():
        return None
    try:
        verts = polytope_from_planes(planes, vis[inner].mean(axis=0))
        out = ~np.all(dist <= 0.0, axis=1)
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


def trim_cuts(
    planes: np.ndarray,
    vis: np.ndarray,
    samples: np.ndarray,
    free: np.ndarray,
    pixel_m: float,
    params: TrimParams = TrimParams(),
    eye: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(cuts (m, 4), samples, free) of the trimming of the polytope `planes` (module
    docstring), decided on the samples alone: each cut removes its samples, and the
    candidate facets are `planes` and the cuts so far (one that is no longer a facet
    has no sample beyond it, or is a cut like any other)."""
    x, f = samples, free
    n0 = len(x)
    cuts = np.zeros((0, 4))
    min_free = max(int(np.ceil(params.min_free_share * n0)), 1)
    if n0 == 0 or len(vis) < 4 or np.count_nonzero(f) < min_free:
        return cuts, x, f  # (no cut can remove min_free seen-free samples)
    keep_m = params.keep_px * pixel_m
    v = VisiblePoints(vis, eye if params.silhouette else None)
    away = None
    if params.max_away < 1.0 and eye is not None:
        away = v.mean - np.asarray(eye, dtype=np.float64)
        away = away / max(float(np.linalg.norm(away)), 1e-12)
    for _ in range(params.max_planes):
        cands = cut_normals(np.vstack([planes, cuts]), v, x, f, keep_m)
        if away is not None:  # no cut behind the visible surface (`max_away`)
            cands = cands[cands @ away <= params.max_away]
            if len(cands) == 0:
                break
        cut = best_plane(v.extreme, cands, x, f, keep_m, params.cost, min_free)
        if cut is None:
            break
        n, c, nf, nh = cut
        if nf < min_free or nh * params.cost > nf:
            break
        cuts = np.vstack([cuts, np.append(n, -c)])
        keep = x @ n <= c
        x, f = x[keep], f[keep]
        if np.count_nonzero(f) < min_free:
            break
    return cuts, x, f


def replace_meta(h: Hull, **kw) -> Hull:
    return dataclasses.replace(h, meta={**h.meta, **kw})


def trim_hull(
    h: Hull,
    visible: np.ndarray,
    samples: np.ndarray,
    free: np.ndarray,
    pixel_m: float,
    params: TrimParams = TrimParams(),
    eye: np.ndarray | None = None,
) -> tuple[Hull, np.ndarray, np.ndarray]:
    """(hull, samples, free) after up to `max_planes` trimming cuts (`trim_cuts`);
    `samples` (n, 3) uniform in `h` with their seen-free mask `free`, `visible` the
    points every cut keeps, `pixel_m` the size of a pixel at the piece's depth. The
    hull is returned unchanged (the same object) when no cut qualifies."""
    vis = np.asarray(visible, dtype=np.float64).reshape(-1, 3)
    x = np.asarray(samples, dtype=np.float64).reshape(-1, 3)
    f = np.asarray(free, dtype=bool)
    planes = np.asarray(h.planes, dtype=np.float64)
    cuts, xs, fs = trim_cuts(planes, vis, x, f, pixel_m, params, eye)
    if len(cuts) == 0:
        return h, x, f
    hh = clip_hull(h, np.vstack([planes, cuts]), vis)
    if hh is None:
        return h, x, f
    hh = dataclasses.replace(hh, n_points=h.n_points)
    return replace_meta(hh, trim_planes=len(cuts)), xs, fs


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
    from .hull_samples import free_fraction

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
        px = float(np.median(z)) / cam.fx
        hh, _, _ = trim_hull(h, vis, x, f, px, eye=cam.center_world)
        out.append(hh)
    return out
