"""Hull cuts: a piece's hull cut in two by a plane, each side keeping the parent's
own volume there (no new completion) and trimmed (`thin_trim.trim_cuts`).

When the seen-free volume of a hull lies between two hidden lobes (a wedge), no
half-space holding the visible points removes it. `cut_hull` then cuts the hull itself
in two (each side keeps the parent's volume there and its own visible points) and trims
each side; `lda_cut` places that cut between the seen-free and the hidden samples, and
`hull_kids` / `hull_cut_children` make the two sides into `thin_split` children.
"""

from __future__ import annotations

import numpy as np

from .hulls import Hull
from .thin_trim import TrimParams, clip_hull, replace_meta, trim_cuts
from .trim_candidates import lda_direction, moments

DEFAULT_TRIM = TrimParams()
"""The trims of a hull cut's sides unless the caller says otherwise."""

def cut_hull(
    h: Hull,
    normal: np.ndarray,
    offset: float,
    vis: np.ndarray,
    side: np.ndarray,
    samples: np.ndarray,
    free: np.ndarray,
    pixel_m: float,
    params: TrimParams = DEFAULT_TRIM,
    max_free_m3: float | None = None,
    eye: np.ndarray | None = None,
) -> list[tuple[Hull, np.ndarray, np.ndarray]] | None:
    """The two sides of `h` cut by the plane `normal.x = offset` (no new completion:
    each side is the parent hull's own volume there), each trimmed (`trim_cuts`)
    keeping its visible points `vis[side]` / `vis[~side]` (`side`: normal.x <= offset);
    with the parent's `samples` on that side. None when a side cannot be built, or
    when the seen-free volume the trimmed sides keep (their free samples' share of
    `h`'s volume) is above `max_free_m3`: then no hull is built at all."""
    n = np.asarray(normal, dtype=np.float64)
    below = samples @ n <= offset
    plans = []
    kept = 0
    for sgn, vs, sm in ((1.0, vis[side], below), (-1.0, vis[~side], ~below)):
        planes = np.vstack([h.planes, np.append(sgn * n, -sgn * offset)])
        xs, fs = samples[sm], free[sm]
        plans.append(
            (planes, vs, xs, fs, *trim_cuts(planes, vs, xs, fs, pixel_m, params, eye))
        )
        kept += int(np.count_nonzero(plans[-1][-1]))
        if (
            max_free_m3 is not None
            and len(samples)
            and kept * h.volume_m3 / len(samples) > max_free_m3
        ):
            return None  # (after the first side, the second need not be trimmed)
    out = []
    for planes, vs, xs, fs, cuts, xt, ft in plans:
        hh = clip_hull(h, np.vstack([planes, cuts]), vs) if len(cuts) else None
        if hh is not None:
            out.append((replace_meta(hh, trim_planes=len(cuts)), xt, ft))
            continue
        hh = clip_hull(h, planes, vs)  # untrimmed, or the trimmed polytope failed
        if hh is None:
            return None
        out.append((hh, xs, fs))
    return out


def hull_kids(
    sel, idx, side, h, x, f, pts, cut, space, rng, n_samples, max_free_m3,
    params: TrimParams = DEFAULT_TRIM,
):  # fmt: skip
    """The children of a plane cut as the parent hull's two sides, each trimmed
    (`cut_hull` with `params`), their seen-free share measured afresh; None when a
    side cannot be built or the trimmed sides keep more than `max_free_m3` seen-free
    (judged on the parent's samples, before any hull is built)."""
    from .hull_samples import free_fraction

    cam = space.camera
    z = (pts - cam.center_world) @ cam.camera2world[:3, 2]
    px = float(np.median(z)) / cam.fx
    sides = cut_hull(
        h, cut[0], cut[1], pts, side, x, f, px, params=params,
        max_free_m3=max_free_m3, eye=cam.center_world,
    )  # fmt: skip
    if sides is None:
        return None
    kids = []
    for s, (hh, _, _) in zip((side, ~side), sides, strict=True):
        hh = replace_meta(hh, hull_cut=True)  # cut further only by hull cuts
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
    a, b = samples[f], samples[~f]
    w = lda_direction(
        moments(a.sum(axis=0), a.T @ a, len(a)), moments(b.sum(axis=0), b.T @ b, len(b))
    )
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


def hull_cut_children(
    sel, idx, h, x, f, pts, cut, space, rng, bar, min_points, n_samples,
    params: TrimParams = DEFAULT_TRIM,
):  # fmt: skip
    """`thin_split` children as the parent hull's own two sides, trimmed
    (`hull_kids` with `params`), for the plane `cut` (when given) or else the plane
    separating the hull's seen-free samples from its hidden ones (`lda_cut`); None
    when neither keeps at most `bar` (m^3) seen-free."""
    for c in (cut, "lda"):
        if c is None:
            continue
        if c == "lda":
            c = lda_cut(pts, x, f, min_points)
            if c is None:
                return None
        side = pts @ c[0] <= c[1]
        kids = hull_kids(
            sel, idx, side, h, x, f, pts, c, space, rng, n_samples, bar, params
        )
        if kids is not None and sum(k[2] * k[1].volume_m3 for k in kids) <= bar:
            return kids
    return None
