"""Convex hulls from Qhull without `scipy.spatial.ConvexHull`'s bookkeeping.

The segment stage runs Qhull a few thousand times per frame on small point sets
(completion, split cuts, trim candidates) and uses one thing of each hull: its vertex
indices or its facet planes. `ConvexHull` also computes the volume and area, the
neighbours, the bounds and a copy of the points; on those sets that is about a sixth
of its time. These helpers make the same Qhull run (scipy's `_Qhull` with the options
`ConvexHull` passes: mode "i", "Qt" required, the caller's options) and read only what
the caller asks for, so the answers are `ConvexHull`'s to the bit
(tests/test_qhull_direct.py checks them against it).

`_Qhull` is private to scipy (the class `ConvexHull` is built on); it is used here the
way `ConvexHull.__init__` and `ConvexHull._update` use it.

The same point set is often hulled more than once in a frame: a part's visible points
by its completion, then by the split cuts' scoring and the trim candidates of the
piece they stay (50 of the 496 vertex hulls of the TUM desk frame, all large).
`hull_vertex_index` keeps the last `_CACHE_SIZE` answers for sets of at least
`_CACHE_MIN_POINTS` points, keyed by their bytes: Qhull is deterministic, so a repeated
set gets the answer it would compute again.
"""

from __future__ import annotations

import threading
from collections import OrderedDict

import numpy as np

try:  # private to scipy: a release without it (or with another interface) falls
    # back to ConvexHull, which runs the same Qhull (`_probe` below)
    from scipy.spatial._qhull import _Qhull
except ImportError:  # pragma: no cover - depends on the scipy release
    _Qhull = None

_CACHE_SIZE = 32
"""Vertex answers kept (the sets repeat within one object's split, a few calls apart)."""
_CACHE_MIN_POINTS = 100
"""Smaller sets are not looked up (their Qhull run costs about what the key does)."""
_cache: OrderedDict = OrderedDict()
_cache_lock = threading.Lock()


def _convex_hull(points: np.ndarray, options: bytes):
    """`ConvexHull` with the same options (the fallback without `_Qhull`)."""
    from scipy.spatial import ConvexHull

    return ConvexHull(points, qhull_options=options.decode() if options else None)


def _probe() -> bool:
    """Whether `_Qhull` runs as this module uses it and answers as ConvexHull does."""
    if _Qhull is None:
        return False
    pts = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [0.2, 0.2, 0.2]], float)
    try:
        q = _run(pts, b"")
        try:
            simplices, _, eq, *_ = q.get_simplex_facet_array()
            q.volume_area()
        finally:
            q.close()
    except Exception:  # pragma: no cover - depends on the scipy release
        return False
    ch = _convex_hull(pts, b"")
    return bool(
        np.array_equal(np.unique(simplices), np.unique(ch.simplices))
        and np.array_equal(eq, ch.equations)
    )


def _run(points: np.ndarray, options: bytes):
    """Qhull of (n, d) points as `ConvexHull(points, qhull_options=...)` runs it,
    triangulated ("Qt"); raises `QhullError` as it does."""
    pts = np.ascontiguousarray(points, dtype=np.double)
    if pts.ndim != 2:
        raise ValueError(f"hull points: expected an (n, d) array, got shape {pts.shape}")
    q = _Qhull(b"i", pts, options, required_options=b"Qt")
    q.triangulate()
    return q


def hull_vertex_index(points: np.ndarray, options: bytes = b"") -> np.ndarray:
    """(k,) intc indices of the hull vertices of (n, 3) `points`, increasing:
    `ConvexHull(points).vertices` for 3-D points. Raises `QhullError` (flat, too few).
    Repeated large sets are answered from a small cache (module docstring)."""
    pts = np.ascontiguousarray(points, dtype=np.double)
    if pts.ndim != 2 or len(pts) < _CACHE_MIN_POINTS:
        return _vertex_index(pts, options)
    key = (pts.shape, options, pts.tobytes())
    with _cache_lock:
        hit = _cache.get(key)
        if hit is not None:
            _cache.move_to_end(key)
    if hit is not None:
        return hit.copy()
    idx = _vertex_index(pts, options)
    with _cache_lock:
        _cache[key] = idx
        while len(_cache) > _CACHE_SIZE:
            _cache.popitem(last=False)
    return idx.copy()


def _vertex_index(points: np.ndarray, options: bytes) -> np.ndarray:
    if not _DIRECT:
        return np.unique(_convex_hull(points, options).simplices)
    q = _run(points, options)
    try:
        simplices = q.get_simplex_facet_array()[0]
    finally:
        q.close()
    return np.unique(simplices)


def hull_equations(points: np.ndarray, options: bytes = b"") -> np.ndarray:
    """(m, d + 1) outward facet planes [n, offset] (n . x + offset <= 0 inside) of the
    hull of (n, d) `points`: `ConvexHull(points).equations`. Raises `QhullError`."""
    if not _DIRECT:
        return _convex_hull(points, options).equations
    q = _run(points, options)
    try:
        return q.get_simplex_facet_array()[2]
    finally:
        q.close()


def hull_equations_volume_area(
    points: np.ndarray, options: bytes = b""
) -> tuple[np.ndarray, float, float]:
    """(equations, volume, area) of the hull of (n, d) `points`, as `ConvexHull`'s
    `equations`, `volume` and `area`. Raises `QhullError`."""
    if not _DIRECT:
        ch = _convex_hull(points, options)
        return ch.equations, ch.volume, ch.area
    q = _run(points, options)
    try:
        eq = q.get_simplex_facet_array()[2]
        volume, area = q.volume_area()
    finally:
        q.close()
    return eq, volume, area


_DIRECT = _probe()
"""`_Qhull` is used directly (else every answer comes from ConvexHull)."""
