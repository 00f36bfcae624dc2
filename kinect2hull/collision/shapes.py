"""Convex shapes given by support functions, as a core vertex set plus a radius.

Every shape is the Minkowski sum of a *core* (the convex hull of a small (k, 3) vertex
array: a point, a segment, 8 box corners, polytope vertices) with a ball of `radius`.
The support function is then `s(d) = argmax_{v in core} v.d + radius d/|d|`, which is
exact, and GJK runs on the cores with the radii subtracted afterwards. All lengths
are metres, all positions in one common frame ("world").
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..hulls import Hull
from ..validate import check_nonnegative, check_points, check_transform


def _vec3(value: Any, name: str) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float64).reshape(-1)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ValueError(
            f"{name}: expected 3 finite numbers, got {np.asarray(value).tolist()}"
        )
    return arr


def _frozen(arr: np.ndarray) -> np.ndarray:
    arr = np.ascontiguousarray(arr, dtype=np.float64)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True)
class Polytope:
    """Convex hull of `vertices` : (n, 3) float64, metres. Duplicates and interior or
    coplanar points are allowed (the support function ignores them); n >= 1."""

    vertices: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "vertices", _frozen(check_points(self.vertices, "vertices"))
        )

    @classmethod
    def from_hull(cls, hull: Hull) -> Polytope:
        """The polytope of a `kinect2hull.hulls.Hull` (its vertices, world frame)."""
        return cls(hull.vertices)

    @property
    def core(self) -> np.ndarray:
        return self.vertices

    @property
    def radius(self) -> float:
        return 0.0

    def support(self, direction: np.ndarray) -> np.ndarray:
        return support(self, direction)

    def transformed(self, a2b: np.ndarray) -> Polytope:
        t = check_transform(a2b, "a2b")
        return Polytope(self.vertices @ t[:3, :3].T + t[:3, 3])


@dataclass(frozen=True)
class Sphere:
    """Ball of `radius` (m, >= 0) about `center` (3,) metres."""

    center: np.ndarray
    radius: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", _frozen(_vec3(self.center, "center")))
        object.__setattr__(self, "radius", check_nonnegative(self.radius, "radius"))

    @property
    def core(self) -> np.ndarray:
        return self.center.reshape(1, 3)

    def support(self, direction: np.ndarray) -> np.ndarray:
        return support(self, direction)

    def transformed(self, a2b: np.ndarray) -> Sphere:
        t = check_transform(a2b, "a2b")
        return Sphere(t[:3, :3] @ self.center + t[:3, 3], self.radius)


@dataclass(frozen=True)
class Capsule:
    """Segment `p0`-`p1` (each (3,), metres) swept by a ball of `radius` (m, >= 0)."""

    p0: np.ndarray
    p1: np.ndarray
    radius: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "p0", _frozen(_vec3(self.p0, "p0")))
        object.__setattr__(self, "p1", _frozen(_vec3(self.p1, "p1")))
        object.__setattr__(self, "radius", check_nonnegative(self.radius, "radius"))

    @property
    def core(self) -> np.ndarray:
        return np.stack([self.p0, self.p1])

    def support(self, direction: np.ndarray) -> np.ndarray:
        return support(self, direction)

    def transformed(self, a2b: np.ndarray) -> Capsule:
        t = check_transform(a2b, "a2b")
        r, o = t[:3, :3], t[:3, 3]
        return Capsule(r @ self.p0 + o, r @ self.p1 + o, self.radius)


@dataclass(frozen=True)
class Box:
    """Box with pose `box2world` (4, 4) (its centre and axes) and `half_extents_m` (3,)
    (each >= 0, metres). Its core is its 8 corners, which is exact for a box."""

    box2world: np.ndarray
    half_extents_m: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "box2world", _frozen(check_transform(self.box2world)))
        h = _vec3(self.half_extents_m, "half_extents_m")
        if np.any(h < 0):
            raise ValueError(f"half_extents_m: must be >= 0, got {h.tolist()}")
        object.__setattr__(self, "half_extents_m", _frozen(h))

    @property
    def core(self) -> np.ndarray:
        signs = np.array(
            [[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float
        )
        local = signs * self.half_extents_m
        return local @ self.box2world[:3, :3].T + self.box2world[:3, 3]

    @property
    def radius(self) -> float:
        return 0.0

    def support(self, direction: np.ndarray) -> np.ndarray:
        """Analytic box support: centre + R (sign(R^T d) * h)."""
        d = _vec3(direction, "direction")
        rot, c = self.box2world[:3, :3], self.box2world[:3, 3]
        return c + rot @ (np.where(rot.T @ d >= 0, 1.0, -1.0) * self.half_extents_m)

    def transformed(self, a2b: np.ndarray) -> Box:
        t = check_transform(a2b, "a2b")
        return Box(t @ self.box2world, self.half_extents_m)


@dataclass(frozen=True)
class Point:
    """A single point `position` (3,), metres."""

    position: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "position", _frozen(_vec3(self.position, "position")))

    @property
    def core(self) -> np.ndarray:
        return self.position.reshape(1, 3)

    @property
    def radius(self) -> float:
        return 0.0

    def support(self, direction: np.ndarray) -> np.ndarray:
        return self.position.copy()

    def transformed(self, a2b: np.ndarray) -> Point:
        t = check_transform(a2b, "a2b")
        return Point(t[:3, :3] @ self.position + t[:3, 3])


Shape = Polytope | Sphere | Capsule | Box | Point
SHAPE_TYPES = (Polytope, Sphere, Capsule, Box, Point)


def support(shape: Shape, direction: np.ndarray) -> np.ndarray:
    """Support point (3,) of `shape` in `direction` (3,): the farthest point along it."""
    d = _vec3(direction, "direction")
    core = shape.core
    p = core[int(np.argmax(core @ d))]
    n = float(np.linalg.norm(d))
    if shape.radius > 0 and n > 0:
        p = p + shape.radius * d / n
    return p


def check_shape(shape: Any, name: str = "shape") -> Shape:
    """Return `shape` if it is one of the collision shapes, else raise ValueError."""
    if not isinstance(shape, SHAPE_TYPES):
        names = ", ".join(t.__name__ for t in SHAPE_TYPES)
        raise ValueError(f"{name}: expected one of {names}, got {type(shape).__name__}")
    return shape
