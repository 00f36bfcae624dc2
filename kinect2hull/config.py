"""Frozen stage configurations. The CLI takes its defaults from here; TOML recipes in
`pipelines/` map their tables onto these dataclasses by field name.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from .constants import KINECT_V1_MIN_DEPTH_M
from .errors import ConfigError
from .validate import GE0, GE1, GT0, Range, check_fields, check_known_keys


@dataclass(frozen=True)
class IngestConfig:
    """How a frame is read."""

    depth_scale: float | None = None
    """Raw depth units per metre; overrides camera.json (1000 mm PNG, 5000 TUM)."""
    intrinsics: tuple[float, float, float, float] | None = None
    """(fx, fy, cx, cy) in pixels; overrides camera.json."""

    def __post_init__(self) -> None:
        check_fields(self, "ingest", {"depth_scale": GT0})
        k = self.intrinsics
        if k is not None and (min(k[:2]) <= 0 or min(k[2:]) < 0):
            raise ConfigError(
                f"ingest intrinsics: fx, fy must be > 0 and cx, cy >= 0 (pixels), got "
                f"{list(k)}"
            )


@dataclass(frozen=True)
class FilterConfig:
    """Spurious-point filtering and object extraction. Lengths in metres."""

    min_depth_m: float = KINECT_V1_MIN_DEPTH_M
    """Nearest valid depth; the Kinect v1 measures nothing closer (Nguyen 2012)."""
    max_depth_m: float = 3.5
    """Farthest depth kept; noise grows as z^2 (sigma ~2.6 cm at 3.5 m)."""
    flying_pixels: bool = True
    """Remove mixed pixels at depth edges on the organised image."""
    flying_k_sigma: float = 3.0
    """Depth-jump threshold in axial noise standard deviations."""
    flying_radius_px: int = 2
    """Largest neighbour offset (pixels) of the between-fg-and-bg test."""
    flying_max_slope_deg: float = 80.0
    """Surfaces tilted less than this from facing the camera are never flagged."""
    flying_dilate_px: int = 0
    """Grow the flying-pixel mask by this many pixels (0: keep true edge pixels)."""
    workspace_min_m: tuple[float, float, float] | None = None
    """Lower corner of the world-frame workspace box (None: no box)."""
    workspace_max_m: tuple[float, float, float] | None = None
    """Upper corner of the world-frame workspace box (None: no box)."""
    voxel_size_m: float = 0.005
    """Voxel edge for downsampling (~2 px at 1.3 m for a Kinect v1)."""
    grid_stride: int = 2
    """Organised clouds: outliers, plane and clustering run on every n-th pixel in u
    and v; labels are then carried back to every pixel."""
    window_px: int = 1
    """Organised clouds: image-window radius (grid pixels) for neighbour searches; 1
    gives the 8-neighbourhood, ~6 mm apart at 1.5 m with grid_stride 2."""
    statistical_k: int = 8
    """Neighbours for statistical outlier removal (0 disables); organised clouds use at
    most the (2 window_px + 1)^2 - 1 window neighbours."""
    statistical_std_ratio: float = 3.0
    """Points farther than mean + ratio * std of the k-NN distance are removed."""
    radius_m: float = 0.015
    """Radius for radius outlier removal."""
    radius_min_neighbors: int = 4
    """Minimum neighbours within radius_m (0 disables)."""
    support_plane: bool = True
    """Find and remove the support plane (table/floor) by RANSAC."""
    support_up: tuple[float, float, float] | None = None
    """World-frame up direction; when set the support must be within plane_max_tilt_deg
    of horizontal. None accepts the dominant plane of any orientation."""
    plane_threshold_m: float = 0.012
    """RANSAC inlier distance (~3 sigma of Kinect noise at 1.5 m plus quantisation)."""
    plane_clearance_m: float = 0.012
    """Points closer than this above the plane are removed with it."""
    plane_iterations: int = 256
    """RANSAC hypotheses (scored together, vectorised)."""
    plane_max_tilt_deg: float = 30.0
    """Allowed tilt of the support from `support_up`."""
    plane_min_points: int = 200
    """A plane with fewer inliers is not a support surface."""
    upright_max_tilt_deg: float = 40.0
    """Without a pose or support_up: the support's normal is within this of the image's
    up (camera -y); images are upright within ~35 deg, plus fit noise."""
    structure_planes: bool = True
    """Also detect walls, other floors/table tops and large planar structures; they are
    removed from the objects and written to hulls.json as planar obstacles."""
    structure_min_area_m2: float = 0.3
    """A connected planar patch of at least this area is a structure, not an object."""
    max_planes: int = 8
    """At most this many planes (support included) per frame."""
    cluster_tolerance_m: float = 0.02
    """Points closer than this belong to the same object (4 voxels); with
    cluster_depth_adaptive the floor of a tolerance that grows with depth."""
    cluster_depth_adaptive: bool = True
    """Organised clouds: per pixel pair the tolerance is max(cluster_tolerance_m,
    cluster_k_sigma sigma_z(z) + q(z) + 2 neighbour spacings) at the farther depth."""
    cluster_k_sigma: float = 3.0
    """Axial-noise multiple of the depth-adaptive cluster tolerance."""
    cluster_min_points: int = 100
    """Smaller clusters (full-resolution points) are speckle or flying-pixel debris, not
    objects; 100 points is a 3 cm patch at 1.3 m."""
    cluster_max_points: int | None = None
    """Larger clusters are dropped (walls); None keeps all."""
    cluster_attach_small: bool = True
    """Organised clouds: a cluster under 3 x cluster_min_points that touches another in
    3-D (within the cluster tolerance) joins it (`clustering.attach_small_clusters`),
    on the grid (nodes x stride^2 pixels) and again on the written objects (points,
    after the voxel grid: `filter_organised._attach_small_objects`)."""
    max_objects: int = 0
    """Keep at most this many objects, largest first (0: all)."""

    def __post_init__(self) -> None:
        check_fields(self, "filter", _FILTER_RANGES)
        if self.min_depth_m >= self.max_depth_m:
            raise ConfigError(
                f"filter min_depth_m: must be < max_depth_m, got {self.min_depth_m!r} "
                f">= {self.max_depth_m!r}"
            )
        lo, hi = self.workspace_min_m, self.workspace_max_m
        if (lo is None) != (hi is None):
            raise ConfigError(
                "filter workspace_min_m/workspace_max_m: give both corners or neither"
            )
        if (
            lo is not None
            and hi is not None
            and not all(a < b for a, b in zip(lo, hi, strict=True))
        ):
            raise ConfigError(
                f"filter workspace_min_m: must be < workspace_max_m on every axis, got "
                f"{list(lo)} and {list(hi)}"
            )
        if self.support_up is not None and not any(self.support_up):
            raise ConfigError("filter support_up: must be a non-zero vector")
        cmax = self.cluster_max_points
        if cmax is not None and cmax < self.cluster_min_points:
            raise ConfigError(
                f"filter cluster_max_points: must be >= cluster_min_points "
                f"({self.cluster_min_points}), got {cmax!r}"
            )


_FILTER_RANGES = {
    "min_depth_m": GT0,
    "max_depth_m": GT0,
    "flying_k_sigma": GT0,
    "flying_radius_px": GE1,
    "flying_max_slope_deg": Range(0.0, 90.0, lo_open=True),
    "flying_dilate_px": GE0,
    "voxel_size_m": GT0,
    "grid_stride": GE1,
    "window_px": GE1,
    "statistical_k": GE0,
    "statistical_std_ratio": GT0,
    "radius_m": GT0,
    "radius_min_neighbors": GE0,
    "plane_threshold_m": GT0,
    "plane_clearance_m": GE0,
    "plane_iterations": GE1,
    "plane_max_tilt_deg": Range(0.0, 90.0),
    "plane_min_points": Range(3.0),
    "upright_max_tilt_deg": Range(0.0, 90.0),
    "structure_min_area_m2": GT0,
    "max_planes": GE1,
    "cluster_tolerance_m": GT0,
    "cluster_k_sigma": GE0,
    "cluster_min_points": GE1,
    "cluster_max_points": GE1,
    "max_objects": GE0,
}


def _coerce(value: Any) -> Any:
    """TOML arrays become tuples (the frozen configs hold tuples)."""
    return tuple(value) if isinstance(value, list) else value


def config_from_mapping(cls: type, mapping: dict[str, Any], where: str) -> Any:
    """Build a frozen config `cls` from a TOML table; ConfigError on unknown keys."""
    if not isinstance(mapping, dict):
        raise ConfigError(f"{where}: expected a table, got {type(mapping).__name__}")
    check_known_keys(mapping, [f.name for f in dataclasses.fields(cls)], where)
    kwargs = {k: _coerce(v) for k, v in mapping.items()}
    try:
        return cls(**kwargs)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{where}: {exc}") from None


def config_to_dict(cfg: Any) -> dict[str, Any]:
    """A plain dict of a config dataclass (tuples as lists), for manifests."""
    out = dataclasses.asdict(cfg)
    return {k: list(v) if isinstance(v, tuple) else v for k, v in out.items()}
