"""`hulls.json` (schema "kinect2hull.hulls/2"): a hull set with V- and H-representation
and the scene's planar obstacles.

```
{"schema": "kinect2hull.hulls/2", "frame": "world", "units": "m",
 "hulls": [{"id", "object", "vertices", "faces", "planes", "centroid",
            "volume_m3", "n_points", "meta"}],
 "planes": [{"id", "normal", "offset", "polygon", "n_points", "kind", "meta"}],
 ...extra top-level keys}
```
Hull `planes` rows `[a, b, c, d]` have unit normals, `a x + b y + c z + d <= 0` inside.
The top-level `planes` are bounded planar obstacles (floor, walls, table tops): the same
inside convention `normal . x + offset <= 0` (behind the surface the camera saw), a
convex `polygon` on the plane (counter-clockwise about the normal) and a `kind` of
support|floor|wall|table|structure. Files of schema "kinect2hull.hulls/1" (no planes)
are still read.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from ..errors import DataError
from ..hulls import PLANE_KINDS, Hull, HullSet, PlanarObstacle
from ..validate import check_coordinates
from .atomic import read_json_document, write_json_atomic

SCHEMA = "kinect2hull.hulls/2"
#: Older schemas still read (the same document without planar obstacles).
READ_SCHEMAS = ("kinect2hull.hulls/1", SCHEMA)
#: A planar obstacle's normal must be unit to this tolerance and its polygon within
#: this distance (metres) of its plane.
PLANE_UNIT_TOL = 1e-6
PLANE_POLYGON_TOL_M = 1e-4

# Coordinates are written rounded to 1e-9 m (nanometres): far below sensor precision,
# and it keeps files byte-identical across platforms whose last-ulp arithmetic differs.
_DECIMALS = 9


def _r(a: np.ndarray) -> list:
    return np.round(np.asarray(a, dtype=np.float64), _DECIMALS).tolist()


def hull_to_dict(h: Hull) -> dict[str, Any]:
    """JSON-ready dict of one hull."""
    return {
        "id": h.id,
        "object": int(h.object),
        "vertices": _r(h.vertices),
        "faces": np.asarray(h.faces, dtype=np.int64).tolist(),
        "planes": _r(h.planes),
        "centroid": _r(h.centroid),
        "volume_m3": round(float(h.volume_m3), 12),
        "n_points": int(h.n_points),
        "meta": h.meta,
    }


def _rows(value: Any, cols: int, integer: bool = False) -> np.ndarray:
    """(k, cols) array of a JSON list of rows of numbers (not strings or booleans)."""
    ok = isinstance(value, list) and all(
        isinstance(r, list)
        and len(r) == cols
        and all(
            isinstance(x, int if integer else (int, float)) and not isinstance(x, bool)
            for x in r
        )
        for r in value
    )
    if not ok:
        kind = "integers" if integer else "numbers"
        raise ValueError(f"expected a list of rows of {cols} {kind}")
    return np.array(value, dtype=np.int64 if integer else np.float64).reshape(-1, cols)


def _field(d: dict[str, Any], key: str, kind: type, default: Any) -> Any:
    v = d.get(key, default)
    if isinstance(v, bool) or not isinstance(v, kind):
        raise ValueError(f"{key} must be {'an integer' if kind is int else 'a number'}")
    return v


def hull_from_dict(d: dict[str, Any], where: str = "hull") -> Hull:
    """Inverse of `hull_to_dict`; DataError naming `where` on malformed input."""
    hid = str(d.get("id", "?"))
    try:
        if not isinstance(d.get("id"), str):
            raise ValueError("id must be a string")
        vertices = _rows(d["vertices"], 3)
        faces = _rows(d["faces"], 3, integer=True)
        planes = _rows(d["planes"], 4)
        centroid = (
            _rows([d["centroid"]], 3)[0] if "centroid" in d else vertices.mean(axis=0)
        )
        obj = _field(d, "object", int, 0)
        vol = float(_field(d, "volume_m3", (int, float), 0.0))
        npts = _field(d, "n_points", int, 0)
    except KeyError as exc:
        raise DataError(f"{where}: hull {hid}: missing key {exc}") from None
    except (TypeError, ValueError) as exc:
        raise DataError(f"{where}: hull {hid}: malformed entry ({exc})") from None
    if not (np.all(np.isfinite(vertices)) and np.all(np.isfinite(planes))):
        raise DataError(f"{where}: hull {hid} holds NaN or inf")
    if len(vertices) < 4 or len(planes) < 4:
        raise DataError(f"{where}: hull {hid} has too few vertices or planes")
    if faces.size and (faces.min() < 0 or faces.max() >= len(vertices)):
        raise DataError(f"{where}: hull {hid} has face indices out of range")
    check_coordinates(vertices, f"{where}: hull {hid} vertices")
    meta = d.get("meta", {})
    if not isinstance(meta, dict) or obj < 0 or npts < 0 or not vol >= 0:
        raise DataError(
            f"{where}: hull {hid}: meta must be an object, object, n_points and "
            "volume_m3 >= 0"
        )
    return Hull(hid, obj, vertices, faces, planes, centroid, vol, npts, dict(meta))


def plane_to_dict(p: PlanarObstacle) -> dict[str, Any]:
    """JSON-ready dict of one planar obstacle."""
    return {
        "id": p.id,
        "kind": p.kind,
        "normal": _r(p.normal),
        "offset": round(float(p.offset), _DECIMALS),
        "polygon": _r(np.asarray(p.polygon).reshape(-1, 3)),
        "n_points": int(p.n_points),
        "meta": p.meta,
    }


def plane_from_dict(d: Any, where: str = "plane") -> PlanarObstacle:
    """Inverse of `plane_to_dict`; DataError naming `where` and the plane on malformed
    input (kind unknown, normal not unit, polygon off its plane or < 3 vertices)."""
    if not isinstance(d, dict):
        raise DataError(f"{where}: every entry of 'planes' must be an object")
    try:
        pid = str(d["id"])
        normal = np.asarray(d["normal"], dtype=np.float64).reshape(3)
        offset = float(d["offset"])
        poly = np.asarray(d["polygon"], dtype=np.float64).reshape(-1, 3)
        npts = int(d.get("n_points", 0))
        kind = str(d["kind"])
        meta = dict(d.get("meta", {}))
    except (KeyError, TypeError, ValueError) as exc:
        raise DataError(f"{where}: malformed plane entry ({exc})") from None
    if kind not in PLANE_KINDS:
        raise DataError(
            f"{where}: plane {pid}: kind must be one of {', '.join(PLANE_KINDS)}, "
            f"got {kind!r}"
        )
    if not (
        np.all(np.isfinite(normal)) and np.isfinite(offset) and np.all(np.isfinite(poly))
    ):
        raise DataError(f"{where}: plane {pid} holds NaN or inf")
    if abs(float(np.linalg.norm(normal)) - 1.0) > PLANE_UNIT_TOL:
        raise DataError(f"{where}: plane {pid}: normal is not a unit vector")
    if len(poly) < 3:
        raise DataError(f"{where}: plane {pid}: polygon needs at least 3 vertices")
    off = np.abs(poly @ normal + offset).max()
    if off > PLANE_POLYGON_TOL_M:
        raise DataError(f"{where}: plane {pid}: polygon lies {off:.3g} m off its plane")
    return PlanarObstacle(pid, normal, offset, poly, npts, kind, meta)


def planes_from_doc(doc: dict[str, Any], where: str) -> tuple[PlanarObstacle, ...]:
    """The planar obstacles of a hulls.json document (none in schema /1 files)."""
    raw = doc.get("planes", [])
    if not isinstance(raw, list):
        raise DataError(f"{where}: 'planes' must be a list")
    planes = tuple(plane_from_dict(d, where) for d in raw)
    ids = [p.id for p in planes]
    dup = next((i for i in ids if ids.count(i) > 1), None)
    if dup is not None:
        raise DataError(f"{where}: plane id {dup!r} appears more than once")
    return planes


def hulls_document(
    hulls: list[Hull], planes: tuple | list = (), **extra: Any
) -> dict[str, Any]:
    """The full hulls.json document for `hulls` and `planes` plus extra top-level keys."""
    doc: dict[str, Any] = {"schema": SCHEMA, "frame": "world", "units": "m"}
    doc.update(extra)
    doc["hulls"] = [hull_to_dict(h) for h in hulls]
    doc["planes"] = [plane_to_dict(p) for p in planes]
    return doc


def write_hulls(
    path: str | Path, hulls: list[Hull], planes: tuple | list = (), **extra: Any
) -> Path:
    """Write hulls.json atomically (hulls and planar obstacles)."""
    return write_json_atomic(path, hulls_document(hulls, planes, **extra))


def read_hull_set(path: str | Path, repair: bool = False) -> HullSet:
    """hulls.json as a HullSet: hulls, planar obstacles (none for /1 files), frame."""
    hulls, meta = read_hulls(path, repair=repair)
    return HullSet(
        tuple(hulls),
        planes_from_doc(meta, str(path)),
        str(meta.get("frame", "world")),
    )


def read_hulls(
    path: str | Path, repair: bool = False
) -> tuple[list[Hull], dict[str, Any]]:
    """Read hulls.json (schema /2 or /1); returns (hulls, the document without the
    "hulls" list; its "planes" are checked, see `planes_from_doc`).

    Every hull is checked for consistency (`hull_inconsistency`) and ids must be
    unique; DataError naming the file, the hull and the problem. With `repair`, faces
    and planes are first rebuilt from the vertices (`repair_hull`)."""
    path = Path(path)
    doc = read_json_document(path, READ_SCHEMAS)
    if doc.get("units", "m") != "m" or not isinstance(doc.get("hulls"), list):
        raise DataError(f"{path}: expected units 'm' and a 'hulls' list")
    if not all(isinstance(h, dict) for h in doc["hulls"]):
        raise DataError(f"{path}: every entry of 'hulls' must be an object")
    hulls = [hull_from_dict(h, where=str(path)) for h in doc["hulls"]]
    check_unique_ids(hulls, str(path))
    if repair:
        hulls = [repair_hull(h, str(path)) for h in hulls]
    for h in hulls:
        check_hull_consistency(h, str(path))
    planes_from_doc(doc, str(path))  # refuse malformed planar obstacles on every load
    meta = {k: v for k, v in doc.items() if k != "hulls"}
    return hulls, meta


# ---------------------------------------------------------------- consistency
# Checked on every load (issue 16): a hull whose planes disagree with its vertices
# makes `Hull.contains` and the distance engines (which use the vertices) disagree.

#: Distance within which a vertex counts as on a plane, metres. Files round
#: coordinates to 1e-9 m, so a consistent hull is ~1e-9 m off at worst; 1e-6 m is far
#: below sensor precision and far above that rounding.
CONSISTENCY_TOL_M = 1e-6


def check_unique_ids(hulls: list[Hull], where: str) -> None:
    """DataError naming the first repeated hull id (URDF/MJCF consumers need unique
    names: PyBullet silently drops one of two equal links, MuJoCo refuses the file)."""
    seen: set[str] = set()
    for h in hulls:
        if h.id in seen:
            raise DataError(f"{where}: hull id {h.id!r} appears more than once")
        seen.add(h.id)


def hull_inconsistency(h: Hull, tol_m: float = CONSISTENCY_TOL_M) -> str | None:
    """The first way the H-representation of `h` disagrees with its vertices, or None.

    Rules: unit plane normals; every vertex on or inside every plane (within tol_m);
    every plane touching the hull (some vertex within tol_m); every facet of the
    vertices' own convex hull bounding the planes' region too (within tol_m at the
    hull's size along its normal); every vertex a hull vertex (or on the boundary
    within tol_m); every non-degenerate face oriented outward."""
    v, p = h.vertices, h.planes
    norms = np.linalg.norm(p[:, :3], axis=1)
    bad = np.flatnonzero(np.abs(norms - 1.0) > 1e-6)
    if len(bad):
        return f"plane {int(bad[0])} has a normal of length {norms[bad[0]]:.6g}, not 1"
    val = v @ p[:, :3].T + p[:, 3]  # (k, q) signed distances of vertices to planes
    i, k = np.unravel_index(int(np.argmax(val)), val.shape)
    if val[i, k] > tol_m:
        return f"vertex {i} lies {val[i, k]:.3g} m outside plane {k}"
    gap = val.max(axis=0)
    if gap.min() < -tol_m:
        k = int(np.argmin(gap))
        return f"plane {k} is {-gap[k]:.3g} m away from every vertex (not touching)"
    try:
        ch = ConvexHull(v)
    except (QhullError, ValueError):
        return "vertices span no volume (flat or collinear)"
    # Each facet of the vertices' hull must bound the planes' region too: probe the
    # point at distance L along the facet's normal from its centroid; the facet's plane
    # gives exactly L there and no other plane can, so a plane set missing it falls
    # short (by L (1 - cos angle) for the nearest remaining normal). L is the facet's
    # smallest altitude: a missing facet lets the region bulge by about that width
    # times the angle, so a sliver facet (two vertices a fraction of a micrometre apart,
    # as rounding the written vertices to 1e-9 m can make) is no inconsistency, while a
    # missing side of a thin hull (the facets that bound it sideways) is.
    tri = v[ch.simplices]
    edges = np.stack(
        [tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 1], tri[:, 0] - tri[:, 2]]
    )
    longest = np.linalg.norm(edges, axis=2).max(axis=0)
    area2 = np.linalg.norm(np.cross(edges[0], edges[1]), axis=1)
    size = np.maximum(area2 / np.maximum(longest, 1e-300), tol_m)
    cen = tri.mean(axis=1)
    probe = cen + size[:, None] * ch.equations[:, :3]
    reach = (probe @ p[:, :3].T + p[:, 3]).max(axis=1)
    short = np.flatnonzero(reach < size - tol_m)
    if len(short):
        n = np.round(ch.equations[short[0], :3], 6).tolist()
        return (
            f"the planes do not bound the hull along {n} (a facet plane of the "
            "vertices' hull is missing)"
        )
    interior = np.setdiff1d(np.arange(len(v)), ch.vertices)
    if len(interior):
        depth = val[interior].max(axis=1)
        if depth.min() < -tol_m:
            j = int(interior[int(np.argmin(depth))])
            return f"vertex {j} is not a hull vertex ({-depth.min():.3g} m inside)"
    if h.faces.size:
        a, b, c = (v[h.faces[:, j]] for j in range(3))
        n = np.cross(b - a, c - a)
        area2 = np.linalg.norm(n, axis=1)
        ok = area2 > 1e-18
        side = np.einsum("ij,ij->i", n[ok], a[ok] - v.mean(axis=0)) / area2[ok]
        if len(side) and side.min() < -tol_m:
            f = int(np.flatnonzero(ok)[int(np.argmin(side))])
            return f"face {f} is oriented inward (its normal points into the hull)"
    return None


def check_hull_consistency(h: Hull, where: str) -> None:
    """DataError "FILE: hull ID: problem (rebuild with kinect2hull export --repair)"."""
    why = hull_inconsistency(h)
    if why is not None:
        raise DataError(
            f"{where}: hull {h.id}: {why}; rebuild planes and faces from the vertices "
            "with 'kinect2hull export HULLS --repair'"
        )


def repair_hull(h: Hull, where: str = "hull") -> Hull:
    """`h` with faces, planes, volume and centroid rebuilt from its vertices (interior
    vertices dropped); id, object, n_points and meta kept."""
    from ..hulls import hull_from_points

    try:
        return hull_from_points(h.vertices, h.id, h.object, h.n_points, h.meta)
    except DataError as exc:
        raise DataError(f"{where}: cannot repair: {exc}") from None
