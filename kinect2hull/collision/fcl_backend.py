"""python-fcl backend behind the same interface as the own GJK (`signed_distance`).

Traps handled here (REFERENCE §5): `fcl.Convex` wants faces flattened as
`[3, i, j, k, ...]`, counter-clockwise seen from outside (FCL does not check), and
`enable_signed_distance=True` (without it any overlap returns -1). FCL treats spheres
and capsules as smooth shapes inside its GJK and is then only accurate to ~1e-5 m,
so, as in the own engine, it is given the *cores* (a zero-radius sphere, a
zero-radius capsule = segment) and the radii are subtracted here, which is exact.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .results import Contact
from .shapes import Box, Capsule, Point, Polytope, Shape, Sphere, check_shape

try:  # optional at import time; fails on use with the install command
    import fcl as _fcl
except ImportError:  # pragma: no cover - python-fcl is a declared dependency
    _fcl = None


def _require_fcl() -> Any:
    if _fcl is None:  # pragma: no cover
        raise ImportError("the fcl backend needs python-fcl: pip install python-fcl")
    return _fcl


def oriented_hull_faces(vertices: np.ndarray) -> np.ndarray:
    """(m, 3) int64 triangles of the convex hull of `vertices`, counter-clockwise seen
    from outside. Raises ValueError when the vertices span no volume."""
    from scipy.spatial import ConvexHull, QhullError

    v = np.asarray(vertices, dtype=np.float64)
    try:
        ch = ConvexHull(v)
    except (QhullError, ValueError):
        try:  # coplanar-ish input: joggle; faces still index the original vertices
            ch = ConvexHull(v, qhull_options="QJ")
        except (QhullError, ValueError) as exc:
            raise ValueError(f"fcl backend: polytope spans no volume ({exc})") from None
    faces = ch.simplices.astype(np.int64)
    inner = v[np.unique(faces)].mean(axis=0)
    a, b, c = v[faces[:, 0]], v[faces[:, 1]], v[faces[:, 2]]
    flip = np.einsum("ij,ij->i", np.cross(b - a, c - a), a - inner) < 0
    faces[flip] = faces[flip][:, [0, 2, 1]]
    return faces


def convex_geometry(vertices: np.ndarray) -> Any:
    """`fcl.Convex` of the convex hull of (n, 3) vertices (metres)."""
    fcl = _require_fcl()
    v = np.ascontiguousarray(vertices, dtype=np.float64)
    faces = oriented_hull_faces(v)
    flat = np.hstack([np.full((len(faces), 1), 3, np.int64), faces]).ravel()
    return fcl.Convex(v, len(faces), flat)


def _z_to(direction: np.ndarray) -> np.ndarray:
    """(3, 3) rotation taking +z to the unit `direction`."""
    z = np.array([0.0, 0.0, 1.0])
    c = float(z @ direction)
    if c > 1.0 - 1e-12:
        return np.eye(3)
    if c < -1.0 + 1e-12:
        return np.diag([1.0, -1.0, -1.0])
    axis = np.cross(z, direction)
    s = float(np.linalg.norm(axis))
    k = axis / s
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + s * kx + (1.0 - c) * (kx @ kx)


def segment_object(p0: np.ndarray, p1: np.ndarray) -> Any:
    """FCL object of a segment (zero-radius capsule), or a point if p0 == p1."""
    fcl = _require_fcl()
    p0 = np.asarray(p0, dtype=np.float64)
    p1 = np.asarray(p1, dtype=np.float64)
    axis = p1 - p0
    length = float(np.linalg.norm(axis))
    mid = 0.5 * (p0 + p1)
    if length <= 0.0:
        return fcl.CollisionObject(fcl.Sphere(0.0), fcl.Transform(mid))
    rot = _z_to(axis / length)
    return fcl.CollisionObject(fcl.Capsule(0.0, length), fcl.Transform(rot, mid))


def spans_volume(vertices: np.ndarray) -> bool:
    """True when (n, 3) vertices have a convex hull with volume (Qhull, no joggle).

    FCL's Convex gives wrong distances on flat sets (its support walk on a flat
    polygon stops at a vertex instead of an edge: 2.136 instead of 2.121 m in the
    test), and Qhull refuses fewer than 4 points, so pairs with such a polytope are
    computed by the own engine (exact on them) instead."""
    from scipy.spatial import ConvexHull, QhullError

    v = np.asarray(vertices, dtype=np.float64)
    if len(v) < 4:
        return False
    try:
        ConvexHull(v)
    except (QhullError, ValueError):
        return False
    return True


def core_object(shape: Shape) -> tuple[Any, float]:
    """(fcl.CollisionObject of the shape's core, the shape's radius); the object is
    None for a polytope that spans no volume (see `spans_volume`)."""
    fcl = _require_fcl()
    check_shape(shape)
    if isinstance(shape, (Sphere, Point)):
        center = shape.center if isinstance(shape, Sphere) else shape.position
        obj = fcl.CollisionObject(fcl.Sphere(0.0), fcl.Transform(np.array(center)))
        return obj, float(shape.radius)
    elif isinstance(shape, Capsule):
        return segment_object(shape.p0, shape.p1), float(shape.radius)
    elif isinstance(shape, Box):
        t = shape.box2world
        geom = fcl.Box(*(2.0 * shape.half_extents_m))
        return fcl.CollisionObject(
            geom, fcl.Transform(t[:3, :3].copy(), t[:3, 3].copy())
        ), 0.0
    elif isinstance(shape, Polytope):
        if not spans_volume(shape.vertices):
            return None, 0.0
        return fcl.CollisionObject(convex_geometry(shape.vertices), fcl.Transform()), 0.0
    else:  # pragma: no cover - check_shape refused it
        raise ValueError(f"fcl backend: unsupported shape {type(shape).__name__}")


def _request() -> Any:
    fcl = _require_fcl()
    return fcl.DistanceRequest(enable_nearest_points=True, enable_signed_distance=True)


def core_pair_distance(
    obj_a: Any, ra: float, obj_b: Any, rb: float, request: Any = None
) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
    """(distance, point_a, point_b, normal) for two FCL core objects plus radii."""
    fcl = _require_fcl()
    res = fcl.DistanceResult()
    d = float(fcl.distance(obj_a, obj_b, request or _request(), res))
    pa = np.array(res.nearest_points[0], dtype=np.float64)
    pb = np.array(res.nearest_points[1], dtype=np.float64)
    diff = pa - pb
    nd = float(np.linalg.norm(diff))
    if abs(d) > 0.0 and nd > 0.0:
        # FCL's nearest points satisfy pa - pb = d * n with n from B toward A
        normal = diff / nd * (1.0 if d > 0 else -1.0)
    else:
        normal = np.array([np.nan, np.nan, np.nan])
    if ra > 0.0 or rb > 0.0:
        n = np.nan_to_num(normal)
        pa = pa - ra * n
        pb = pb + rb * n
    return d - ra - rb, pa, pb, normal


def fcl_distance(a: Shape, b: Shape) -> Contact:
    """Signed distance of `a` and `b` computed by python-fcl; see `contact.Contact`.

    Two cases FCL cannot answer go to the own engine (exact on them), so both
    backends accept the same shapes and always give a finite normal: a polytope that
    spans no volume (fewer than 4 points, flat or collinear), and cores that touch or
    cross exactly (FCL then returns equal witness points and no direction, e.g. two
    capsules whose axes cross).
    """
    obj_a, ra = core_object(a)
    obj_b, rb = core_object(b)
    if obj_a is None or obj_b is None:
        return _own_distance(a, b)
    d, pa, pb, n = core_pair_distance(obj_a, ra, obj_b, rb)
    if not np.all(np.isfinite(n)):
        return _own_distance(a, b)
    status = 0 if d + ra + rb >= 0 else 1
    return Contact(d, pa, pb, n, status, 0)


def _own_distance(a: Shape, b: Shape) -> Contact:
    from .gjk import gjk_distance

    return gjk_distance(a, b)
