"""The backend-independent entry point `signed_distance` (the result type `Contact` and
the status codes live in `results`, below the backends; re-exported here)."""

from __future__ import annotations

from ..validate import check_choice
from .results import (  # noqa: F401 (re-exported)
    BACKENDS,
    MAX_ITERATIONS,
    STATUS_MAX_ITERATIONS,
    STATUS_NAMES,
    STATUS_OVERLAP,
    STATUS_SEPARATED,
    STATUS_SKIPPED,
    Contact,
)
from .shapes import Shape, check_shape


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
