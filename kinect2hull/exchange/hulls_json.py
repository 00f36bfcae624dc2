"""`hulls.json` (schema "kinect2hull.hulls/1"): a hull set with V- and H-representation.

```
{"schema": "kinect2hull.hulls/1", "frame": "world", "units": "m",
 "hulls": [{"id", "object", "vertices", "faces", "planes", "centroid",
            "volume_m3", "n_points", "meta"}], ...extra top-level keys}
```
`planes` rows `[a, b, c, d]` have unit normals, `a x + b y + c z + d <= 0` inside.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..errors import DataError
from ..hulls import Hull
from .atomic import read_json_document, write_json_atomic

SCHEMA = "kinect2hull.hulls/1"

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


def hull_from_dict(d: dict[str, Any], where: str = "hull") -> Hull:
    """Inverse of `hull_to_dict`; DataError naming `where` on malformed input."""
    try:
        vertices = np.asarray(d["vertices"], dtype=np.float64).reshape(-1, 3)
        faces = np.asarray(d["faces"], dtype=np.int64).reshape(-1, 3)
        planes = np.asarray(d["planes"], dtype=np.float64).reshape(-1, 4)
        centroid = np.asarray(d.get("centroid", vertices.mean(axis=0)), dtype=np.float64)
        hid = str(d["id"])
        obj = int(d.get("object", 0))
        vol = float(d.get("volume_m3", 0.0))
        npts = int(d.get("n_points", 0))
    except (KeyError, TypeError, ValueError) as exc:
        raise DataError(f"{where}: malformed hull entry ({exc})") from None
    if not (np.all(np.isfinite(vertices)) and np.all(np.isfinite(planes))):
        raise DataError(f"{where}: hull {hid} holds NaN or inf")
    if len(vertices) < 4 or len(planes) < 4:
        raise DataError(f"{where}: hull {hid} has too few vertices or planes")
    if faces.size and (faces.min() < 0 or faces.max() >= len(vertices)):
        raise DataError(f"{where}: hull {hid} has face indices out of range")
    return Hull(
        hid, obj, vertices, faces, planes, centroid, vol, npts, dict(d.get("meta", {}))
    )


def hulls_document(hulls: list[Hull], **extra: Any) -> dict[str, Any]:
    """The full hulls.json document for `hulls` plus extra top-level keys."""
    doc: dict[str, Any] = {"schema": SCHEMA, "frame": "world", "units": "m"}
    doc.update(extra)
    doc["hulls"] = [hull_to_dict(h) for h in hulls]
    return doc


def write_hulls(path: str | Path, hulls: list[Hull], **extra: Any) -> Path:
    """Write hulls.json atomically."""
    return write_json_atomic(path, hulls_document(hulls, **extra))


def read_hulls(path: str | Path) -> tuple[list[Hull], dict[str, Any]]:
    """Read hulls.json; returns (hulls, the document without the "hulls" list)."""
    path = Path(path)
    doc = read_json_document(path, SCHEMA)
    if doc.get("units", "m") != "m" or not isinstance(doc.get("hulls"), list):
        raise DataError(f"{path}: expected units 'm' and a 'hulls' list")
    hulls = [hull_from_dict(h, where=str(path)) for h in doc["hulls"]]
    meta = {k: v for k, v in doc.items() if k != "hulls"}
    return hulls, meta
