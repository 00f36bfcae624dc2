"""The filter chain on an unorganised cloud (points without an image grid).

Range clip by distance from the camera centre, workspace box, voxel downsample,
support and structure planes, statistical and radius outliers, then Euclidean
clustering: every neighbourhood comes from a KD-tree.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from .clustering import euclidean_clusters
from .config import FilterConfig
from .errors import DataError
from .filter_result import FilterResult, _count_plane_claims, _no_objects, _result
from .ingest import Cloud
from .planes import detect_planes, plane_params_for
from .point_filters import (
    box_indices,
    radius_outlier_indices,
    statistical_outlier_indices,
    voxel_downsample_indices,
)


def _filter_unorganised(
    cloud: Cloud, cfg: FilterConfig, rng: np.random.Generator
) -> FilterResult:
    removed: dict[str, int] = {}
    pts = cloud.points_world
    r = np.linalg.norm(pts - cloud.camera.center_world, axis=1)
    idx = np.flatnonzero((r >= cfg.min_depth_m) & (r <= cfg.max_depth_m)).astype(np.int64)
    removed["range"] = len(pts) - len(idx)
    removed["flying_pixels"] = 0  # not applicable: the cloud has no image grid
    if cfg.workspace_min_m is not None and cfg.workspace_max_m is not None:
        k = box_indices(
            pts[idx], np.asarray(cfg.workspace_min_m), np.asarray(cfg.workspace_max_m)
        )
        removed["workspace"] = len(idx) - len(k)
        idx = idx[k]
    k = voxel_downsample_indices(pts[idx], cfg.voxel_size_m)
    removed["voxel_downsample"] = len(idx) - len(k)
    idx = idx[k]
    if len(idx) == 0:
        raise DataError("no points left after range clip")
    scene = None
    if cfg.support_plane:
        view = cloud.camera.center_world
        sub = pts[idx]
        tol = max(cfg.cluster_tolerance_m, 2.0 * cfg.voxel_size_m)

        def components(members: np.ndarray) -> np.ndarray:
            p = sub[members]
            pairs = cKDTree(p).query_pairs(tol, output_type="ndarray")
            g = coo_matrix(
                (np.ones(len(pairs), np.int8), (pairs[:, 0], pairs[:, 1])),
                shape=(len(p), len(p)),
            )
            return connected_components(g, directed=False)[1]

        scene = detect_planes(
            sub,
            view,
            np.linalg.norm(sub - view, axis=1),
            np.full(len(sub), cfg.voxel_size_m**2),
            plane_params_for(cfg, cloud.camera.camera2world),
            rng,
            components,
            cfg.structure_planes,
            forward=cloud.camera.camera2world[:3, 2],
        )
        _count_plane_claims(scene, removed, "")
        idx = idx[~scene.claimed]
    if cfg.statistical_k > 0:
        k = statistical_outlier_indices(
            pts[idx], cfg.statistical_k, cfg.statistical_std_ratio
        )
        removed["statistical_outliers"] = len(idx) - len(k)
        idx = idx[k]
    if cfg.radius_min_neighbors > 0:
        k = radius_outlier_indices(pts[idx], cfg.radius_m, cfg.radius_min_neighbors)
        removed["radius_outliers"] = len(idx) - len(k)
        idx = idx[k]
    if len(idx) == 0:
        raise _no_objects(cfg)
    clusters = euclidean_clusters(
        pts[idx], cfg.cluster_tolerance_m, cfg.cluster_min_points, cfg.cluster_max_points
    )
    if cfg.max_objects:
        clusters = clusters[: cfg.max_objects]
    removed["small_clusters"] = int(len(idx) - sum(len(c) for c in clusters))
    if not clusters:
        raise _no_objects(cfg)
    return _result([idx[c] for c in clusters], scene, removed, 1)
