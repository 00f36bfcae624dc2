"""Concave-but-thin structures: split convex pieces that bridge seen-free space.

A convex piece of a slatted chair back, an open shelf or a door frame spans the gaps
the camera looks through, and a completed part whose hidden volume is L-shaped (a
chair back above a table, completed under the table top) has a hull reaching over the
seen table top. Both put hull volume where the depth image shows nothing.

After a part's hull is built, its *seen-free fraction* is measured: the share of
`n_samples` uniform samples inside the hull (seeded, so deterministic) in front of the
measured depth at their pixel by more than the noise band
`tol_m + tol_sigma * sigma_z(z)` (the free-space test of `freespace.FreeSpace`, on the
unfiltered depth image, so narrow gaps count as the benchmark counts them). While it
exceeds `max_free_fraction` (and the piece's free volume is not negligible) the part's
points are split in two by a plane:

- the candidate cuts (`split_cuts.py`): normals up, across and along the view and
  along the part points' principal axis, offsets at the widest gap of the points'
  projection (a slat gap) and at the median; each scored without completing anything
  by the parent hull's seen-free samples still inside the hull of either side (its
  visible points and the parent hull's vertices on its side): the free volume the cut
  leaves; the candidate leaving the least wins;
- the two sides are completed and hulled again (`build`, the caller's own hull
  builder), and the split is kept only when the children's seen-free volume is at most
  `1 - min_gain` of the parent's; pieces recurse until small enough, below
  `min_points`, or at `max_pieces` per part;
- when that fails (or no cut is predicted to gain), the children are instead the
  parent hull's own two sides, each trimmed back from seen-free space
  (`hull_cuts.hull_kids`), for that cut or for the plane separating the hull's
  seen-free samples from its hidden ones (`hull_cuts.lda_cut`): a completion that
  bridges seen-free space between its hidden lobes (a chair back completed under a
  table) is regrown by every re-completion, but its own sides can be trimmed.

Optionally (`small_free_fraction`, off by default) pieces too small in seen-free
volume for these rules are cut as well, by hull cuts only, in objects mostly seen free.

Each final piece is trimmed as well (`thin_trim.trim_pieces`).

Every visible point stays in exactly one piece and each piece's hull is built from
its own points, so every observed point stays covered; hidden true surface between the
two sides can be lost (on the random tabletops 2 of 43 objects fell below 99 % surface
coverage, while the median seen-free share went 0.17 -> 0.15: bench/segment.py).
Parts are relabelled afterwards in the caller's order (centroid height, then size).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .errors import ConfigError, DataError
from .freespace import FreeSpace
from .hull_samples import free_fraction, sample_hull, seen_free  # noqa: F401 (re-export)
from .hulls import Hull
from .split_cuts import best_cut


@dataclass(frozen=True)
class ThinSplitParams:
    """When and how far pieces are split (lengths in metres, volumes in m^3)."""

    max_free_fraction: float = 0.04
    """A piece whose hull is more than this share seen-free is split..."""
    object_free_fraction: float = 0.03
    """...while its object's hulls together are more than this share seen-free
    (largest seen-free volume first), so a piece of an object that is fine as a whole
    costs nothing."""
    min_free_volume_m3: float = 2e-4
    """...unless its seen-free volume is below this (0.2 l, a 6 cm cube: small clutter
    whose few seen-free cm^3 are mostly noise and silhouette rounding)."""
    small_free_fraction: float = 0.04
    """A piece under `min_free_volume_m3` is still cut when its hull is more than this
    share seen-free and its seen-free volume above `small_free_volume_m3`, but only
    while its object's hulls together are more than this share seen-free too, and
    only by hull cuts (`hull_cut`: its own two sides, trimmed, no new completion: the
    cheap cut, which keeps the hidden volume the completion found). Meant for small
    jugs, handles, cups (PCL milk/bottles: 0.5-0.6 l hulls 15-28 % seen-free) and
    tabletop objects, whose seen-free volume is a few cm^3 to 0.2 l. 1.0 turns it off.
    Measured (rule off -> on, with the defaults below; `bench/real_frames.py`,
    `bench/layout_misses.py`): PCL 0.0625 -> 0.0503, the 13 frames' seen-free
    volume 0.165 -> 0.162 m^3, dining seeds 14-24 0.136 -> 0.135; random tabletops
    1-24 + 301-316 / 341-404 / 201-206 + 317-340 / 405-436 seen-free median
    0.219 / 0.215 / 0.187 / 0.218 -> 0.217 / 0.200 / 0.182 / 0.202, the same objects
    under 99 % coverage (8 / 16 / 10 / 2); median CPU per real frame +7 % (more
    pieces: TUM desk 105 -> 140 hulls). The sampling alone (`sample_seed`) moves
    PCL by about +-0.005. History: at 0.08 with the plain trims (cost 2, 1.25 px)
    two tabletop objects fell under 99 % (311's cylinder 0.972, 331's bottle 0.974),
    at 0.04 two more (7's bottle, 307's cylinder), and with back-facing trims 357's
    and 378's bottles: the trims of the two sides cut hidden surface, hence
    `small_cut_cost`, `small_cut_keep_px` and `small_cut_max_away`."""
    small_free_volume_m3: float = 5e-6
    """...and above this seen-free volume (5 cm^3; 2e-5 was measured once, at cost 10
    and 1.25 px: PCL 0.0497 against 0.0493, tabletops 1-24 + 301-316 median 0.209
    against 0.206)."""
    small_cut_cost: float = 10.0
    """Trim cost (`thin_trim.TrimParams.cost`, 2 for other trims) of the sides of a
    small piece's hull cut: a hidden sample they trim away costs ten seen-free
    ones..."""
    small_cut_keep_px: float = 1.5
    """...how far (pixels) their trims keep the visible points inside
    (`thin_trim.TrimParams.keep_px`, 1.25 for other trims)..."""
    small_cut_max_away: float = 0.05
    """...and no trim of theirs faces away from the camera (`TrimParams.max_away`):
    none cuts into the piece's own shadow. With back-facing trims allowed, random
    tabletops 341-404 lost two bottles' hidden backs (357's 0.987, 378's 0.988
    covered: slivers too thin for a sample to be found hidden in, whatever the cost)
    and PCL milk/bottles reached 0.049; without, no object is under 99 % that is
    not so with the rule off, and PCL is 0.056. The cost (10, against 2: 7's bottle
    0.986, 307's cylinder 0.985 on seeds 1-24 + 301-316) and the 1.5 px (against
    1.25: 357's bottle at the silhouette) were chosen on those cases, before the
    back-facing limit."""
    small_cut_min_points: int = 30
    """Visible points each side of a small piece's hull cut keeps (not
    `hull_cut_min_points`): with 8, random tabletop 24's bottle lost hidden surface
    (coverage 1.000 -> 0.962), with 16 random 8's (1.000 -> 0.990); PCL seen-free
    0.051 with 30, 0.0496 with 16, 0.049 with 8."""
    min_points: int = 30
    """No piece is completed again from fewer visible points..."""
    hull_cut_min_points: int = 8
    """...and no side of a hull cut (`hull_cut`: the parent's own volume, no new
    completion, so a side needs its points only to be labelled and hulled) has
    fewer."""
    max_pieces: int = 8
    """Most pieces one part becomes."""
    n_samples: int = 1200
    """Monte-Carlo samples per hull for the seen-free fraction."""
    min_gain: float = 0.2
    """A split must remove at least this share of the parent's seen-free volume."""
    min_predicted_gain: float = 0.2
    """...and its cut, scored before any completion, at least this share of the
    parent's seen-free samples (else the two completions are not even tried): the
    gain a split must show, so no cut that could pass is skipped. (0.35 skipped the
    cut that splits the TUM desk frame ...165's monitor, predicted 0.337: seen-free
    0.060 -> 0.047; over the real frames and dining seeds 11-20 mean 0.0440 -> 0.0411
    and 0.0348 -> 0.0334, CPU +3 %.)"""
    score_points: int = 300
    """Visible points (plus their hull vertices) used to score a cut."""
    gap_partition: bool = False
    """Before the plane cuts, try the bottom-up partition at the gaps of each part's
    visible surface (`thin_gaps`: combs, slatted backs) once. Off by default: on
    the real frames it gained nothing (NYU dining 0.041 -> 0.041) at 2-4x the CPU of
    the plane cuts; on a rendered comb of slats 0.28 -> 0.22 (the completion of each
    slat alone is already ~20 % seen-free there)."""
    cover_raw: bool = True
    """Grow each hull over its own raw points outside it (`cover_points`)."""
    hull_cut: bool = True
    """A plane cut first tries the parent hull's own two sides, each trimmed
    (`hull_cuts.cut_hull`: no new completion, so hidden volume is neither regrown nor
    lost); only when they gain too little are the two sides completed again."""
    trim: bool = True
    """Cut each final piece's hull back from seen-free space by planes that keep its
    visible points (`thin_trim`)."""
    sample_seed: int = 0
    """The Monte-Carlo samples are seeded by the object index and this (0: the
    object index alone). Another value draws another realisation of every sample,
    so `bench/real_frames.py --thin-split sample_seed=K` shows how far the figures
    move with the sampling alone."""

    def __post_init__(self) -> None:
        for name in ("max_free_fraction", "object_free_fraction"):
            if not 0.0 <= getattr(self, name) < 1.0:
                raise ConfigError(f"thin split {name}: must be in [0, 1)")
        if not (0.0 < self.min_gain < 1.0 and 0.0 < self.min_predicted_gain < 1.0):
            raise ConfigError(
                "thin split min_gain, min_predicted_gain: must be in (0, 1)"
            )
        for name in (
            "min_points", "hull_cut_min_points", "small_cut_min_points",
            "max_pieces", "n_samples", "score_points",
        ):  # fmt: skip
            v = getattr(self, name)
            if not isinstance(v, (int, np.integer)) or isinstance(v, bool) or v < 1:
                raise ConfigError(
                    f"thin split {name}: must be a positive integer, got {v!r}"
                )
        if not 0.0 <= self.small_free_fraction <= 1.0:
            raise ConfigError("thin split small_free_fraction: must be in [0, 1]")
        for name in ("min_free_volume_m3", "small_free_volume_m3"):
            if getattr(self, name) < 0:
                raise ConfigError(f"thin split {name}: must be >= 0")
        s = self.sample_seed
        if not isinstance(s, (int, np.integer)) or isinstance(s, bool) or s < 0:
            raise ConfigError(
                f"thin split sample_seed: must be an integer >= 0, got {s!r}"
            )
        try:
            self.small_trim  # noqa: B018 (checks the small_cut_* trim fields)
        except ConfigError as exc:
            raise ConfigError(f"thin split small_cut_*: {exc}") from None

    @property
    def small_trim(self):
        """The `thin_trim.TrimParams` of a small piece's hull-cut sides."""
        from .thin_trim import TrimParams

        return TrimParams(
            cost=self.small_cut_cost,
            keep_px=self.small_cut_keep_px,
            max_away=self.small_cut_max_away,
        )


Build = Callable[[np.ndarray, int], Hull]
"""build(selection (n,) bool over the object's points, part index k) -> Hull."""


def split_thin_parts(
    labels: np.ndarray,
    hulls: list[Hull],
    points: np.ndarray,
    build: Build,
    space: FreeSpace,
    up: np.ndarray,
    seed: int,
    params: ThinSplitParams = ThinSplitParams(),
    order: Callable[[np.ndarray], np.ndarray] | None = None,
    max_total: int = -1,
) -> tuple[np.ndarray, list[Hull]]:
    """Split one object's pieces whose hulls bridge seen-free space (module docstring).

    labels : (n,) part index k of each of the object's points (-1: in no hull).
    hulls : the object's hulls, `meta["part"]` = k, ids "obj{o}-p{k}".
    points : (n, 3) world positions the hulls are built from (for the cuts).
    build : the caller's hull builder for a selection of the object's points.
    space : the frame's seen-free space. up : (3,) unit support normal (world z).
    seed : seeds the Monte-Carlo samples (deterministic per object).
    order : maps raw labels to the caller's ordered part indices (identity if None).
    max_total : most pieces of the object (-1: no cap; `SegmentConfig.max_parts`).
    Returns (labels, hulls): relabelled when a piece was split, hulls renamed to match
    (meta "thin_split": pieces the part became, "thin_split_free": the part's seen-free
    fraction before).
    """
    rng = np.random.default_rng(seed)
    pts_all = np.asarray(points, dtype=np.float64)
    eye = space.camera.camera2world[:3, 3]
    raw = np.asarray(labels, dtype=np.int64).copy()
    # per piece: [part k, selection, hull, fraction, samples, free, open, gaps next]
    # (open: _BIG, _SMALL or 0, `_needs_split`)
    # (the gap partition is tried once per part, first; its pieces get plane cuts)
    pieces = []
    for h in hulls:
        k = int(h.meta["part"])
        frac, x, f = free_fraction(h, space, rng, params.n_samples)
        open_ = _needs_split(frac, h, params)
        pieces.append([k, raw == k, h, frac, x, f, open_, params.gap_partition])
    before = {pc[0]: pc[3] for pc in pieces}
    count = {pc[0]: 1 for pc in pieces}
    while True:
        vol = sum(pc[2].volume_m3 for pc in pieces)
        free_vol = sum(pc[3] * pc[2].volume_m3 for pc in pieces)
        small = free_vol > params.small_free_fraction * vol  # small pieces may be cut
        cand = [i for i, pc in enumerate(pieces) if pc[6] == _BIG or (small and pc[6])]
        if not cand or free_vol <= params.object_free_fraction * vol:
            break  # the object as a whole is free enough: its pieces stay
        if 0 < max_total <= len(pieces):
            break  # the caller's cap on parts per object
        i = max(cand, key=lambda i: pieces[i][3] * pieces[i][2].volume_m3)
        k, sel, h, frac, x, f, _, gaps = pieces[i]
        kids = None
        if count[k] < params.max_pieces:
            kids = _split_once(sel, h, frac, x, f, pts_all, build, space, eye, up,
                               params, rng, k, gaps, pieces[i][6] == _SMALL)  # fmt: skip
        if kids is None:
            if gaps:  # the plane cuts remain
                pieces[i][7] = False
            else:
                pieces[i][6] = 0
            continue
        count[k] += len(kids) - 1
        pieces[i : i + 1] = [
            [k, m, hh, fr, xx, ff, _needs_split(fr, hh, params), False]
            for m, hh, fr, xx, ff in kids
        ]
    changed = any(c > 1 for c in count.values())
    next_label = int(raw.max()) + 1 if len(raw) else 0
    leaves: dict[int, Hull] = {}
    seen: set[int] = set()
    for k, sel, h, *_ in pieces:
        if count[k] == 1:
            leaves[k] = h
            continue
        lab = k if k not in seen else next_label
        next_label += k in seen
        seen.add(k)
        raw[sel] = lab
        leaves[lab] = dataclasses.replace(
            h,
            meta={
                **h.meta,
                "thin_split": count[k],
                "thin_split_free": round(before[k], 4),
            },
        )
    if not changed:
        return labels, hulls
    lab = order(raw) if order is not None else raw
    out = []
    for r in sorted(leaves, key=lambda r: int(lab[np.argmax(raw == r)])):
        k = int(lab[np.argmax(raw == r)])
        h = leaves[r]
        out.append(
            dataclasses.replace(h, id=f"obj{h.object}-p{k}", meta={**h.meta, "part": k})
        )
    return lab, out


def split_object(
    obj_index: int,
    points_world: np.ndarray,
    labels: np.ndarray,
    hulls: list[Hull],
    hull_points: np.ndarray,
    build: Build,
    space: FreeSpace,
    support_plane: np.ndarray | None,
    params: ThinSplitParams = ThinSplitParams(),
    max_total: int = -1,
) -> tuple[np.ndarray, list[Hull]]:
    """`split_thin_parts` for one object of `segment.decompose_objects_labeled`: cuts
    on `hull_points` (the positions its hulls are built from), parts ordered as the
    segment stage orders them (by the heights of `points_world`), seeded by the
    object index."""
    from .segment import order_parts  # the caller's order (segment imports us lazily)

    up = (
        np.array([0.0, 0.0, 1.0])
        if support_plane is None
        else np.asarray(support_plane[:3], dtype=np.float64)
    )
    lab, out = split_thin_parts(
        labels,
        hulls,
        hull_points,
        build,
        space,
        up / np.linalg.norm(up),
        seed=_object_seed(obj_index, params),
        params=params,
        order=lambda raw: order_parts(points_world, raw, support_plane),
        max_total=max_total,
    )
    if params.trim:
        from .thin_trim import trim_pieces

        out = trim_pieces(
            lab, out, hull_points, points_world, space, _object_seed(obj_index, params)
        )
    if params.cover_raw:
        out = cover_points(lab, out, points_world)
    return lab, out


def _object_seed(obj_index: int, p: ThinSplitParams) -> int:
    """The seed of one object's samples (`ThinSplitParams.sample_seed`)."""
    return int(obj_index) + 1_000_003 * int(p.sample_seed)


def cover_points(labels: np.ndarray, hulls: list[Hull], points: np.ndarray) -> list[Hull]:
    """Hulls grown to contain their own raw points.

    Hulls are built from range-denoised positions (`pieces.denoise`), so a raw point
    whose range noise put it in front of its neighbours' mean lies outside its hull by
    up to its noise excursion (1-6 mm; 0.5-1.5 % of the points). Each hull is rebuilt
    from its vertices plus exactly those raw points (the rest of the hull stays as
    it was, not the raw hull of all points), so every labelled point is inside.
    The grown points get no margin (`margin_m` applied to the other vertices stays).
    """
    from .hullops import bounded_hull

    out = []
    for h in hulls:
        p = points[labels == int(h.meta["part"])]
        miss = p[~h.contains(p)]
        if len(miss) == 0:
            out.append(h)
            continue
        out.append(
            bounded_hull(
                np.vstack([h.vertices, miss]),
                h.id,
                h.object,
                margin_m=0.0,
                max_vertices=int(h.meta.get("max_vertices", 64)),
                n_points=h.n_points,
                meta={**h.meta, "raw_points_added": int(len(miss))},
            )
        )
    return out


_BIG, _SMALL = 2, 1
"""A piece that needs a cut by the main rule, or only by the small-piece rule."""


def _needs_split(frac: float, h: Hull, p: ThinSplitParams) -> int:
    """_BIG, _SMALL or 0: which rule asks the piece to be cut (`ThinSplitParams`)."""
    free = frac * h.volume_m3
    if frac > p.max_free_fraction and free > p.min_free_volume_m3:
        return _BIG
    if frac > p.small_free_fraction and free > p.small_free_volume_m3:
        return _SMALL
    return 0


def _split_once(
    sel, h, frac, x, f, pts_all, build, space, eye, up, p, rng, k, gaps, small=False
):
    """The children of one piece (each (sel, hull, fraction, samples, free)), or None
    when no partition gives pieces of enough points or the split gains too little.
    With `gaps`, the bottom-up gap partition (`thin_gaps`) instead of a plane cut;
    with `small` (a piece only the small-piece rule cuts), hull cuts only."""
    if small:  # each side of its hull cut keeps small_cut_min_points
        p = dataclasses.replace(p, hull_cut_min_points=p.small_cut_min_points)
    pts = pts_all[sel]
    idx = np.flatnonzero(sel)
    parent_free = frac * h.volume_m3
    if gaps:
        from .thin_gaps import gap_partition

        lab = gap_partition(
            pts, space, rng, p.max_free_fraction, p.min_points, max_clusters=p.max_pieces
        )
        if lab is None:
            return None
        parts = [lab == i for i in range(int(lab.max()) + 1)]
    else:
        view = pts.mean(axis=0) - eye
        view = view / max(float(np.linalg.norm(view)), 1e-12)
        pc = p
        hull_only = small or bool(h.meta.get("hull_cut"))
        if hull_only:  # its cut can only be a hull cut
            pc = dataclasses.replace(p, min_points=p.hull_cut_min_points)
        cut = best_cut(pts, h.vertices, x[f], up, view, pc, rng)
        if cut is None or cut[2] > (1.0 - p.min_predicted_gain) * len(x[f]):
            return _hull_cut(
                sel, idx, h, x, f, pts, None, space, rng, p, parent_free, small
            )
        if hull_only:
            # a side of a parent hull holds that hull's completion: completing a part
            # of its points again would give up the hidden volume it holds
            return _hull_cut(
                sel, idx, h, x, f, pts, cut, space, rng, p, parent_free, small
            )
        side = pts @ cut[0] <= cut[1]
        parts = [side, ~side]
    bar = (1.0 - p.min_gain) * parent_free
    kids = []
    for j, s in enumerate(parts):
        m = np.zeros(len(sel), dtype=bool)
        m[idx[s]] = True
        try:
            hh = build(m, k)
        except DataError:
            kids = None
            break
        fr, xx, ff = free_fraction(hh, space, rng, p.n_samples)
        kids.append((m, hh, fr, xx, ff))
        if _free_volume(kids) > bar:
            # the children so far already keep too much: the rest need not be built
            # (their samples are skipped in the stream, so what follows draws the same)
            _skip_samples(rng, p.n_samples * (len(parts) - j - 1))
            kids = None
            break
    if kids is not None:
        return kids
    if gaps:
        return None
    return _hull_cut(sel, idx, h, x, f, pts, cut, space, rng, p, parent_free)


def _skip_samples(rng: np.random.Generator, n: int) -> None:
    """Draw and drop what `free_fraction` draws for n samples, so the stream goes on
    as if they had been taken (`bit_generator.advance` would also drop the
    generator's buffered 32-bit half and change later integer draws)."""
    if n > 0:
        rng.random(n)
        rng.random((n, 3))


def _free_volume(kids) -> float:
    return sum(kd[2] * kd[1].volume_m3 for kd in kids)


def _hull_cut(sel, idx, h, x, f, pts, cut, space, rng, p, parent_free, small=False):
    """`hull_cuts.hull_cut_children` when `hull_cut` is on, else None."""
    if not p.hull_cut:
        return None
    from .hull_cuts import DEFAULT_TRIM, hull_cut_children

    bar = (1.0 - p.min_gain) * parent_free
    m = p.hull_cut_min_points
    trim = p.small_trim if small else DEFAULT_TRIM
    return hull_cut_children(
        sel, idx, h, x, f, pts, cut, space, rng, bar, m, p.n_samples, trim
    )
