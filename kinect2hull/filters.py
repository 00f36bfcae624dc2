"""Spurious-point filters. Every filter returns indices (or a pixel mask), never copies.

Order used by `filter_cloud`: range clip -> flying pixels (on the organised depth
image) -> workspace box -> voxel downsample -> statistical outliers -> radius
outliers -> support plane (RANSAC) -> Euclidean clustering into objects.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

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
from .constants import KINECT_V1_BASELINE_M, KINECT_V1_DISPARITY_SUBPIXEL
from .errors import DataError, NoObjectsError
from .ingest import Cloud
from .noise import axial_sigma_m
from .planes import (
    PlaneScene,
    claim_points,
    detect_planes,
    plane_params_for,
    to_obstacles,
)

#: Planar patches are linked at this multiple of the cluster tolerance: their points
#: already lie on one plane, and a wall seen at 80 deg incidence has neighbours ~6x
#: farther apart than one facing the camera.
PATCH_TOLERANCE_FACTOR = 3.0


#: Local normals of planar patches from neighbours this many grid nodes apart (10 px
#: with grid_stride 2: 5.7 cm at 3 m, where the depth noise is ~2 cm).
NORMAL_BASELINE_NODES = 5


# --------------------------------------------------------------------------- image space
def range_mask(depth_m: np.ndarray, min_m: float, max_m: float) -> np.ndarray:
    """(h, w) bool: pixels with a measurement inside [min_m, max_m]."""
    return (depth_m >= min_m) & (depth_m <= max_m)


def flying_pixel_mask(
    depth_m: np.ndarray,
    fx_px: float,
    k_sigma: float = 3.0,
    radius_px: int = 2,
    max_slope_deg: float = 80.0,
    dilate_px: int = 0,
) -> np.ndarray:
    """(h, w) bool: pixels that are flying (mixed) pixels or isolated speckle.

    A mixed pixel at a depth edge lies *between* the foreground and the background. A
    pixel is flagged when, along one of the 4 image directions at offset r <= radius_px,
    both opposite neighbours are valid and it is farther than T from the nearer one and
    nearer than the farther one by more than T, with

        T = k_sigma * sigma_z(z) + q(z) + r * (z / fx) * tan(max_slope)

    sigma_z is the Kinect axial noise (Nguyen 2012), q(z) the disparity step, and the
    last term lets a real surface tilted up to `max_slope_deg` from facing the camera
    pass. True edge pixels are kept (they sit at one side of the jump, not between), so
    the object silhouette is not eroded; `dilate_px` can grow the mask anyway. A pixel
    whose depth differs from every valid 8-neighbour by more than T (r = 1) is speckle.

    Only pixels whose local depth range exceeds the smallest threshold can be flagged,
    so the tests run on those candidates alone (a few percent of a typical frame).
    """
    import cv2

    z = np.ascontiguousarray(depth_m, dtype=np.float32)
    h, w = z.shape
    R = max(int(radius_px), 1)
    valid = z > 0
    k = np.ones((2 * R + 1, 2 * R + 1), np.uint8)
    zmax = cv2.dilate(z, k)
    zmin = cv2.erode(np.where(valid, z, np.float32(np.inf)), k)
    slope_k = float(np.tan(np.deg2rad(max_slope_deg)) / fx_px)
    q_k = 1.0 / (KINECT_V1_DISPARITY_SUBPIXEL * KINECT_V1_BASELINE_M * fx_px)
    # the smallest threshold (r = 1) in float32, sigma_z at normal incidence as in the
    # exact test: pixels whose local depth range stays below it cannot be flagged
    f32 = np.float32
    dz = z - f32(0.4)
    t_min = f32(k_sigma) * (f32(0.0012) + f32(0.0019) * dz * dz) + z * (
        z * f32(q_k) + f32(slope_k)
    )
    cand = np.flatnonzero((valid & (zmax - zmin > t_min)).reshape(-1))
    flagged = np.zeros(h * w, dtype=bool)
    if len(cand) == 0:
        return flagged.reshape(h, w)
    zp = np.zeros((h + 2 * R, w + 2 * R), dtype=np.float32)
    zp[R : R + h, R : R + w] = z
    zpf = zp.reshape(-1)
    v, u = np.divmod(cand, w)
    centre = (v + R) * (w + 2 * R) + (u + R)
    zc = zpf[centre]
    base = k_sigma * axial_sigma_m(zc) + zc * zc * q_k
    slope = zc * slope_k
    hit = np.zeros(len(cand), dtype=bool)
    stride = w + 2 * R
    for r in range(1, int(radius_px) + 1):
        t = base + r * slope
        for dv, du in ((0, 1), (1, 0), (1, 1), (1, -1)):
            off = r * (dv * stride + du)
            a, b = zpf[centre + off], zpf[centre - off]
            lo, hi = np.minimum(a, b), np.maximum(a, b)
            hit |= (lo > 0) & (zc - lo > t) & (hi - zc > t)
    t1 = base + slope
    n_valid = np.zeros(len(cand), dtype=np.int8)
    n_far = np.zeros(len(cand), dtype=np.int8)
    for dv in (-1, 0, 1):
        for du in (-1, 0, 1):
            if dv or du:
                a = zpf[centre + dv * stride + du]
                ok = a > 0
                n_valid += ok
                n_far += ok & (np.abs(zc - a) > t1)
    hit |= (n_valid >= 3) & (n_far == n_valid)
    flagged[cand[hit]] = True
    flagged = flagged.reshape(h, w)
    if dilate_px > 0:
        kernel = np.ones((2 * dilate_px + 1, 2 * dilate_px + 1), np.uint8)
        flagged = cv2.dilate(flagged.astype(np.uint8), kernel).astype(bool) & valid
    return flagged


# --------------------------------------------------------------------------- point space
def voxel_downsample_indices(points: np.ndarray, voxel_m: float) -> np.ndarray:
    """Indices of one representative point per occupied voxel (the first in order).

    Deterministic: the representative is the lowest index in its voxel and the output
    is sorted, so provenance follows pixel order. Voxel key and index are packed into
    one int64 so a single plain sort finds the first point of every voxel.
    """
    n = len(points)
    if voxel_m <= 0 or n == 0:
        return np.arange(n, dtype=np.int64)
    keys = np.floor(points / voxel_m).astype(np.int64)  # grid anchored at the origin
    keys -= np.array([keys[:, i].min() for i in range(3)])  # column-wise: fast
    dims = np.array([keys[:, i].max() for i in range(3)]) + 1
    flat = (keys[:, 0] * dims[1] + keys[:, 1]) * dims[2] + keys[:, 2]
    ibits = max(int(n - 1).bit_length(), 1)
    if int(flat.max()).bit_length() + ibits <= 62:
        packed = np.sort((flat << ibits) | np.arange(n, dtype=np.int64))
        key_sorted = packed >> ibits
        first = np.ones(n, dtype=bool)
        first[1:] = key_sorted[1:] != key_sorted[:-1]
        reps = packed[first] & ((1 << ibits) - 1)
    else:  # huge extent: fall back to a stable argsort
        order = np.argsort(flat, kind="stable")
        fs = flat[order]
        first = np.ones(n, dtype=bool)
        first[1:] = fs[1:] != fs[:-1]
        reps = order[first]
    return np.sort(reps).astype(np.int64)


def statistical_outlier_indices(
    points: np.ndarray, k: int = 16, std_ratio: float = 2.5
) -> np.ndarray:
    """Indices of points whose mean distance to their k nearest neighbours is at most
    mean + std_ratio * std over the cloud (PCL's StatisticalOutlierRemoval)."""
    n = len(points)
    if n <= k:
        return np.arange(n, dtype=np.int64)
    d, _ = cKDTree(points).query(points, k=k + 1)
    md = d[:, 1:].mean(axis=1)
    thr = md.mean() + std_ratio * md.std()
    return np.flatnonzero(md <= thr).astype(np.int64)


def radius_outlier_indices(
    points: np.ndarray, radius_m: float, min_neighbors: int
) -> np.ndarray:
    """Indices of points with at least `min_neighbors` others within `radius_m`."""
    if len(points) == 0 or min_neighbors <= 0:
        return np.arange(len(points), dtype=np.int64)
    counts = cKDTree(points).query_ball_point(points, radius_m, return_length=True) - 1
    return np.flatnonzero(counts >= min_neighbors).astype(np.int64)


def box_indices(points: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Indices of points inside the axis-aligned box [lo, hi] (metres, same frame)."""
    ok = np.all((points >= np.asarray(lo)) & (points <= np.asarray(hi)), axis=1)
    return np.flatnonzero(ok).astype(np.int64)


@dataclass(frozen=True)
class Plane:
    """A plane n.x + d = 0 with unit normal `normal` (3,) and offset `d` (metres).

    The normal points toward the camera (the side the sensor saw the plane from).
    """

    normal: np.ndarray
    d: float
    inliers: np.ndarray  # (k,) int64 indices into the points given to the fit

    @property
    def equation(self) -> np.ndarray:
        """(4,) [a, b, c, d]."""
        return np.append(self.normal, self.d)


def fit_plane_ransac(
    points: np.ndarray,
    threshold_m: float,
    rng: np.random.Generator,
    iterations: int = 256,
    up: np.ndarray | None = None,
    max_tilt_deg: float = 30.0,
    viewpoint: np.ndarray | None = None,
) -> Plane | None:
    """Seeded RANSAC plane fit with least-squares refinement; None if no plane found.

    All hypotheses are scored at once (vectorised). With `up`, only planes whose normal
    is within `max_tilt_deg` of `up` are accepted (a support surface is horizontal).
    The normal is oriented toward `viewpoint` when given, else along `up`.
    """
    n = len(points)
    if n < 3:
        return None
    # score on a subsample for speed; refine on all points
    # with replacement: a full permutation of n just to draw 2000 costs more than the fit
    sub = points if n <= 2000 else points[rng.integers(0, n, 2000)]
    tri = rng.integers(0, len(sub), size=(iterations, 3))
    a, b, c = sub[tri[:, 0]], sub[tri[:, 1]], sub[tri[:, 2]]
    nrm = np.cross(b - a, c - a)
    ln = np.linalg.norm(nrm, axis=1)
    good = ln > 1e-12
    nrm[good] /= ln[good, None]
    if up is not None:
        upv = np.asarray(up, dtype=np.float64) / np.linalg.norm(up)
        good &= np.abs(nrm @ upv) >= np.cos(np.deg2rad(max_tilt_deg))
    if not np.any(good):
        return None
    nrm, a = nrm[good], a[good]
    d = -np.einsum("ij,ij->i", nrm, a)
    # score in float32 relative to the first sample point: half the memory traffic of
    # float64, and centring keeps the 1e-7 relative rounding far below the threshold
    o = sub[0]
    sub32 = (sub - o).astype(np.float32)
    d32 = (d + nrm @ o).astype(np.float32)
    res = sub32 @ nrm.T.astype(np.float32)
    res += d32
    scores = np.count_nonzero(np.abs(res) <= np.float32(threshold_m), axis=0)
    best = int(np.argmax(scores))
    normal, off = nrm[best], d[best]
    # refine: least squares on the inliers of a fixed subsample (5000 points pin a
    # plane far below sensor noise), then select inliers among all points once
    ref = points if n <= 5000 else points[rng.integers(0, n, 5000)]
    for _ in range(3):
        inl = np.flatnonzero(np.abs(ref @ normal + off) <= threshold_m)
        if len(inl) < 3:
            return None
        centre = ref[inl].mean(axis=0)
        dev = ref[inl] - centre
        normal = np.linalg.eigh(dev.T @ dev)[1][:, 0]  # smallest-variance direction
        off = -float(normal @ centre)
    if viewpoint is not None:
        if normal @ np.asarray(viewpoint) + off < 0:
            normal, off = -normal, -off
    elif up is not None and normal @ upv < 0:
        normal, off = -normal, -off
    if up is not None and abs(normal @ upv) < np.cos(np.deg2rad(max_tilt_deg)):
        return None
    inl = np.flatnonzero(np.abs(points @ normal + off) <= threshold_m)
    return Plane(normal=normal, d=float(off), inliers=inl.astype(np.int64))


@dataclass(frozen=True)
class FilterResult:
    """What `filter_cloud` found.

    objects : list of (k_i,) int64 index arrays into the input cloud, one per object,
        largest first.
    support_plane : (4,) [a, b, c, d] world-frame plane of the table/floor (normal
        toward the camera) or None when none was found/asked for.
    removed : dict filter name -> number of points it removed. Filters that run on the
        decimated image grid count grid points (keys ending in "_grid").
    """

    objects: list[np.ndarray]
    support_plane: np.ndarray | None
    removed: dict[str, int] = field(default_factory=dict)
    planes: tuple = ()
    """kinect2hull.hulls.PlanarObstacle per detected plane (support, floor, walls)."""
    support_kind: str | None = None
    """Role of the support: "floor" or "table" (None: no support)."""
    warnings: tuple[str, ...] = ()
    """Uncertain choices (two support candidates, tilted support, none found)."""
    plane_choice: dict = field(default_factory=dict)
    """How the support was chosen (up and its source, candidates), for the manifest."""


def _count_plane_claims(scene: PlaneScene, removed: dict, suffix: str) -> None:
    sup = 0 if scene.support is None else len(scene.planes[scene.support].claimed)
    removed["support_plane" + suffix] = int(sup)
    removed["structure_planes" + suffix] = int(np.count_nonzero(scene.claimed) - sup)


def _result(objects, scene: PlaneScene | None, removed: dict, scale: int):
    if scene is None:
        return FilterResult(objects=objects, support_plane=None, removed=removed)
    return FilterResult(
        objects=objects,
        support_plane=scene.support_equation,
        removed=removed,
        planes=to_obstacles(scene, scale),
        support_kind=scene.support_role,
        warnings=scene.warnings,
        plane_choice=scene.choice,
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


def _no_objects(cfg: FilterConfig) -> DataError:
    return NoObjectsError(
        f"no object left after filtering (no cluster of >= {cfg.cluster_min_points} "
        "points above the support plane)"
    )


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
        fly = flying_pixel_mask(
            np.where(good, z, 0.0),
            cam.fx,
            k_sigma=cfg.flying_k_sigma,
            radius_px=cfg.flying_radius_px,
            max_slope_deg=cfg.flying_max_slope_deg,
            dilate_px=cfg.flying_dilate_px,
        )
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
