"""Python API for other programs: depth arrays to hulls, distances, saving, frames.

```
import kinect2hull
hulls = kinect2hull.load_hulls("out/demo/hulls.json")      # HullSet (a sequence of Hull)
d = kinect2hull.distances(hulls, points=[[0.5, 0.0, 0.2]])  # Distances, metres
in_base = hulls.transformed(world2base)                     # another frame
kinect2hull.save_hulls("obstacles.urdf", in_base)           # format from the suffix
```

`hulls_from_depth(depth, camera)` runs filter + segment on an in-memory depth image.
Everything is world frame (the camera's `camera2world` target) and metres.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import ConfigError, DataError
from .hulls import Hull, HullSet

log = logging.getLogger("kinect2hull")

#: save_hulls: format by file suffix
_SUFFIX_FORMAT = {
    ".json": "json",
    ".obj": "obj",
    ".xml": "mjcf",
    ".mjcf": "mjcf",
    ".urdf": "urdf",
    ".glb": "glb",
    ".scene": "moveit-scene",
}


def _default_filter():
    from .config import FilterConfig

    return FilterConfig()


def _default_segment():
    from .segment import SegmentConfig

    return SegmentConfig()


@dataclass(frozen=True)
class HullsConfig:
    """Settings of `hulls_from_depth`: the filter and segment stage configurations (the
    same dataclasses the CLI options and TOML recipes map onto) and the seed."""

    filter: Any = field(default_factory=_default_filter)
    """kinect2hull.config.FilterConfig."""
    segment: Any = field(default_factory=_default_segment)
    """kinect2hull.segment.SegmentConfig."""
    seed: int = 0
    """Seed of every random step (RANSAC, completion): same seed, same hulls."""


def _as_camera(camera: Any):
    from .camera import Camera

    if isinstance(camera, Camera):
        return camera
    if isinstance(camera, dict):
        from .exchange.camera_json import camera_from_dict

        return camera_from_dict(camera, "camera")
    if isinstance(camera, (str, Path)):
        from .exchange.camera_json import read_camera

        return read_camera(camera)
    raise ConfigError(
        f"camera: expected a kinect2hull.camera.Camera, a camera.json dict or path, "
        f"got {type(camera).__name__}"
    )


def hulls_from_depth(
    depth: np.ndarray,
    camera: Any,
    config: HullsConfig | None = None,
    color: np.ndarray | None = None,
) -> HullSet:
    """Convex hulls of the objects seen in one depth image.

    depth : (h, w) integer raw depth (`camera.depth_scale` units per metre, e.g. uint16
        millimetres) or floating-point metres (e.g. a ROS 32FC1 image); 0, NaN and
        values beyond `camera.depth_trunc_m` are no measurement.
    camera : kinect2hull.camera.Camera, a camera.json dict, or a path to one; its
        `camera2world` places the hulls in the world frame.
    config : HullsConfig (defaults: the CLI's defaults, seed 0).
    color : optional (h, w, 3) uint8 RGB (not needed for the hulls).

    Returns a HullSet in the world frame, metres: the hulls and the planar obstacles
    (support, floor, walls) as scan-to-hulls writes them. An empty scene (nothing
    above the support plane) gives an empty HullSet and a warning on the "kinect2hull"
    logger, as the CLI does. Raises DataError for unusable input (wrong size, no
    valid depth).
    """
    from dataclasses import replace

    from .errors import NoObjectsError
    from .filters import filter_cloud
    from .ingest import cloud_from_depth
    from .pipeline import _segment

    cfg = config if config is not None else HullsConfig()
    cam = _as_camera(camera)
    arr = np.asarray(depth)
    if arr.ndim != 2:
        raise DataError(f"depth: expected an (h, w) image, got shape {arr.shape}")
    if np.issubdtype(arr.dtype, np.floating):
        cam = replace(cam, depth_scale=1.0)  # already metres
    elif not np.issubdtype(arr.dtype, np.integer):
        raise DataError(f"depth: expected integer or float values, got {arr.dtype}")
    cloud = cloud_from_depth(arr, cam, None if color is None else np.asarray(color))
    try:
        res = filter_cloud(cloud, cfg.filter, np.random.default_rng(cfg.seed))
    except NoObjectsError as exc:
        log.warning("hulls_from_depth: empty scene: %s", exc)
        return HullSet()
    _, dec = _segment(cloud, res.objects, res.support_plane, cfg.segment, cfg.seed)
    return HullSet(tuple(dec.hulls), tuple(getattr(res, "planes", ()) or ()))


def load_hulls(path: str | Path) -> HullSet:
    """The hulls of a hulls.json file, or of the hulls.json inside a result folder.

    Returns a HullSet (indexable and iterable like a list of `Hull`). Each `Hull` has
    vertices (k, 3), outward faces (m, 3), deduplicated planes (p, 4) with
    `n . x + d <= 0` inside, centroid, volume and provenance `meta` (method,
    completion, margin). World frame, metres. Raises DataError on unreadable files.
    """
    from .exchange.hulls_json import read_hulls

    p = Path(path)
    if p.is_dir():
        p = p / "hulls.json"
        if not p.is_file():
            raise DataError(f"{path}: folder holds no hulls.json")
    hulls, doc = read_hulls(p)
    from .exchange.hulls_json import planes_from_doc

    planes = planes_from_doc(doc, str(p))
    return HullSet(tuple(hulls), planes, frame=str(doc.get("frame", "world")))


def save_hulls(path: str | Path, hulls: Sequence[Hull], fmt: str | None = None) -> Path:
    """Write `hulls` (a HullSet or list of Hull) to `path`, atomically.

    fmt : "json", "obj", "mjcf", "urdf", "glb" or "moveit-scene"; by default from the
        suffix (.json, .obj, .xml/.mjcf, .urdf, .glb, .scene). Returns `path`.
    """
    from .exchange.mesh_formats import FORMATS, write_hull_file

    path = Path(path)
    if fmt is None:
        fmt = _SUFFIX_FORMAT.get(path.suffix.lower())
        if fmt is None:
            raise ConfigError(
                f"{path}: unknown suffix; use one of {', '.join(_SUFFIX_FORMAT)} "
                "or pass fmt="
            )
    if fmt not in FORMATS:
        raise ConfigError(f"fmt: expected one of {', '.join(FORMATS)}, got {fmt!r}")
    extra = {}
    if fmt == "json" and isinstance(hulls, HullSet) and hulls.frame != "world":
        extra["frame"] = hulls.frame  # the file says which frame it is in
    write_hull_file(path, list(hulls), fmt, planes=getattr(hulls, "planes", ()), **extra)
    return path


@dataclass(frozen=True)
class Distances:
    """Signed distances from query primitives (rows) to hulls (columns), metres.

    kinds : ("point" | "sphere" | "capsule", ...) per row, in the order given:
        points, then spheres, then capsules.
    hull_ids : id of each column.
    distance : (P, H) signed (< 0 overlap, minus the penetration depth).
    point_query, point_hull : (P, H, 3) witness points on the primitive's and the
        hull's surface; `point_query - point_hull == distance * normal`.
    normal : (P, H, 3) unit normals from the hull toward the primitive.
    """

    kinds: tuple[str, ...]
    hull_ids: tuple[str, ...]
    distance: np.ndarray
    point_query: np.ndarray
    point_hull: np.ndarray
    normal: np.ndarray

    @property
    def nearest(self) -> np.ndarray:
        """(P,) column of each row's nearest hull (-1 when there are no hulls)."""
        if self.distance.shape[1] == 0:
            return np.full(len(self.kinds), -1, dtype=np.int64)
        return np.argmin(self.distance, axis=1)

    @property
    def min_distance(self) -> np.ndarray:
        """(P,) distance of each row to its nearest hull (+inf when there are none)."""
        if self.distance.shape[1] == 0:
            return np.full(len(self.kinds), np.inf)
        return self.distance.min(axis=1)

    @property
    def colliding(self) -> np.ndarray:
        """(P, H) bool: touching or overlapping (distance <= 0)."""
        return self.distance <= 0.0


def _rows(value: Any, width: int, name: str) -> np.ndarray:
    if value is None:
        return np.zeros((0, width))
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim == 1 and arr.size == width:
        arr = arr.reshape(1, width)
    if arr.ndim != 2 or arr.shape[1] != width:
        raise DataError(f"{name}: expected shape (n, {width}), got {arr.shape}")
    if not np.isfinite(arr).all():
        raise DataError(f"{name}: holds NaN or inf")
    return arr


def distances(
    hulls: Sequence[Hull],
    points: Any = None,
    *,
    spheres: Any = None,
    capsules: Any = None,
    backend: str = "gjk",
) -> Distances:
    """Exact signed distances of every primitive to every hull (as `kinect2hull check`).

    points : (n, 3) metres; spheres : (n, 4) rows x, y, z, r; capsules : (n, 7) rows
    x0, y0, z0, x1, y1, z1, r (segment end points and radius). Same frame as the hulls.
    backend : "gjk" (own compiled GJK/EPA) or "fcl".
    """
    from .collision import HullSet as PackedHulls
    from .collision import query

    hull_list = list(hulls)
    pts, sph, cap = (
        _rows(points, 3, "points"),
        _rows(spheres, 4, "spheres"),
        _rows(capsules, 7, "capsules"),
    )
    if (sph[:, 3] < 0).any() or (cap[:, 6] < 0).any():
        raise DataError("spheres/capsules: radii must be >= 0")
    kinds = ("point",) * len(pts) + ("sphere",) * len(sph) + ("capsule",) * len(cap)
    if not kinds:
        raise ConfigError("distances: give points, spheres or capsules")
    ids = tuple(h.id for h in hull_list)
    if not hull_list:
        n = len(kinds)
        z = np.zeros((n, 0))
        return Distances(kinds, ids, z, np.zeros((n, 0, 3)), np.zeros((n, 0, 3)),
                         np.zeros((n, 0, 3)))  # fmt: skip
    res = query(
        PackedHulls.from_hulls(hull_list),
        cap[:, :6].reshape(-1, 2, 3) if len(cap) else None,
        cap[:, 6] if len(cap) else None,
        np.concatenate([pts, sph[:, :3]]),
        np.concatenate([np.zeros(len(pts)), sph[:, 3]]),
        activation_m=np.inf,
        backend=backend,
    )
    k = len(cap)  # the query puts capsules first; return rows in the order given
    order = np.r_[np.arange(k, len(kinds)), np.arange(k)]
    return Distances(
        kinds,
        ids,
        res.distance[order],
        res.point_robot[order],
        res.point_hull[order],
        res.normal[order],
    )
