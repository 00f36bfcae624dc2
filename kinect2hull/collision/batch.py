"""Batched robot-vs-hulls queries: what a controller calls every cycle.

Prepare a `HullSet` once per hull update (vertices packed, bounding spheres and AABBs),
then call `query(hullset, capsules, capsule_radii, points, point_radii, activation_m)`
each cycle. Rows of the result are the robot primitives (capsules first, then points),
columns the hulls. A pair is reported iff its signed distance is <= `activation_m`;
farther pairs read +inf with status SKIPPED. The broadphase (bounding spheres, AABBs,
then GJK's own lower bound) stops work on a pair only when a *lower bound* on its
distance exceeds `activation_m`, so no pair within `activation_m` is ever missed, and
the result does not depend on which bound stopped the work (both backends agree).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from ..hulls import Hull
from ..validate import check_choice, check_coordinates, check_points
from . import _kernels
from .contact import BACKENDS, MAX_ITERATIONS, STATUS_SKIPPED


@dataclass(frozen=True)
class QueryConfig:
    """Defaults of a batched query (the CLI takes its defaults from here)."""

    #: Pairs whose distance lower bound exceeds this are skipped (metres). 0.2 m is a
    #: few control periods of travel at the speeds of a collaborative arm (~1 m/s at
    #: 100 Hz covers 0.01 m per cycle) plus the links' safety distances.
    activation_m: float = 0.2
    #: "gjk" (own compiled engine) or "fcl" (python-fcl, pair by pair).
    backend: str = "gjk"
    #: GJK / EPA iteration bound per pair.
    max_iterations: int = MAX_ITERATIONS


def _facet_planes(vertices: np.ndarray) -> np.ndarray:
    """(q, 4) facet planes of the hull of `vertices`; (0, 4) if flat.

    Only exact repeats are merged (Qhull gives every triangle of a merged facet the
    same equation). Rounding before merging (as `hulls.dedup_planes` does) is wrong
    here: on a hull a few nanometres to micrometres thick the facets that bound it
    sideways differ from its top plane by less than the rounding step, and merging
    them made the point-inside test accept points far away (issue 16)."""
    if len(vertices) < 4:
        return np.zeros((0, 4))
    try:
        eq = ConvexHull(vertices).equations
    except (QhullError, ValueError):
        return np.zeros((0, 4))
    _, first = np.unique(eq, axis=0, return_index=True)
    return np.ascontiguousarray(eq[np.sort(first)])


@dataclass(frozen=True)
class HullSet:
    """Hulls prepared for batched queries (world frame, metres).

    ids : tuple of str, one per hull.
    vertices : (N, 3) float64, every hull's vertices packed one after the other.
    offsets : (n + 1,) int64, hull j's vertices are `vertices[offsets[j]:offsets[j+1]]`.
    centers, radii : (n, 3), (n,) bounding spheres (AABB centre, farthest vertex).
    lo, hi : (n, 3) axis-aligned bounding boxes.
    planes : (Q, 4) float64, each hull's facet planes (unit outward normal n, offset c,
        n.x + c <= 0 inside) computed from its vertices, packed; used for the exact
        depth of points inside a hull. A flat hull has none.
    plane_offsets : (n + 1,) int64, hull j's planes are planes[plane_offsets[j]:...].
    """

    ids: tuple[str, ...]
    vertices: np.ndarray
    offsets: np.ndarray
    planes: np.ndarray
    plane_offsets: np.ndarray
    centers: np.ndarray
    radii: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    _cache: dict = field(default_factory=dict, compare=False, repr=False)

    def __len__(self) -> int:
        return len(self.ids)

    def hull_vertices(self, j: int) -> np.ndarray:
        """(k, 3) vertices of hull j (a view)."""
        return self.vertices[self.offsets[j] : self.offsets[j + 1]]

    @classmethod
    def from_vertices(
        cls, vertex_sets: Sequence[np.ndarray], ids: Sequence[str] | None = None
    ) -> HullSet:
        """HullSet of convex hulls given by vertex arrays ((k_j, 3) each, k_j >= 1)."""
        sets = [
            check_points(v, name=f"hull {j} vertices") for j, v in enumerate(vertex_sets)
        ]
        ids = tuple(str(i) for i in (ids if ids is not None else range(len(sets))))
        if len(ids) != len(sets):
            raise ValueError(f"ids: expected {len(sets)} ids, got {len(ids)}")
        counts = np.array([len(v) for v in sets], dtype=np.int64)
        offsets = np.zeros(len(sets) + 1, dtype=np.int64)
        offsets[1:] = np.cumsum(counts)
        verts = np.ascontiguousarray(np.concatenate(sets) if sets else np.zeros((0, 3)))
        lo = np.array([v.min(axis=0) for v in sets]).reshape(-1, 3)
        hi = np.array([v.max(axis=0) for v in sets]).reshape(-1, 3)
        centers = 0.5 * (lo + hi)
        radii = np.array(
            [
                np.sqrt(((v - c) ** 2).sum(axis=1).max())
                for v, c in zip(sets, centers, strict=True)
            ]
        ).reshape(-1)
        planes = [_facet_planes(v) for v in sets]
        plane_offsets = np.zeros(len(sets) + 1, dtype=np.int64)
        plane_offsets[1:] = np.cumsum([len(q) for q in planes])
        planes = np.ascontiguousarray(
            np.concatenate(planes) if planes else np.zeros((0, 4))
        )
        for a in (verts, offsets, planes, plane_offsets, lo, hi, centers, radii):
            a.setflags(write=False)
        return cls(ids, verts, offsets, planes, plane_offsets, centers, radii, lo, hi)

    @classmethod
    def from_hulls(cls, hulls: Sequence[Hull]) -> HullSet:
        """HullSet of `kinect2hull.hulls.Hull` objects (their vertices and ids)."""
        return cls.from_vertices([h.vertices for h in hulls], [h.id for h in hulls])

    def fcl_objects(self) -> list[Any]:
        """FCL convex objects of the hulls (None for a hull that spans no volume),
        built once and cached."""
        if "fcl" not in self._cache:
            from .fcl_backend import _require_fcl, convex_geometry, spans_volume

            fcl = _require_fcl()
            self._cache["fcl"] = [
                fcl.CollisionObject(
                    convex_geometry(self.hull_vertices(j)), fcl.Transform()
                )
                if spans_volume(self.hull_vertices(j))
                else None  # flat or < 4 points: the own engine answers (exact)
                for j in range(len(self))
            ]
        return self._cache["fcl"]


@dataclass(frozen=True)
class QueryResult:
    """Signed distances of every (robot primitive, hull) pair (metres, world frame).

    Rows: the `n_capsules` capsules first, then the `n_points` points; columns: hulls.
    distance : (P, H) float64, signed (< 0 overlap); +inf for pairs farther than
        activation_m (skipped).
    point_robot, point_hull : (P, H, 3) witness points on the primitive's and the
        hull's surface (closest when separated, deepest when overlapping); NaN if skipped.
    normal : (P, H, 3) unit normals pointing from the hull toward the primitive
        (`point_robot - point_hull == distance * normal`); NaN if skipped.
    status : (P, H) int8, contact.STATUS_* (3 = skipped by the broadphase).
    nearest_hull : (P,) int64, column of the nearest hull, -1 if every pair was skipped.
    nearest_distance : (P,) float64, its distance (+inf if none).
    activation_m : float, the activation distance the query used.
    """

    distance: np.ndarray
    point_robot: np.ndarray
    point_hull: np.ndarray
    normal: np.ndarray
    status: np.ndarray
    nearest_hull: np.ndarray
    nearest_distance: np.ndarray
    n_capsules: int
    n_points: int
    activation_m: float

    @property
    def evaluated(self) -> np.ndarray:
        """(P, H) bool: pairs whose distance was computed."""
        return self.status != STATUS_SKIPPED

    @property
    def colliding(self) -> np.ndarray:
        """(P, H) bool: pairs in contact or overlapping (signed distance <= 0)."""
        return self.distance <= 0.0

    @property
    def any_collision(self) -> bool:
        return bool(np.any(self.colliding))


def _as_f64(value: Any, shape_tail: tuple[int, ...], name: str) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim != len(shape_tail) + 1 or arr.shape[1:] != shape_tail:
        want = ", ".join(["n", *map(str, shape_tail)])
        raise ValueError(f"{name}: expected shape ({want}), got {arr.shape}")
    return arr


def _radii(value: Any, n: int, name: str) -> np.ndarray:
    if value is None:
        return np.zeros(n)
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim == 0:
        return np.full(n, float(arr))
    if arr.shape != (n,):
        raise ValueError(f"{name}: expected shape ({n},), got {arr.shape}")
    return arr


def _check_primitives(
    capsules: Any, capsule_radii: Any, points: Any, point_radii: Any
) -> tuple[np.ndarray, np.ndarray, int, int]:
    """Primitives as (P, 2, 3) segments (points repeated) and (P,) radii."""
    caps = (
        np.zeros((0, 2, 3)) if capsules is None else _as_f64(capsules, (2, 3), "capsules")
    )
    pts = np.zeros((0, 3)) if points is None else _as_f64(points, (3,), "points")
    k, m = caps.shape[0], pts.shape[0]
    prims = np.zeros((k + m, 2, 3))
    prims[:k] = caps
    prims[k:, 0] = pts
    prims[k:, 1] = pts
    radii = np.zeros(k + m)
    radii[:k] = _radii(capsule_radii, k, "capsule_radii")
    radii[k:] = _radii(point_radii, m, "point_radii")
    if not (np.isfinite(prims).all() and np.isfinite(radii).all()):
        raise ValueError("capsules/points/radii: hold NaN or inf")
    if (radii < 0).any():
        raise ValueError(f"radii: must be >= 0, got min {radii.min()}")
    _check_extent(prims, radii, None, None)
    return prims, radii, k, m


def _check_extent(a: Any, ra: Any, b: Any, rb: Any) -> None:
    """Refuse coordinates or radii beyond validate.MAX_ABS_COORD_M (their squares
    overflow float64 near 1e154, and the engines' results are then meaningless)."""
    named = ((a, "capsules/points"), (ra, "radii"), (b, "points"), (rb, "radii"))
    for arr, name in named:
        if arr is not None:
            with np.errstate(invalid="ignore"):
                check_coordinates(np.nan_to_num(np.asarray(arr)), name, ValueError)


def lower_bounds(hullset: HullSet, prims: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """(P, H) lower bounds on max(distance, 0) of segment primitives (P, 2, 3) with
    radii (P,) to each hull: max(bounding-sphere bound, AABB-gap bound). Same formula
    as the compiled broadphase."""
    p0 = prims[:, 0][:, None, :]
    t = (prims[:, 1] - prims[:, 0])[:, None, :]
    c = hullset.centers[None, :, :]
    tt = np.einsum("pij,pij->pi", t, t)
    u = np.where(tt > 0, np.einsum("phj,pij->ph", c - p0, t) / np.where(tt > 0, tt, 1), 0)
    u = np.clip(u, 0.0, 1.0)
    q = p0 + u[..., None] * t - c
    lb_sphere = np.sqrt((q**2).sum(axis=2)) - hullset.radii[None, :] - radii[:, None]
    plo = prims.min(axis=1) - radii[:, None]
    phi = prims.max(axis=1) + radii[:, None]
    gap = np.maximum(
        np.maximum(hullset.lo[None] - phi[:, None], plo[:, None] - hullset.hi[None]), 0.0
    )
    return np.maximum(lb_sphere, np.sqrt((gap**2).sum(axis=2)))


def query(
    hullset: HullSet,
    capsules: Any = None,
    capsule_radii: Any = None,
    points: Any = None,
    point_radii: Any = None,
    activation_m: float = QueryConfig.activation_m,
    backend: str = QueryConfig.backend,
    max_iterations: int = QueryConfig.max_iterations,
) -> QueryResult:
    """Signed distances of robot primitives to every hull of `hullset`.

    capsules : (k, 2, 3) segment end points, metres, world frame; capsule_radii : (k,).
    points : (m, 3) metres, world frame; point_radii : (m,) (default 0: bare points).
    activation_m : pairs provably farther than this are skipped (np.inf: none).
    backend : "gjk" (compiled, one call) or "fcl" (python-fcl pair by pair, same skips).
    """
    check_choice(backend, BACKENDS, "backend")
    act = float(activation_m)
    if not act >= 0:  # also refuses NaN
        raise ValueError(f"activation_m: must be >= 0 (or inf), got {activation_m!r}")
    if int(max_iterations) < 1:
        raise ValueError(f"max_iterations: must be >= 1, got {max_iterations!r}")
    if backend == "gjk":
        caps = (
            np.zeros((0, 2, 3))
            if capsules is None
            else _as_f64(capsules, (2, 3), "capsules")
        )
        pts = np.zeros((0, 3)) if points is None else _as_f64(points, (3,), "points")
        crad = _radii(capsule_radii, len(caps), "capsule_radii")
        prad = _radii(point_radii, len(pts), "point_radii")
        _check_extent(caps, crad, pts, prad)
        ok, dist, pr, ph, nrm, status, nearest, nearest_d = _kernels.query_all(
            hullset.vertices, hullset.offsets, hullset.planes, hullset.plane_offsets,
            hullset.centers, hullset.radii, hullset.lo, hullset.hi,
            caps, crad, pts, prad, act, int(max_iterations),
        )  # fmt: skip
        if not ok:
            _check_primitives(caps, crad, pts, prad)  # raises the precise message
        k, m = len(caps), len(pts)
    elif backend == "fcl":
        prims, radii, k, m = _check_primitives(
            capsules, capsule_radii, points, point_radii
        )
        P, H = len(prims), len(hullset)
        dist = np.full((P, H), np.inf)
        pr = np.full((P, H, 3), np.nan)
        ph = np.full((P, H, 3), np.nan)
        nrm = np.full((P, H, 3), np.nan)
        status = np.full((P, H), STATUS_SKIPPED, dtype=np.int8)
        if P and H:
            _query_fcl(hullset, prims, radii, act, dist, pr, ph, nrm, status)
        if H:
            nearest = np.argmin(dist, axis=1)
            nearest_d = dist[np.arange(P), nearest]
            nearest = np.where(np.isfinite(nearest_d), nearest, -1).astype(np.int64)
        else:
            nearest = np.full(P, -1, dtype=np.int64)
            nearest_d = np.full(P, np.inf)
    else:  # pragma: no cover - check_choice refused it
        raise ValueError(f"backend: unknown {backend!r}")
    for a in (dist, pr, ph, nrm, status, nearest, nearest_d):
        a.setflags(write=False)
    return QueryResult(dist, pr, ph, nrm, status, nearest, nearest_d, k, m, act)


def _query_fcl(hullset, prims, radii, act, dist, pr, ph, nrm, status) -> None:
    from .contact import signed_distance
    from .fcl_backend import _request, core_pair_distance, segment_object
    from .shapes import Capsule, Polytope

    hulls = hullset.fcl_objects()
    request = _request()
    todo = lower_bounds(hullset, prims, radii) <= act + _kernels.SKIP_SLACK_M
    for p in np.flatnonzero(todo.any(axis=1)):
        obj = segment_object(prims[p, 0], prims[p, 1])
        for h in np.flatnonzero(todo[p]):
            if hulls[h] is not None:
                d, pa, pb, n = core_pair_distance(
                    obj, float(radii[p]), hulls[h], 0.0, request
                )
            if hulls[h] is None or not np.all(np.isfinite(n)):
                # FCL cannot represent a flat hull, and gives no direction when the
                # cores touch exactly: the own engine answers these pairs (exact)
                c = signed_distance(
                    Capsule(prims[p, 0], prims[p, 1], float(radii[p])),
                    Polytope(hullset.hull_vertices(h)),
                )
                d, pa, pb, n = c.distance, c.point_a, c.point_b, c.normal
            if d > act:
                continue  # reported iff within activation, as in the compiled path
            dist[p, h] = d
            pr[p, h], ph[p, h], nrm[p, h] = pa, pb, n
            status[p, h] = 0 if d + radii[p] >= 0 else 1


def warm_up() -> None:
    """Load (or, on a fresh install, compile: ~20-40 s once, then cached on disk) the
    compiled kernels, so a controller's first cycle does not pay for it. Call once at
    start-up."""
    from .contact import signed_distance
    from .shapes import Point, Polytope

    cube = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float)
    hs = HullSet.from_vertices([cube])
    query(hs, np.array([[[0.5, 0.5, 0.5], [2.0, 0.5, 0.5]]]), [0.1], cube[:1] + 0.5, None)
    signed_distance(Point([0.5, 0.5, 0.5]), Polytope(cube))
