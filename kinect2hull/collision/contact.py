"""Result of one pair query and the backend-independent entry point `signed_distance`."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..validate import check_choice
from .shapes import Shape, check_shape

BACKENDS = ("gjk", "fcl")

#: Result status codes (same values as the compiled kernels and `QueryResult.status`).
STATUS_SEPARATED = 0
STATUS_OVERLAP = 1
STATUS_MAX_ITERATIONS = 2
STATUS_SKIPPED = 3
STATUS_NAMES = {0: "separated", 1: "overlap", 2: "max_iterations", 3: "skipped"}

#: GJK / EPA iteration bound. GJK on polytopes stops on a repeated support vertex pair
#: (3,000 random 64-vertex pairs needed at most 10 steps); EPA adds one Minkowski vertex
#: per step, and its face capacity is sized from this bound.
MAX_ITERATIONS = 128


@dataclass(frozen=True)
class Contact:
    """Signed distance between shapes A and B (metres, common frame).

    distance : float, > 0 separated, 0 touching, < 0 overlapping (minus the
        penetration depth: the shortest translation of A that separates them).
    point_a, point_b : (3,) float64, witness points on the surfaces of A and B:
        the closest points when separated, the deepest points when overlapping.
    normal : (3,) float64 unit vector from B toward A, with
        `point_a - point_b == distance * normal`; moving A along it increases the
        distance. Arbitrary but unit when the cores touch exactly.
    status : int, STATUS_SEPARATED / STATUS_OVERLAP (cores overlap, depth by EPA) /
        STATUS_MAX_ITERATIONS (bound hit; the result is the best one reached).
    iterations : int, GJK iterations (0 for the fcl backend).
    """

    distance: float
    point_a: np.ndarray
    point_b: np.ndarray
    normal: np.ndarray
    status: int
    iterations: int

    @property
    def status_name(self) -> str:
        return STATUS_NAMES[self.status]


def signed_distance(
    a: Shape, b: Shape, backend: str = "gjk", max_iterations: int = MAX_ITERATIONS
) -> Contact:
    """Signed distance, witness points and normal of shapes `a`, `b` (see `Contact`).

    backend : "gjk" (own compiled GJK/EPA) or "fcl" (python-fcl, signed distance).
    """
    check_shape(a, "a")
    check_shape(b, "b")
    check_choice(backend, BACKENDS, "backend")
    if backend == "gjk":
        from .gjk import gjk_distance

        return gjk_distance(a, b, max_iterations=max_iterations)
    elif backend == "fcl":
        from .fcl_backend import fcl_distance

        return fcl_distance(a, b)
    else:  # pragma: no cover - check_choice already refused it
        raise ValueError(f"backend: unknown {backend!r}")
