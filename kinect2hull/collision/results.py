"""Result type and status codes shared by the distance backends (`gjk`, `fcl_backend`)
and the dispatcher `contact.signed_distance`: the layer below all of them, so that
none imports another to learn what it returns."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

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
