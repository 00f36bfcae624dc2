"""The filter chain on an organised cloud (a depth frame or an organised PCD).

Range clip and flying pixels run on the full-resolution depth image; support plane,
outliers and clustering on a grid decimated by `grid_stride`, with image-window
neighbourhoods; the grid labels are then carried back to every full-resolution pixel,
each object is voxel-downsampled, and small objects touching another join it.
"""

from __future__ import annotations

import numpy as np

from .clustering import (
    _order_clusters,
    attach_small_clusters,
    cluster_tolerance_m,
    grid_normals,
    organised_clusters,
    organised_neighbor_distances,
    organised_statistical_keep,
)
from .config import FilterConfig
from .depth_masks import configured_flying_mask, range_mask
from .errors import DataError, NoObjectsError
from .filter_result import FilterResult, _count_plane_claims, _no_objects, _result
from .ingest import Cloud
from .planes import claim_points, detect_planes, plane_params_for
from .point_filters import box_indices, voxel_downsample_indices

#: Planar patches are linked at this multiple of the cluster tolerance: their points
#: already lie on one plane, and a wall seen at 80 deg incidence has neighbours ~6x
#: farther apart than one facing the camera.
PATCH_TOLERANCE_FACTOR = 3.0


#: Local normals of planar patches from neighbours this many grid nodes apart (10 px
#: with grid_stride 2: 5.7 cm at 3 m, where the depth noise is ~2 cm).
NORMAL_BASELINE_NODES = 5


def _finish(
    objects_full: list[np.ndarray], pts: np.ndarray, cfg: FilterConfig, removed: dict
):
    out, n_vox = [], 0
    for o in objects_full:
        k = voxel_downsample_indices(pts[o], cfg.voxel_size_m)
        n_vox += len(o) - len(k)
        out.append(o[k])
    removed["voxel_downsample"] = n_vox
    return out


def _filter_organised(
    cloud: Cloud, cfg: FilterConfig, rng: np.random.Generator
) -> FilterResult:
    cam = cloud.camera
    h, w = cloud.depth_m.shape
    removed: dict[str, int] = {}
    z = cloud.depth_m
    good = range_mask(z, cfg.min_depth_m, cfg.max_depth_m)
    removed["range"] = int(np.count_nonzero(z > 0) - np.count_nonzero(good))
    if cfg.flying_pixels:
        fly = configured_flying_mask(z, good, cam.fx, cfg)
        removed["flying_pixels"] = int(np.count_nonzero(fly))
        good &= ~fly
    good = good.reshape(-1)
    cloud_of_pixel = -np.ones(h * w, dtype=np.int64)
    cloud_of_pixel[cloud.pixel_index] = np.arange(len(cloud.pixel_index))
    good &= cloud_of_pixel >= 0
    pw = cloud.points_world

    def pts_of(pixels: np.ndarray) -> np.ndarray:  # world points of good pixels
        return np.take(pw, np.take(cloud_of_pixel, pixels), axis=0)

    if cfg.workspace_min_m is not None and cfg.workspace_max_m is not None:
        gi = np.flatnonzero(good)
        inside = np.zeros(h * w, dtype=bool)
        inside[
            gi[
                box_indices(
                    pts_of(gi),
                    np.asarray(cfg.workspace_min_m),
                    np.asarray(cfg.workspace_max_m),
                )
            ]
        ] = True
        removed["workspace"] = int(np.count_nonzero(good & ~inside))
        good &= inside
    # decimated grid
    s = max(int(cfg.grid_stride), 1)
    gshape = ((h + s - 1) // s, (w + s - 1) // s)
    gpix = (
        np.arange(gshape[0])[:, None] * s * w + np.arange(gshape[1])[None, :] * s
    ).ravel()
    cand = np.flatnonzero(good[gpix])
    # world points of every grid node; nodes without a point get an arbitrary row,
    # which nothing reads: every use below is masked by candidate membership
    gpts = np.take(pw, np.maximum(np.take(cloud_of_pixel, gpix), 0), axis=0)
    gc = np.take(gpts, cand, axis=0)
    if len(cand) == 0:
        raise DataError("no valid depth left after range clip and flying-pixel removal")
    zflat = z.reshape(-1)
    scene, pparams = None, None
    if cfg.support_plane:
        gz = np.take(zflat, np.take(gpix, cand))
        pparams = plane_params_for(cfg, cam.camera2world, s)
        # planar patches: inliers of one plane linked by image-window adjacency with a
        # generous 3-D tolerance (a wall at grazing incidence has wide neighbour
        # spacings; a depth jump still separates a chair seat from the wall behind)
        comp_tol = PATCH_TOLERANCE_FACTOR * cluster_tolerance_m(
            gz, cfg.cluster_tolerance_m, cam.fx, s * cfg.window_px, cfg.cluster_k_sigma
        )

        def components(sub: np.ndarray) -> np.ndarray:
            return organised_clusters(
                gpts,
                gshape,
                cand[sub],
                cfg.cluster_tolerance_m,
                cfg.window_px,
                comp_tol[sub],
            )

        area = (s * gz / cam.fx) * (s * gz / cam.fy)
        scene = detect_planes(
            gc,
            cam.center_world,
            gz,
            area,
            pparams,
            rng,
            components,
            cfg.structure_planes,
            forward=cam.camera2world[:3, 2],
            normals=grid_normals(gpts, good[gpix], gshape, cand, NORMAL_BASELINE_NODES),
        )
        above = ~scene.claimed
        _count_plane_claims(scene, removed, "_grid")
    else:
        above = np.ones(len(cand), dtype=bool)
    cand = cand[above]
    if len(cand) == 0:
        raise NoObjectsError("no points left above the support plane")
    if cfg.statistical_k > 0 or cfg.radius_min_neighbors > 0:
        dist = organised_neighbor_distances(gpts, gshape, cand, cfg.window_px)
        keep = np.ones(len(cand), dtype=bool)
        if cfg.statistical_k > 0:
            keep &= organised_statistical_keep(
                dist, cfg.statistical_k, cfg.statistical_std_ratio
            )
            removed["statistical_outliers_grid"] = int(np.count_nonzero(~keep))
        if cfg.radius_min_neighbors > 0:
            rk = (dist <= cfg.radius_m).sum(axis=1) >= cfg.radius_min_neighbors
            removed["radius_outliers_grid"] = int(np.count_nonzero(keep & ~rk))
            keep &= rk
        cand = cand[keep]
    node_tol = None
    if cfg.cluster_depth_adaptive:
        node_tol = cluster_tolerance_m(
            np.take(zflat, np.take(gpix, cand)),
            cfg.cluster_tolerance_m,
            cam.fx,
            s * cfg.window_px,
            cfg.cluster_k_sigma,
        )
    labels = organised_clusters(
        gpts, gshape, cand, cfg.cluster_tolerance_m, cfg.window_px, node_tol
    )
    # stride^2 full-resolution pixels stand behind each grid node
    clusters = _order_clusters(
        labels,
        max(1, cfg.cluster_min_points // (s * s)),
        None if cfg.cluster_max_points is None else cfg.cluster_max_points // (s * s),
    )
    if cfg.cluster_attach_small:  # slivers that touch an object in 3-D join it
        clusters = attach_small_clusters(
            gpts[cand], clusters, 3 * max(1, cfg.cluster_min_points // (s * s)),
            cfg.cluster_tolerance_m if node_tol is None else node_tol,
        )  # fmt: skip
    if cfg.max_objects:
        clusters = clusters[: cfg.max_objects]
    removed["small_clusters_grid"] = int(len(cand) - sum(len(c) for c in clusters))
    if not clusters:
        raise _no_objects(cfg)
    # carry labels back to full resolution: each good pixel above the support takes the
    # label of the nearest labelled grid node among its cell and the 8 around it
    gl = -np.ones(gshape[0] * gshape[1], dtype=np.int64)
    for k, c in enumerate(clusters):
        gl[cand[c]] = k
    # only pixels next to a labelled grid node can take a label
    import cv2

    near = cv2.dilate(
        (gl >= 0).astype(np.uint8).reshape(gshape), np.ones((3, 3), np.uint8)
    )
    near_full = np.repeat(np.repeat(near, s, axis=0), s, axis=1)[:h, :w].reshape(-1)
    fi = np.flatnonzero(good & (near_full > 0))
    fv, fu = np.divmod(fi, w)
    fp = pts_of(fi)
    fz = np.take(zflat, fi)
    if scene is not None:
        sel = ~claim_points(scene, fp, fz, pparams)
        fi, fv, fu, fp, fz = fi[sel], fv[sel], fu[sel], fp[sel], fz[sel]
    best_l = -np.ones(len(fi), dtype=np.int64)
    if cfg.cluster_depth_adaptive:
        tol2 = (
            cluster_tolerance_m(
                fz,
                cfg.cluster_tolerance_m,
                cam.fx,
                s * cfg.window_px,
                cfg.cluster_k_sigma,
            )
            ** 2
        )
    else:
        tol2 = np.full(len(fi), cfg.cluster_tolerance_m**2)
    todo = np.arange(len(fi))
    for dv, du in (
        (0, 0),
        (0, -1),
        (0, 1),
        (-1, 0),
        (1, 0),
        (-1, -1),
        (-1, 1),
        (1, -1),
        (1, 1),
    ):
        if len(todo) == 0:
            break
        gv, gu = fv[todo] // s + dv, fu[todo] // s + du
        inb = (gv >= 0) & (gv < gshape[0]) & (gu >= 0) & (gu < gshape[1])
        gnode = np.where(inb, gv * gshape[1] + gu, 0)
        lab = np.where(inb, gl[gnode], -1)
        diff = np.take(gpts, gnode, axis=0) - np.take(fp, todo, axis=0)
        ok = (lab >= 0) & (np.einsum("ij,ij->i", diff, diff) <= tol2[todo])
        best_l[todo[ok]] = lab[ok]
        todo = todo[~ok]
    removed["unassigned"] = int(len(todo))
    hit = best_l >= 0
    order = np.argsort(best_l[hit], kind="stable")
    pix_sorted = fi[hit][order]
    bounds = np.searchsorted(best_l[hit][order], np.arange(len(clusters) + 1))
    objects_full = [
        np.sort(cloud_of_pixel[pix_sorted[bounds[k] : bounds[k + 1]]])
        for k in range(len(clusters))
    ]
    objects = _finish(objects_full, cloud.points_world, cfg, removed)
    objects = [o for o in objects if len(o) >= 4]
    if not objects:
        raise _no_objects(cfg)
    if cfg.cluster_attach_small and len(objects) > 1:
        objects = _attach_small_objects(objects, cloud, cfg, s)
    return _result(objects, scene, removed, s * s)


def _attach_small_objects(
    objects: list[np.ndarray], cloud: Cloud, cfg: FilterConfig, s: int
) -> list[np.ndarray]:
    """The objects, those under 3 x cluster_min_points *points* that touch another in
    3-D (within the depth-adaptive cluster tolerance) joined to it.

    The grid pass (`attach_small_clusters` on grid clusters) counts grid nodes before
    the voxel grid thins the points, so beyond 2 m, where a pixel is about a voxel, a
    cluster of 300-400 pixels came out as an object of fewer than 300 points lying a
    few centimetres from its neighbour (TUM desk: 9 such objects). This pass applies
    the same rule to the objects as they are written."""
    cam = cloud.camera
    idx = np.concatenate(objects)
    pts = cloud.points_world[idx]
    z = (pts - cam.center_world) @ cam.camera2world[:3, 2]
    if cfg.cluster_depth_adaptive:
        tol = cluster_tolerance_m(
            z, cfg.cluster_tolerance_m, cam.fx, s * cfg.window_px, cfg.cluster_k_sigma
        )
    else:
        tol = np.full(len(idx), cfg.cluster_tolerance_m)
    bounds = np.cumsum([0] + [len(o) for o in objects])
    clusters = [np.arange(bounds[k], bounds[k + 1]) for k in range(len(objects))]
    merged = attach_small_clusters(pts, clusters, 3 * cfg.cluster_min_points, tol)
    if len(merged) == len(objects):
        return objects  # nothing joined: the objects, their order and ids as they were
    # each merged object takes the place of the object that absorbed the others (the
    # one holding most of its points), so the other objects keep their order and ids
    orig = np.repeat(np.arange(len(objects)), np.diff(bounds))
    home = [int(np.bincount(orig[c]).argmax()) for c in merged]
    return [np.sort(idx[merged[j]]) for j in np.argsort(home, kind="stable")]
