"""Own GJK (signed-volumes sub-algorithm) + EPA signed distance between two shapes.

Thin wrapper over the compiled kernels in `_kernels.py`: shapes are reduced to their
cores (point, segment, polytope vertices), the cores' signed distance is computed
exactly for polytopes, and the radii are subtracted (exact for sphere-swept shapes).
"""

from __future__ import annotations

import numpy as np

from . import _kernels
from .results import MAX_ITERATIONS, Contact
from .shapes import Shape, check_shape


def gjk_distance(a: Shape, b: Shape, max_iterations: int = MAX_ITERATIONS) -> Contact:
    """Signed distance of `a` and `b` with own GJK/EPA; see `contact.Contact`."""
    check_shape(a, "a")
    check_shape(b, "b")
    if int(max_iterations) < 1:
        raise ValueError(f"max_iterations: must be >= 1, got {max_iterations!r}")
    out = np.zeros(10)
    # Same array types as the batched path (A writable, B read-only, C order), so the
    # compiled kernels are specialised once.
    core_a = np.array(a.core, dtype=np.float64, order="C")
    core_b = np.array(b.core, dtype=np.float64, order="C")
    core_b.setflags(write=False)
    status, iterations = _kernels.pair_distance(
        core_a, float(a.radius), core_b, float(b.radius), int(max_iterations), out
    )
    return Contact(
        distance=float(out[0]),
        point_a=out[1:4].copy(),
        point_b=out[4:7].copy(),
        normal=out[7:10].copy(),
        status=int(status),
        iterations=int(iterations),
    )
