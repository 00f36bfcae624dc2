"""Single-view completion: give each visible surface patch the volume hidden behind it.

A Kinect sees only the front of an object, and the hull of the visible patch alone
under-estimates the obstacle (unsafe). Methods (a design choice, REFERENCE §2):

- "extrude": each surface point is extruded away from the camera by a thickness T
  along the part's mean viewing ray, made parallel to the support plane when one is
  given (so the extrusion neither digs into the table nor lifts off it). The part is
  assumed at least as deep along the view as it is wide across it (times
  `depth_factor`), and T is what the visible points do not already show of that
  depth: T = depth_factor * width - seen_depth, clipped to [min_thickness_m,
  max_thickness_m]. For a body of revolution seen from the side (radius R: width 2R,
  seen depth R) T = R, exactly what the hull needs to reach the far side; for a box
  whose top face is seen, the seen depth is nearly its full depth and T is small.
  When the points within `flat_top_slab_m` of the part's top span at least
  `flat_top_fraction` of its width along the view (a flat top seen: box lid, can or mug
  rim), that top outlines the footprint of an upright part and, for a part dropped to
  the plane, T is only `min_thickness_m` (not conservative for parts wider below
  their top at the back, e.g. a frustum: documented limit).
  Parts of an object that rests on the support plane (its lowest point within
  `ground_contact_m`) are also dropped vertically onto it: the space under a seen
  surface of a standing object down to the table is occluded or solid (a bottle neck
  stands on its shoulder), so a dropped part is conservative; and with an
  elevated camera the top face then fixes a box's full footprint. The drop goes
  `ground_below_m` below the fitted plane (the fit is good to about a millimetre;
  reaching into the table is harmless). Edge filters and mixed pixels eat about a
  pixel of every silhouette, so the completed set is widened by `silhouette_px`
  pixels (at the part's depth) on each side across the view and upward (Minkowski
  sum with segments), and the width used for T includes that.
- "plane": extrude along the full viewing ray down to the support plane (the shadow
  volume; strictly conservative for anything standing on the table, but long behind
  tall objects). Falls back to "extrude" without a support plane.
- "none": the visible points only (not conservative; for comparisons).

With the frame's depth image ("extrude" with a `FreeSpace`, the default of the wcseg
stage), the completion is carved instead (`complete_carved`): every path above is
clipped per point where the camera sees empty space, the drop goes to the table only
where the space below is hidden, and parts grow into occluders' shadows. The fixed
rules above remain for clouds without a depth image.

The completed points are used only to build hulls; they never replace the observed
points or their labels.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import QhullError

from ._view_kernel import mean_unit_ray
from .errors import ConfigError
from .flat_top import seen_flat_top
from .freespace import FreeSpace
from .qhull_direct import hull_vertex_index

COMPLETION_METHODS = ("extrude", "plane", "none")


@dataclass(frozen=True)
class CompletionParams:
    """Completion parameters (a view of `SegmentConfig`)."""

    method: str
    depth_factor: float
    min_thickness_m: float
    max_thickness_m: float
    ground_contact_m: float
    ground_below_m: float
    silhouette_px: float
    flat_top_slab_m: float = 0.01
    flat_top_fraction: float = 0.6
    occluded_extent_factor: float = 1.5
    corner_sweep: bool = True
    back_from_sources: bool = True
    occluded_width_factor: float = 0.5
    flat_top_base_probe_m: float = 0.02
    upright_tol_m: float = 0.005
    max_source_points: int = 200


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.maximum(n, 1e-12)


def _hull_vertices(pts: np.ndarray) -> np.ndarray:
    """Vertices of the convex hull of (n, 3) points, or the points if it is flat."""
    if len(pts) < 16:
        return pts
    try:
        return pts[hull_vertex_index(pts)]
    except QhullError:
        return pts


def plane_height(points: np.ndarray, plane: np.ndarray) -> np.ndarray:
    """(n,) signed height of (n, 3) points above plane [a, b, c, d] (unit normal)."""
    return points @ plane[:3] + plane[3]


def complete_points(
    points: np.ndarray,
    eye: np.ndarray,
    support_plane: np.ndarray | None,
    p: CompletionParams,
    pixel_m: float = 0.0,
    base_height_m: float | None = None,
    free: FreeSpace | None = None,
    owner_id: int | None = None,
    own_part: np.ndarray | None = None,
) -> tuple[np.ndarray, dict]:
    """Completed (k, 3) world points for one part's (n, 3) visible world points.

    `eye` is the camera centre in the world frame; `pixel_m` the size of one pixel at
    the part's depth (depth / fx), metres; `base_height_m` the height of the whole
    object's lowest point above the support plane (None: this part's own lowest point).
    `free`: the frame's seen-free space; with it, "extrude" completion is carved
    (`complete_carved`), without it (unorganised clouds) the fixed rules below apply.
    Returns the points and a dict for the hull's meta: "completion",
    "completion_thickness_m", "silhouette_growth_m", "completion_dropped_to_plane".
    """
    pts = np.asarray(points, dtype=np.float64)
    if free is not None and p.method == "extrude" and len(pts):
        return complete_carved(
            pts, eye, support_plane, p, pixel_m, free, owner_id, own_part
        )
    info = {
        "completion": p.method,
        "completion_thickness_m": 0.0,
        "completion_dropped_to_plane": False,
    }
    if p.method == "none":
        return pts, info
    if p.method not in ("extrude", "plane"):
        raise ConfigError(
            f"completion method: expected one of {', '.join(COMPLETION_METHODS)}, "
            f"got {p.method!r}"
        )
    ray = _unit(pts - eye)
    if support_plane is not None:
        n = np.asarray(support_plane[:3], dtype=np.float64)
        h = pts @ n + support_plane[3]
    shadow = None
    if p.method == "plane" and support_plane is not None:
        # along the ray until the plane: x + s ray with n.(x + s ray) + d = 0
        down = ray @ n
        s = np.where(down < -1e-6, -h / np.minimum(down, -1e-6), p.max_thickness_m)
        s = np.clip(s, 0.0, p.max_thickness_m)
        info["completion_thickness_m"] = float(s.max())
        shadow = np.vstack([pts, pts + s[:, None] * ray])
    elif p.method == "plane":
        info["completion"] = "extrude"  # no support plane: say what was really done
    # one direction per part: the mean viewing ray, made horizontal when the support
    # plane is known. A single direction makes the completion affine in the points, so
    # the hull of the completed set only depends on the hull vertices of the visible
    # points (computed first: ~50 points instead of thousands).
    mean_dir = _unit(ray.mean(axis=0))
    if support_plane is not None:
        flat = mean_dir - (mean_dir @ n) * n
        if np.linalg.norm(flat) > 1e-3:  # else the camera looks straight down
            mean_dir = _unit(flat)
    allpts = pts
    pts = _hull_vertices(pts)
    up = n if support_plane is not None else np.array([0.0, 0.0, 1.0])
    across = np.cross(up, mean_dir)
    if np.linalg.norm(across) < 1e-6:  # viewing along `up`: any perpendicular will do
        across = np.cross(mean_dir, [1.0, 0.0, 0.0])
        if np.linalg.norm(across) < 1e-6:
            across = np.cross(mean_dir, [0.0, 1.0, 0.0])
    across = _unit(across)
    # silhouette pixels lost to edge filters and mixed pixels: the true outline is about
    # `silhouette_px` pixels wider on each side than the observed one
    g = p.silhouette_px * pixel_m
    width = (float(np.ptp(pts @ across)) if len(pts) else 0.0) + 2.0 * g
    seen_depth = float(np.ptp(pts @ mean_dir)) if len(pts) else 0.0
    # assume the part is at least as deep (along the view) as it is wide, and extrude by
    # what the visible points do not already show of that depth
    t = np.clip(p.depth_factor * width - seen_depth, p.min_thickness_m, p.max_thickness_m)
    flat_top = False
    if support_plane is not None and len(allpts):
        # a flat top seen over most of the width outlines the whole footprint of an
        # upright part (box, can, mug rim): dropping it to the plane already covers the
        # hidden side, so only the minimum thickness is added
        top = h >= h.max() - p.flat_top_slab_m
        top_depth = float(np.ptp(allpts[top] @ mean_dir))
        flat_top = top_depth >= p.flat_top_fraction * width
        base_h = float(h.min()) if base_height_m is None else base_height_m
        if flat_top and base_h <= p.ground_contact_m:
            t = p.min_thickness_m
    info["completion_flat_top"] = bool(flat_top)
    info["completion_thickness_m"] = float(t)
    info["silhouette_growth_m"] = float(g)
    out = np.vstack([pts, pts + t * mean_dir])
    if shadow is not None:  # "plane": the shadow volume replaces the extrusion
        out = _hull_vertices(shadow)
        info["completion_thickness_m"] = float(s.max())
        info.pop("completion_flat_top", None)
    base = (
        float(h.min())
        if base_height_m is None and support_plane is not None
        else base_height_m
    )
    drop = support_plane is not None and base <= p.ground_contact_m
    if g > 0:
        # Minkowski sum with segments: +-g across the view, +g up (the far/top edge)
        out = np.vstack([out + g * across, out - g * across])  # (out is between)
        if drop:
            # x lies on the segment from x + g up down to its drop point (both kept,
            # below) unless x is already below that point: only those x are needed
            # (the same hull from half the points)
            hb = out @ n + support_plane[3]
            out = np.vstack([out + g * up, out[hb + p.ground_below_m < 0]])
        else:
            out = np.vstack([out, out + g * up])
    if drop:
        hb = out @ n + support_plane[3]
        # down to just below the fitted plane: the fit is good to about a millimetre
        low = out - (hb + p.ground_below_m)[:, None] * n
        out = np.vstack([out, low])
        info["completion_dropped_to_plane"] = True
    return out, info


def _view_frame(
    pts: np.ndarray, eye: np.ndarray, plane: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(up, view, across): the support normal (world z without one), the mean viewing
    direction made horizontal, and the horizontal direction across the view."""
    up = np.asarray(plane[:3], np.float64) if plane is not None else np.array([0, 0, 1.0])
    # = _unit(_unit(pts - eye).mean(axis=0)), the mean in one compiled pass
    view = _unit(mean_unit_ray(pts, np.ascontiguousarray(eye, dtype=np.float64)))
    flat = view - (view @ up) * up
    if np.linalg.norm(flat) > 1e-3:  # else the camera looks straight down
        view = _unit(flat)
    across = np.cross(up, view)
    if np.linalg.norm(across) < 1e-6:
        across = np.cross(view, [1.0, 0.0, 0.0])
        if np.linalg.norm(across) < 1e-6:
            across = np.cross(view, [0.0, 1.0, 0.0])
    return up, view, _unit(across)


def _sources(pts: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """The hull vertices of the visible points plus an even subsample of them (at most
    `k`), and the hull vertices alone: paths are clipped per point, so interior points
    matter too."""
    step = max(int(np.ceil(len(pts) / max(k, 1))), 1)
    hull_v = _hull_vertices(pts)
    return np.vstack([hull_v, pts[::step]]), hull_v


def _spread(x: np.ndarray) -> float:
    """max - min of a 1-D array (np.ptp, without its dispatch)."""
    return float(x.max() - x.min())


def _slice_thickness(
    pts: np.ndarray,
    up: np.ndarray,
    view: np.ndarray,
    across: np.ndarray,
    g: float,
    p: CompletionParams,
    slab_m: float = 0.02,
) -> float:
    """The depth prior per horizontal slab: T = depth_factor * width - seen depth in
    each slab of `slab_m` height with enough points, the median over the slabs (or the
    whole part's figure when larger).

    One figure for the whole part is fooled by what is seen of its top: a bottle seen
    from above shows its shoulder right to the back, so the whole part looks as deep as
    wide and T vanishes, while its body's back half is hidden. Per slab the body keeps
    its own width and seen depth (T ~ its radius)."""
    h = pts @ up
    k = np.floor((h - h.min()) / slab_m).astype(np.int64)
    whole = p.depth_factor * (_spread(pts @ across) + 2 * g) - _spread(pts @ view)
    # the slabs in increasing k, each one's points in their order (a stable sort): the
    # same arrays as pts[k == s] without a pass over all points per slab
    order = np.argsort(k, kind="stable")
    cuts = np.flatnonzero(np.diff(k[order])) + 1
    per_slab = []
    for a, b in zip(np.r_[0, cuts], np.r_[cuts, len(k)], strict=True):
        if b - a < 8:
            continue
        q = pts[order[a:b]]
        w = _spread(q @ across) + 2 * g
        per_slab.append(p.depth_factor * w - _spread(q @ view))
    # the median slab: the body's own figure, not a noisy end slab's
    return max(whole, float(np.median(per_slab))) if per_slab else whole


def _corner_sweep(
    a: np.ndarray,
    ends: np.ndarray,
    moved: np.ndarray,
    dirs: np.ndarray,
    reach: float,
    step: float,
    free: FreeSpace,
    owner_id: int | None,
    own_part: np.ndarray | None,
) -> np.ndarray:
    """The second step of the occluded-space sweeps: from each end that moved, on
    along the two directions perpendicular to its first (across -> along the view and
    back, view -> across both ways), by what is left of `reach`, clipped the same way.

    A part seen only beside an occluder (the strip of a low box beside the upright box
    standing on it) sweeps across into the occluder's shadow, but the shadow's far
    corner is behind the occluder along the view: one straight step from a visible point
    never gets there, two perpendicular steps do. Returns the second ends of the paths
    that moved again."""
    k = len(dirs)
    first = np.tile(np.arange(k), len(a) // k)[moved]  # which direction moved
    start = ends[moved]
    left = reach - np.linalg.norm(start - a[moved], axis=1)
    keep = left > step
    first, start, left = first[keep], start[keep], left[keep]
    # dirs is (across, -across, -view, view): 0, 1 -> 2, 3 and 2, 3 -> 0, 1
    perp = np.where(first[:, None] < 2, np.array([2, 3]), np.array([0, 1]))
    a2 = np.repeat(start, 2, axis=0)
    b2 = a2 + np.repeat(left, 2)[:, None] * dirs[perp.reshape(-1)]
    e2 = free.clip(a2, b2, step, owner_id, own_part)
    return e2[np.any(e2 != a2, axis=1)]


def complete_carved(
    points: np.ndarray,
    eye: np.ndarray,
    support_plane: np.ndarray | None,
    p: CompletionParams,
    pixel_m: float,
    free: FreeSpace,
    owner_id: int | None = None,
    own_part: np.ndarray | None = None,
) -> tuple[np.ndarray, dict]:
    """Occlusion-aware completion bounded by the seen-free space, per point.

    The visible points of a part are swept, each along its own path clipped at the first
    seen-free sample (`FreeSpace.clip`), so the completed set grows only into unknown
    space (the part's own shadow, an occluder's shadow, pixels without depth):

    1. into occluded regions, from the part's silhouette: horizontally across the view
       (both sides), toward and away from the camera, by up to
       `occluded_extent_factor` times the part's visible extent, and only through
       space hidden behind something nearer (an occluder, another part). Beside a seen
       silhouette the background is free and the sweep does not move; behind an
       occluder it goes on, so a half-hidden object is completed into its shadow.
       With `corner_sweep`, each sweep that moved takes a second step perpendicular to
       its first (`_corner_sweep`), into the shadow's corners; a hole at the
       occluder's edge counts as hidden by its nearer neighbour (`FreeSpace.near`);
    2. away from the camera by the thickness prior T (from the hull vertices and, with
       `back_from_sources`, the visible sources too; depth ~ width minus what is seen,
       per horizontal slab: `_slice_thickness`, plus `occluded_width_factor` times the
       width the sweeps of step 1 added across the view; only `min_thickness_m` when
       the top outlines the footprint of a part that reaches the support (the rule
       in `flat_top.py`), each point along its own viewing ray made horizontal,
       clipped beyond `min_thickness_m`;
    3. silhouette growth by `silhouette_px` pixels across and up (inside the
       min-filtered band, so never into seen-free space);
    4. straight down to `ground_below_m` below the support plane, clipped: a part
       reaches the table when the space under it is hidden (by itself or by an
       occluder in front), and stops where the camera sees under it; points already
       under the plane (an object beside a table that is the support) stay put.
    """
    pts = np.asarray(points, dtype=np.float64)
    info: dict = {"completion": "extrude", "completion_carved": True}
    plane = None if support_plane is None else np.asarray(support_plane, np.float64)
    up, view, across = _view_frame(pts, eye, plane)
    step = max(pixel_m, 1e-3)
    g = p.silhouette_px * pixel_m
    src, hull_v = _sources(pts, p.max_source_points)
    extent = max(float(np.ptp(src @ across)), float(np.ptp(src @ view))) + 2.0 * g
    reach = p.occluded_extent_factor * extent
    e = hull_v
    if reach > 0 and own_part is not None:  # a sweep needs the part's own pixels
        dirs = np.stack([across, -across, -view, view])
        a = np.repeat(src, len(dirs), axis=0)
        b = a + reach * np.tile(dirs, (len(src), 1))
        ends = free.clip(a, b, step, owner_id, own_part)  # all four in one call
        moved = np.any(ends != a, axis=1)
        swept = ends[moved]
        if len(swept) and p.corner_sweep:
            corners = _corner_sweep(
                a, ends, moved, dirs, reach, step, free, owner_id, own_part
            )
            swept = np.vstack([swept, corners])
        if len(swept):  # else the visible hull is the swept set's hull
            e = _hull_vertices(np.vstack([hull_v, swept]))
    width = float(np.ptp(e @ across)) + 2.0 * g
    # the depth prior of what is seen, plus a share of the width the sweeps found
    # hidden beside it: a part whose outline an occluder cuts may be wider behind it,
    # and so deeper (a bottle half hidden behind a box beside it)
    hidden_w = max(width - (float(np.ptp(pts @ across)) + 2.0 * g), 0.0)
    t0 = _slice_thickness(pts, up, view, across, g, p)
    t0 += p.occluded_width_factor * p.depth_factor * hidden_w
    t = float(np.clip(t0, p.min_thickness_m, p.max_thickness_m))
    stands = False
    flat_top = False
    if plane is not None:
        h = pts @ up + plane[3]
        low = src[(src @ up + plane[3]) <= float(h.min()) + p.flat_top_slab_m]
        lh = low @ up + plane[3]
        ends = free.clip(low, low - (lh + p.ground_below_m)[:, None] * up, step)
        reached = (ends @ up + plane[3]) <= p.ground_contact_m
        stands = bool(np.mean(reached) >= 0.5)
        flat_top = seen_flat_top(
            pts, h, up, view, across, width, g, step, stands, free, owner_id, p
        )
        if flat_top and stands:
            t = p.min_thickness_m
    # each point goes back along its own viewing ray made horizontal: a silhouette
    # point then stays on its silhouette (the object lies within the cone of its
    # outline), where one common direction would leave it into seen-free space.
    # Clipping makes this map non-affine, so the hull vertices alone do not suffice:
    # under a bottle's shoulder, whose back is seen and stops the shoulder's paths at
    # once, the body's silhouette points (not vertices) still go back the whole T;
    # without them the hull's back runs straight from the body's foot to the
    # shoulder and misses the body's back by a few millimetres
    eb = np.vstack([e, src]) if p.back_from_sources else e
    ray = eb - eye
    ray = ray - (ray @ up)[:, None] * up
    nr = np.linalg.norm(ray, axis=1, keepdims=True)
    back = np.where(nr > 1e-6, ray / np.maximum(nr, 1e-12), view)
    # the first `min_thickness_m` is not clipped: it stands for the pixels the edge
    # filters took off the far rim (whose space the camera then sees as free); only
    # for the hull vertices, as before (interior points add nothing there)
    ends = free.clip(eb, eb + t * back, step, owner_id)
    out = np.vstack([eb, ends, e + min(t, p.min_thickness_m) * back[: len(e)]])
    out = _hull_vertices(out)
    if g > 0:
        out = np.vstack([out + g * across, out - g * across])
        out = np.vstack([out, out + g * up])
    dropped = False
    if plane is not None:
        hb = out @ up + plane[3]
        above = hb > 0.0  # points under the support plane are not lifted onto it
        ends = free.clip(
            out[above], out[above] - (hb[above] + p.ground_below_m)[:, None] * up, step
        )
        dropped = bool(((ends @ up + plane[3]) <= p.ground_contact_m).any())
        out = np.vstack([out, ends])
    info.update(
        {
            "completion_thickness_m": t,
            "completion_flat_top": bool(flat_top),
            "completion_stands": stands,
            "completion_dropped_to_plane": dropped,
            "silhouette_growth_m": float(g),
            "occluded_reach_m": float(reach),
        }
    )
    return out, info
