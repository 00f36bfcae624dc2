"""Collision: signed distances between convex shapes and robot-vs-hulls queries.

- `shapes`: Polytope (also from a `Hull`), Sphere, Capsule, Box, Point, each a core
  vertex set plus a radius, with a support function.
- `signed_distance(a, b, backend="gjk"|"fcl") -> Contact`: one pair; own GJK with the
  signed-volumes sub-algorithm and EPA (`gjk.py`, compiled kernels in `_kernels.py`),
  or python-fcl (`fcl_backend.py`).
- `HullSet.from_hulls(hulls)` once, then `query(hullset, capsules, capsule_radii,
  points, point_radii, activation_m) -> QueryResult` every control cycle (call
  `warm_up()` once at start-up: the kernels are numba-compiled and cached on disk).

Sign and direction conventions: distance > 0 separated, < 0 overlapping (minus the
penetration depth); normals point from B (the hull) toward A (the robot primitive) and
`point_a - point_b == distance * normal`.
"""

from .batch import HullSet, QueryConfig, QueryResult, lower_bounds, query, warm_up
from .contact import (
    BACKENDS,
    MAX_ITERATIONS,
    STATUS_MAX_ITERATIONS,
    STATUS_NAMES,
    STATUS_OVERLAP,
    STATUS_SEPARATED,
    STATUS_SKIPPED,
    Contact,
    signed_distance,
)
from .shapes import Box, Capsule, Point, Polytope, Shape, Sphere, support

__all__ = [
    "BACKENDS",
    "MAX_ITERATIONS",
    "STATUS_MAX_ITERATIONS",
    "STATUS_NAMES",
    "STATUS_OVERLAP",
    "STATUS_SEPARATED",
    "STATUS_SKIPPED",
    "Box",
    "Capsule",
    "Contact",
    "HullSet",
    "Point",
    "Polytope",
    "QueryConfig",
    "QueryResult",
    "Shape",
    "Sphere",
    "lower_bounds",
    "query",
    "signed_distance",
    "support",
    "warm_up",
]
