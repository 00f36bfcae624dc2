"""The flat-top rule of the carved completion: when a part's top outlines its
footprint, only `min_thickness_m` is added behind it (the drop to the support then
covers an upright prism: a box, a can, a mug seen from above).

A top outlines the footprint when it is as deep along the view as `flat_top_fraction`
(0.6) times the part is wide, or as wide as the part with the background seen just
behind its far edge (`top_seen_through`), and the rule then needs the top's outline
to hold the part's visible points seen from above (`top_outlines_footprint`: a
leaning can has a flat top too) and the part not to be seen only above an occluder
(`base_hidden_by_other`: a bottle's shoulder over a box in front, whose body may be
wider).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from .freespace import FreeSpace

if TYPE_CHECKING:
    from .completion import CompletionParams


def seen_flat_top(
    pts: np.ndarray,
    h: np.ndarray,
    up: np.ndarray,
    view: np.ndarray,
    across: np.ndarray,
    width: float,
    g: float,
    step: float,
    stands: bool,
    free: FreeSpace,
    owner_id: int | None,
    p: CompletionParams,
) -> bool:
    """Whether a part's visible points `pts` (heights `h` above the support) show a
    flat top that outlines its footprint (see the module doc); `width` is the part's
    width across the view with its sweeps, `g` the silhouette growth, `stands` whether
    it reaches the support. Only for a part that stands are the outline and the
    occluder tests made (the rule only acts there)."""
    top = h >= h.max() - p.flat_top_slab_m
    top_depth = float(np.ptp(pts[top] @ view))
    flat = top_depth >= p.flat_top_fraction * width
    if not flat and np.count_nonzero(top) >= 8:
        seen_w = float(np.ptp(pts @ across)) + 2.0 * g  # without the sweeps
        flat = top_seen_through(pts[top], view, across, seen_w, g, step, free)
    if not (flat and stands):
        return flat
    if not top_outlines_footprint(pts, top, view, across, g + p.upright_tol_m):
        return False  # a leaning part: its body reaches beyond its top
    # seen above an occluder: the body may be wider below
    return not base_hidden_by_other(pts, h, up, step, free, owner_id, p)


def top_seen_through(
    top: np.ndarray,
    view: np.ndarray,
    across: np.ndarray,
    width: float,
    g: float,
    step: float,
    free: FreeSpace,
) -> bool:
    """Whether a part's top outlines its whole footprint: the top is as wide as the
    part and the camera sees the background just behind its far edge (a wide box
    seen face-on, whose top is shallower than it is wide). Then the part is an
    upright prism as far as the camera can tell, and dropping the top covers it."""
    if float(np.ptp(top @ across)) + 2.0 * g < 0.8 * width:
        return False  # a narrower top (bottle cap, neck): the body may be wider below
    far = top[top @ view >= float((top @ view).max()) - 2.0 * step]
    probe = far + (4.0 * step + 0.01) * view
    return bool(np.mean(free.free(probe)) >= 0.6)


def top_outlines_footprint(
    pts: np.ndarray,
    top: np.ndarray,
    view: np.ndarray,
    across: np.ndarray,
    tol_m: float,
    min_inside: float = 0.97,
) -> bool:
    """Whether the horizontal outline of a part's top points (`top`, a mask) holds the
    horizontal projection of (nearly) all its visible points, within `tol_m`: the test
    behind the flat-top rule (an upright prism's top outlines its footprint). A leaning
    bottle or can has a flat, deep top too, but the side it shows lower down lies
    outside that outline, and so does its hidden back."""
    q = np.stack([pts @ across, pts @ view], axis=1)
    try:
        eq = ConvexHull(q[top]).equations  # (k, 3): n . x + d <= 0 inside
    except (QhullError, ValueError):
        return False
    out = (q @ eq[:, :2].T + eq[:, 2]).max(axis=1) > tol_m
    return bool(np.mean(~out) >= min_inside)


def base_hidden_by_other(
    pts: np.ndarray,
    h: np.ndarray,
    up: np.ndarray,
    step: float,
    free: FreeSpace,
    owner_id: int | None,
    p: CompletionParams,
) -> bool:
    """Whether the space just below a part's lowest visible points (by
    `flat_top_base_probe_m`, staying above the support) is mostly hidden behind another
    object: then the camera sees only the part's upper end over an occluder (a
    bottle's shoulder above a box in front), and its top does not outline what is
    below, which may be wider (the body)."""
    if p.flat_top_base_probe_m <= 0 or owner_id is None:
        return False
    drop = min(p.flat_top_base_probe_m, float(h.min()) - step)
    if drop <= step:
        return False  # the part is seen down to the support
    base = pts[h <= float(h.min()) + p.flat_top_slab_m]
    return bool(np.mean(free.hidden_by_other(base - drop * up, owner_id)) >= 0.5)
