"""Spurious-point filters. Every filter returns indices (or a pixel mask), never copies.

Order used by `filter_cloud`: range clip -> flying pixels (on the organised depth
image) -> workspace box -> voxel downsample -> statistical outliers -> radius
outliers -> support plane (RANSAC) -> Euclidean clustering into objects.

The chain lives in a few modules, by concept; this one is the entry point and
re-exports their public names:

- `depth_masks`: image-space masks (`range_mask`, `flying_pixel_mask`);
- `point_filters`: point-space index filters (voxel, statistical, radius, box);
- `plane_ransac`: `Plane` and `fit_plane_ransac`;
- `clustering`: Euclidean and organised clustering;
- `filter_result`: `FilterResult`;
- `filter_organised`, `filter_unorganised`: the two paths `filter_cloud` chooses from.
"""

from __future__ import annotations

import numpy as np

from .clustering import (  # noqa: F401  (re-exported: filters' public names)
    _order_clusters,
    attach_small_clusters,
    cluster_tolerance_m,
    euclidean_clusters,
    grid_normals,
    organised_clusters,
    organised_neighbor_distances,
    organised_statistical_keep,
)
from .config import FilterConfig
from .depth_masks import flying_pixel_mask, range_mask  # noqa: F401
from .filter_organised import (  # noqa: F401
    NORMAL_BASELINE_NODES,
    PATCH_TOLERANCE_FACTOR,
    _attach_small_objects,
    _filter_organised,
)
from .filter_result import FilterResult
from .filter_unorganised import _filter_unorganised
from .ingest import Cloud
from .plane_ransac import Plane, fit_plane_ransac  # noqa: F401
from .point_filters import (  # noqa: F401
    box_indices,
    radius_outlier_indices,
    statistical_outlier_indices,
    voxel_downsample_indices,
)


def filter_cloud(
    cloud: Cloud, cfg: FilterConfig, rng: np.random.Generator
) -> FilterResult:
    """Run the whole filter chain on a Cloud; raise DataError if no object remains.

    Organised clouds (depth frames, organised PCD) take the image-space path: range
    clip and flying pixels on the full-resolution depth image, then outliers, support
    plane and clustering on a grid decimated by `grid_stride` with image-window
    neighbourhoods, then labels are carried back to every full-resolution pixel, and
    each object is voxel-downsampled. Unorganised clouds take the KD-tree path.
    """
    if (
        cloud.depth_m is not None
        and len(cloud.pixel_index)
        and cloud.pixel_index.min() >= 0
    ):
        return _filter_organised(cloud, cfg, rng)
    return _filter_unorganised(cloud, cfg, rng)
