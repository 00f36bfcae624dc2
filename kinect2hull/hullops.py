"""Operations on convex hulls: bounded-vertex hulls, plane offsets, union volume.

`bounded_hull` is the one constructor used by segmentation: it returns a convex
polytope that contains every input point, optionally inflated by a margin, with at
most `max_vertices` vertices.

Margins: the exact offset of a polytope by a ball (Minkowski sum) has rounded edges
and is not a polytope. Moving every facet plane outward by the margin gives a polytope
that *contains* that Minkowski sum (each facet plane of the sum's polyhedral hull is
tangent to the rounded sum), so the result is conservative: every point within the
margin of the hull is inside, plus some extra volume near sharp vertices.

Vertex cap: a polytope cut out by F halfspaces has at most 2F - 4 vertices (Euler's
formula for a simple polytope, tight when every vertex has degree 3). So keeping at most
F = (max_vertices + 4) // 2 facet normals and placing each plane at the support value
of the points (plus margin) bounds the vertex count *and* contains every point exactly,
whatever normals are chosen. Before that, a hull whose excess vertices only lie on its
edges and flat sides is kept as the hull of its corners, scaled to hold every point.
Which normals and corners: `hull_cap`, chosen so that a ~1e-9 relative perturbation of
the points does not make the result jump.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import ConvexHull, HalfspaceIntersection, QhullError

from .constants import INSIDE_TOL_M, PLANE_DEDUP_DECIMALS
from .errors import DataError
from .hull_cap import (
    CAP_MIN_AREA_SHARE,
    _unique_rows,
    corner_hull,
    hull_corners,
    merge_directions,
    select_normals,
)
from .hulls import Hull, dedup_planes
from .validate import check_points

#: Qhull options for halfspace intersection: "QJ" is not used because joggling moves
#: planes; the intersection vertices are exact up to float rounding (~1e-15 m).
_HS_OPTIONS = "Qt"


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product of (m, 3) arrays (np.cross's formula, less overhead)."""
    a0, a1, a2 = a[:, 0], a[:, 1], a[:, 2]
    b0, b1, b2 = b[:, 0], b[:, 1], b[:, 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=1)


def cross3(a, b) -> np.ndarray:
    """Cross product of two 3-vectors in Python floats: np.cross's formula (the same
    roundings, so the same bits) without its array overhead (~20 us a call)."""
    a0, a1, a2 = float(a[0]), float(a[1]), float(a[2])
    b0, b1, b2 = float(b[0]), float(b[1]), float(b[2])
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def hull_of_qhull(
    pts: np.ndarray,
    ch: ConvexHull,
    hull_id: str,
    object_index: int,
    n_points: int,
    meta: dict,
) -> Hull:
    """`Hull` from an already computed `ConvexHull` of (n, 3) `pts`.

    The same result as `hulls.hull_from_points(pts[ch.vertices], ...)` (vertices in
    the order of `ch.vertices`, faces oriented outward as `hulls._orient_faces`,
    volume and centroid as `hulls._volume_and_centroid`, planes deduplicated as
    `hulls.dedup_planes`) without running Qhull a second time on the vertices, and
    with the two cross products of those helpers done once.
    """
    vidx = ch.vertices
    remap = -np.ones(len(pts), dtype=np.int64)
    remap[vidx] = np.arange(len(vidx))
    vertices = pts[vidx]
    faces = remap[ch.simplices].astype(np.int64)
    origin = vertices.mean(axis=0)
    a, b, c = vertices[faces[:, 0]], vertices[faces[:, 1]], vertices[faces[:, 2]]
    flip = np.einsum("ij,ij->i", _cross(b - a, c - a), a - origin) < 0
    faces[flip] = faces[flip][:, [0, 2, 1]]
    b, c = np.where(flip[:, None], c, b), np.where(flip[:, None], b, c)
    ao, bo, co = a - origin, b - origin, c - origin
    vol6 = np.einsum("ij,ij->i", ao, _cross(bo, co))
    vol = float(vol6.sum() / 6.0)
    if vol <= 0:
        vol, cen = 0.0, origin
    else:
        cen = origin + (vol6[:, None] * (ao + bo + co)).sum(axis=0) / (4.0 * vol6.sum())
    eq = ch.equations
    first, _ = _unique_rows(np.round(eq, PLANE_DEDUP_DECIMALS))
    return Hull(
        id=hull_id,
        object=int(object_index),
        vertices=vertices,
        faces=faces,
        planes=eq[first],
        centroid=cen,
        volume_m3=vol,
        n_points=int(n_points),
        meta=dict(meta),
    )


def _qhull(pts: np.ndarray, hull_id: str) -> ConvexHull:
    try:
        return ConvexHull(pts)
    except QhullError as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else "degenerate"
        raise DataError(
            f"hull {hull_id}: points are degenerate (flat or collinear): {first}"
        ) from None


def _facet_areas(ch: ConvexHull) -> np.ndarray:
    p = ch.points
    s = ch.simplices
    return 0.5 * np.linalg.norm(
        _cross(p[s[:, 1]] - p[s[:, 0]], p[s[:, 2]] - p[s[:, 0]]), axis=1
    )


def polytope_from_planes(planes: np.ndarray, interior: np.ndarray) -> np.ndarray:
    """Vertices (k, 3) of the bounded polytope `planes @ [x, 1] <= 0` around `interior`.

    Raises DataError if the planes do not bound a region with `interior` strictly inside.
    """
    planes = np.asarray(planes, dtype=np.float64)
    slack = planes[:, :3] @ interior + planes[:, 3]
    if not np.all(slack < 0):
        raise DataError("hull planes: interior point is not strictly inside")
    try:
        hs = HalfspaceIntersection(planes, interior, qhull_options=_HS_OPTIONS)
    except QhullError as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else "qhull failed"
        raise DataError(f"hull planes: halfspace intersection failed: {first}") from None
    v = hs.intersections
    if not np.all(np.isfinite(v)) or np.abs(v).max() > 1e6:
        raise DataError("hull planes: the planes do not bound a finite polytope")
    return v


def bounded_hull(
    points: np.ndarray,
    hull_id: str,
    object_index: int,
    margin_m: float = 0.0,
    max_vertices: int = 64,
    n_points: int | None = None,
    meta: dict | None = None,
) -> Hull:
    """Convex polytope containing all (n, 3) `points` (metres), inflated by `margin_m`.

    With margin 0 and at most `max_vertices` hull vertices, this is the exact convex
    hull. With margin 0 and at most `max_vertices` corners (`hull_cap.hull_corners`:
    the other vertices lie on edges and flat sides), it is the corners' hull scaled to
    contain every point (`hull_cap.corner_hull`: 1e-8..1e-6 larger). Otherwise the facet
    directions of the exact hull (grouped within `hull_cap.CAP_MERGE_RAD`; at most
    (max_vertices + 4) // 2 of them, chosen by `hull_cap.select_normals`) are kept and
    each plane is moved to touch the points and then outward by `margin_m`; the result
    contains every point with at least `margin_m` clearance in every kept normal
    direction and has at most `max_vertices` vertices. `meta` gains "vertex_capped"
    (False: the exact hull or every facet direction kept).
    """
    pts = check_points(points, name=f"hull {hull_id} points")
    if max_vertices < 4:
        raise DataError(f"hull {hull_id}: max_vertices must be >= 4, got {max_vertices}")
    if len(pts) < 4:
        raise DataError(f"hull {hull_id}: needs at least 4 points, got {len(pts)}")
    ch = _qhull(pts, hull_id)
    hv = pts[ch.vertices]
    meta = dict(meta or {})
    npts = int(len(pts) if n_points is None else n_points)
    if margin_m <= 0.0 and len(hv) <= max_vertices:
        meta["vertex_capped"] = False
        return hull_of_qhull(pts, ch, hull_id, object_index, npts, meta)
    # coplanar and nearly coplanar facets (the triangles of one flat side) are one
    # direction, with their summed area
    g_normals, g_area = merge_directions(ch.equations[:, :3], _facet_areas(ch))
    f_max = (max_vertices + 4) // 2
    capped = len(g_normals) > f_max
    out = None
    if capped:
        if margin_m <= 0.0:
            # over the cap only by points on edges and flat sides (grown copies, points
            # dropped to the support plane, which a jitter makes vertices): the hull of
            # the corners, scaled to hold them
            corners = hull_corners(ch)
            if 4 <= len(corners) <= max_vertices:
                out = corner_hull(pts[corners], hv, max_vertices)
        big = g_area >= CAP_MIN_AREA_SHARE * float(g_area.sum())
        g_normals, g_area = g_normals[big], g_area[big]
    fallback = False
    if out is None:
        sel = select_normals(g_normals, g_area, f_max)
        verts, fallback = _support_polytope(g_normals[sel], hv, margin_m, f_max)
        out = verts, _qhull(verts, hull_id)
    hull = hull_of_qhull(out[0], out[1], hull_id, object_index, npts, meta)
    if len(hull.vertices) > max_vertices:  # degenerate vertices split by rounding
        raise DataError(
            f"hull {hull_id}: vertex cap {max_vertices} exceeded ({len(hull.vertices)})"
        )
    hull.meta["vertex_capped"] = bool(capped or fallback)
    return hull


def _support_polytope(
    normals: np.ndarray, hv: np.ndarray, margin_m: float, f_max: int
) -> tuple[np.ndarray, bool]:
    """Vertices (k, 3) of the polytope of (q, 3) unit `normals`, each plane touching the
    (p, 3) points `hv` and then moved out by `margin_m`, and whether the six axis
    directions had to complete them (the first f_max - 6 normals kept) because they
    did not bound a region."""
    n = normals / np.linalg.norm(normals, axis=1, keepdims=True)
    planes = np.column_stack([n, -(hv @ n.T).max(axis=0) - margin_m])
    interior = hv.mean(axis=0)
    try:
        return polytope_from_planes(planes, interior), False
    except DataError:
        axes = np.vstack([np.eye(3), -np.eye(3)])
        extra = np.column_stack([axes, -(hv @ axes.T).max(axis=0) - margin_m])
        planes = np.vstack([planes[: max(f_max - 6, 4)], extra])
        return polytope_from_planes(planes, interior), True


def inflate_hull(hull: Hull, margin_m: float, max_vertices: int = 64) -> Hull:
    """`hull` with every plane moved outward by `margin_m` (conservative offset)."""
    return bounded_hull(
        hull.vertices,
        hull.id,
        hull.object,
        margin_m=margin_m,
        max_vertices=max_vertices,
        n_points=hull.n_points,
        meta=dict(hull.meta),
    )


def inside_any(
    hulls: list[Hull], points: np.ndarray, tol_m: float = INSIDE_TOL_M
) -> np.ndarray:
    """(n,) bool: points inside at least one hull (plane test with tolerance `tol_m`)."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    out = np.zeros(len(pts), dtype=bool)
    for h in hulls:
        rest = ~out
        if not rest.any():
            break
        out[rest] = h.contains(pts[rest], tol_m=tol_m)
    return out


def union_volume_mc(
    hulls: list[Hull], rng: np.random.Generator, n_samples: int = 200_000
) -> tuple[float, float]:
    """Monte-Carlo volume of the union of `hulls` (m^3) and its standard error (m^3).

    Samples uniformly in the bounding box of all hull vertices; the standard error is
    box_volume * sqrt(p (1 - p) / n).
    """
    if not hulls:
        return 0.0, 0.0
    allv = np.vstack([h.vertices for h in hulls])
    lo, hi = allv.min(axis=0), allv.max(axis=0)
    box = float(np.prod(hi - lo))
    if box <= 0:
        return 0.0, 0.0
    x = lo + rng.random((n_samples, 3)) * (hi - lo)
    p = float(inside_any(hulls, x, tol_m=0.0).mean())
    return box * p, box * float(np.sqrt(p * (1.0 - p) / n_samples))


def planes_of(hull: Hull) -> np.ndarray:
    """Deduplicated (p, 4) planes of a hull (re-derived from its vertices)."""
    return dedup_planes(ConvexHull(hull.vertices).equations)
