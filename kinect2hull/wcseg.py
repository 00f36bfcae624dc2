"""WCSeg-like weak-convex segmentation of one object cloud by lines of sight.

After Asafi, Goren, Cohen-Or (SGP 2013, "Weak convex decomposition by lines-of-sight")
and van Kaick et al. (ACM TOG 2014, "Shape segmentation by approximate convexity
analysis"), REFERENCE §3. The convexity rank of a set of points is the fraction of its
point pairs whose connecting segment stays inside the shape; a part is weakly convex
when its rank is at least tau.

Steps (one object, all vectorised; everything in the camera frame):
1. Smoothed positions and normals by local PCA over `normal_k` neighbours (the same
   fit as Open3D's estimate_normals), oriented toward the camera: "outside" is the side
   the camera looked from. Smoothing divides the axial noise by about sqrt(k).
2. Samples by farthest-point sampling (uniform over the surface): one per
   `points_per_sample` points, clipped to [min_samples, n_samples].
3. Line-of-sight test for every sample pair, `n_segment_samples` interior points per
   segment. A segment point x at depth z is *outside* when
   (a) the camera saw through it: the measured depth at its pixel (min-filtered over
       `free_space_erode_px`) exceeds z by more than free_space_tol_m +
       free_space_tol_sigma * sigma_z(z) (that ray hit nothing at x: free space), or
   (b) it lies beyond its nearest surface point p along p's outward normal:
       (x - p) . n_p > normal_tol_m + normal_tol_sigma * sigma_z(z).
   sigma_z is the Kinect v1 axial noise (Nguyen et al. 2012). The nearest surface
   point comes from a voxel table filled once per object by a Euclidean distance
   transform (approximate nearest neighbour within about a voxel), which keeps the
   ~2.5e4 tests per object in a few milliseconds. A pair is visible when no segment
   point is outside. (The test itself lives in `lineofsight.py`.)
4. Recursive normalised-cut bisection (Shi & Malik 2000) of the visibility graph: the
   least convex part is split along its Fiedler vector while its convexity rank is
   below tau (it is not weakly convex). This is spectral clustering with the number of
   clusters found by the convexity criterion instead of given; at most
   `n_clusters_max` parts.
5. Merging while the union stays weakly convex: complete linkage on cross-visibility
   (every pair of candidate parts in the two groups must see each other with cross rank
   >= tau) and union rank >= tau. The cross rank makes the test independent of part
   size: a small neck must see a large body, not just be outnumbered by it.
6. Tiny parts (< `min_part_fraction` of the samples) join the part they see best.
7. Labels go to every input point from its nearest sample.
8. The cut is refined below the sample spacing (`wcseg_refine.refine_cut`): points in
   the band around the sample cut are tested by line of sight against samples of the
   parts on either side and go to the part they see best (across a concave crease a
   point sees nearly all of its own part and little of the other), so the boundary
   moves from the Voronoi bisector of the samples onto the crease where parts meet.
9. The cut is snapped to the concave crease (`wcseg_refine.snap_to_creases`): on a
   k-nearest-neighbour graph of the smoothed surface, edges where the normals turn
   toward each other (the local convexity test of LCCP, Stein et al. 2014) cost extra,
   and the points near the cut go to the part whose core reaches them by the shortest
   path. Line of sight barely tells a shallow crease (a 1-2 cm step, a cylinder's
   grazing side against a box) from noise; the normals turn there all the same. On
   the random tabletops (bench/wcseg_cuts.py) the visible cut error's median drops
   from 1.5 to 1.2 cm. Off by default (`LosParams.snap_creases`,
   `SegmentConfig.snap_creases`): inside the band where the smoothed normals turn it
   may hand a ~1 cm sliver of one part's face to the other, and completion answers
   with a hull bulging over that part's seen top (named touching-boxes coverage
   0.9988 -> 0.9879, laptop seen-free 0.73 -> 1.87 of its volume).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import eigh
from scipy.spatial import cKDTree

from ._fps_kernel import farthest_point_indices
from .camera import Camera
from .lineofsight import NearestLookup as _NearestLookup
from .lineofsight import free_space_image, kinect_sigma_z_m, visibility_matrix
from .transforms import transform_points
from .wcseg_refine import refine_cut, snap_to_creases

__all__ = [
    "LosParams",
    "WcsegResult",
    "cap_parts",
    "free_space_image",
    "kinect_sigma_z_m",
    "refine_cut",
    "visibility_matrix",
    "wcseg",
]


@dataclass(frozen=True)
class LosParams:
    """Line-of-sight parameters (a view of `SegmentConfig`; metres)."""

    n_samples: int
    min_samples: int
    points_per_sample: int
    n_segment_samples: int
    normal_k: int
    normal_tol_m: float
    normal_tol_sigma: float
    free_space_tol_m: float
    free_space_tol_sigma: float
    free_space_erode_px: int
    lookup_voxel_m: float
    lookup_max_cells: int
    tau: float
    n_clusters_max: int
    min_part_fraction: float
    max_surface_points: int
    snap_creases: bool = False


@dataclass(frozen=True)
class WcsegResult:
    """Segmentation of one object cloud.

    labels : (n,) int64, part of each input point, 0..n_parts-1 (unordered).
    n_parts : int.
    sample_index : (m,) int64, indices of the sampled points into the input.
    sample_labels : (m,) int64, part of each sample.
    visibility : (m, m) bool, line-of-sight matrix between samples.
    part_rank : (n_parts,) float64, convexity rank of each part (fraction of its sample
        pairs that see each other).
    """

    labels: np.ndarray
    n_parts: int
    sample_index: np.ndarray
    sample_labels: np.ndarray
    visibility: np.ndarray
    part_rank: np.ndarray


def smallest_eigenvectors(cov: np.ndarray) -> np.ndarray:
    """(n, 3) unit eigenvector of the smallest eigenvalue of each (n, 3, 3) symmetric
    positive semi-definite matrix (sign arbitrary).

    Closed form instead of a LAPACK call per matrix (np.linalg.eigh on a stack of 3x3
    matrices costs ~2 us each, the largest part of the normal fit): the smallest
    eigenvalue by the trigonometric solution of the characteristic cubic (Smith 1961),
    then the eigenvector as the largest cross product of two rows of A - lambda I
    (that null space is one-dimensional when the eigenvalue is simple). Matrices whose
    smallest eigenvalue is (nearly) repeated or that are (nearly) isotropic go to eigh.
    """
    a00, a11, a22 = cov[:, 0, 0], cov[:, 1, 1], cov[:, 2, 2]
    a01, a02, a12 = cov[:, 0, 1], cov[:, 0, 2], cov[:, 1, 2]
    q = (a00 + a11 + a22) / 3.0
    p1 = a01 * a01 + a02 * a02 + a12 * a12
    b00, b11, b22 = a00 - q, a11 - q, a22 - q
    p = np.sqrt((b00 * b00 + b11 * b11 + b22 * b22 + 2.0 * p1) / 6.0)
    ps = np.where(p > 0, p, 1.0)
    det = (
        b00 * (b11 * b22 - a12 * a12)
        - a01 * (a01 * b22 - a12 * a02)
        + a02 * (a01 * a12 - b11 * a02)
    ) / (ps * ps * ps)
    phi = np.arccos(np.clip(0.5 * det, -1.0, 1.0)) / 3.0
    lam = q + 2.0 * p * np.cos(phi + 2.0 * np.pi / 3.0)  # smallest root
    r0 = np.stack([a00 - lam, a01, a02], axis=1)
    r1 = np.stack([a01, a11 - lam, a12], axis=1)
    r2 = np.stack([a02, a12, a22 - lam], axis=1)
    c = np.stack([np.cross(r0, r1), np.cross(r0, r2), np.cross(r1, r2)], axis=1)
    c2 = np.einsum("nki,nki->nk", c, c)
    best = np.argmax(c2, axis=1)
    rows = np.arange(len(cov))
    v = c[rows, best]
    vn2 = c2[rows, best]
    # simple eigenvalue: |cross| ~ (gap * scale); repeated/isotropic: ~ 0 -> eigh
    scale2 = (6.0 * p * p) ** 2
    bad = ~(vn2 > 1e-10 * scale2) | ~(p > 1e-300)
    out = v / np.sqrt(np.where(bad, 1.0, vn2))[:, None]
    if np.any(bad):
        out[bad] = np.linalg.eigh(cov[bad])[1][:, :, 0]
    return out


def smooth_and_normals(
    surface: np.ndarray, eye: np.ndarray, k: int
) -> tuple[np.ndarray, np.ndarray, cKDTree]:
    """Local-plane fit of (n, 3) points: smoothed positions and normals toward `eye`.

    Each point's k nearest neighbours give a centroid (the smoothed position) and a
    covariance whose smallest eigenvector is the normal (PCA, as Open3D's
    estimate_normals), flipped to face the camera. Smoothing divides the sensor noise
    by about sqrt(k), which lets the line-of-sight test use millimetre tolerances.
    """
    tree = cKDTree(surface)
    k = int(min(k, len(surface)))
    _, nb = tree.query(surface, k=k, workers=1)
    nb = nb.reshape(len(surface), k)
    q = surface[nb]  # (n, k, 3)
    c = q.mean(axis=1)
    d = q - c[:, None, :]
    cov = np.matmul(d.transpose(0, 2, 1), d)
    n = smallest_eigenvectors(cov)
    flip = np.einsum("ij,ij->i", n, eye - c) < 0
    n[flip] *= -1.0
    return c, n, tree


def farthest_point_sample(
    points: np.ndarray, m: int, rng: np.random.Generator, compiled: bool = True
) -> np.ndarray:
    """Indices (m,) of `m` points spread by farthest-point sampling, random start.
    `compiled=False`: the numpy loop (the reference of `_fps_kernel`)."""
    n = len(points)
    if m >= n:
        return np.arange(n, dtype=np.int64)
    idx = np.zeros(m, dtype=np.int64)
    idx[0] = int(rng.integers(n))
    if n <= 2048 and compiled:
        # the loop below, compiled (the same sums, the same first-largest choice)
        return farthest_point_indices(
            np.ascontiguousarray(points, dtype=np.float64), m, idx[0]
        )
    if n <= 2048:
        # all squared distances at once (n <= 2048: <= 32 MB), then the loop is only
        # a minimum and an argmax per sample; same sums as the row-wise form below
        dd = [points[:, None, j] - points[None, :, j] for j in range(3)]
        d_all = dd[0] * dd[0] + dd[1] * dd[1] + dd[2] * dd[2]
        d2 = d_all[idx[0]].copy()
        for i in range(1, m):
            idx[i] = int(np.argmax(d2))
            np.minimum(d2, d_all[idx[i]], out=d2)
        return idx
    d2 = np.sum((points - points[idx[0]]) ** 2, axis=1)
    for i in range(1, m):
        idx[i] = int(np.argmax(d2))
        d2 = np.minimum(d2, np.sum((points - points[idx[i]]) ** 2, axis=1))
    return idx


def _fiedler_split(w: np.ndarray) -> np.ndarray:
    """(m,) bool: the normalised-cut side of each node of affinity `w` (Shi-Malik).

    Second eigenvector of D^-1/2 W D^-1/2, scaled back by D^-1/2, then the threshold
    along it with the smallest normalised cut (a vectorised sweep).
    """
    m = len(w)
    d = w.sum(axis=1)
    dinv = 1.0 / np.sqrt(np.maximum(d, 1e-12))
    a = dinv[:, None] * w * dinv[None, :]
    _, vecs = eigh(a, subset_by_index=[m - 2, m - 1])
    f = vecs[:, 0] * dinv
    order = np.argsort(f, kind="stable")
    ws = w[np.ix_(order, order)]
    vol = np.cumsum(d[order])
    total = vol[-1]
    # cut(S_k) for S_k = first k nodes: inner sums by 2-D cumulative sums
    inner = np.cumsum(np.cumsum(ws, axis=0), axis=1).diagonal()
    cut = vol - inner
    with np.errstate(divide="ignore", invalid="ignore"):
        ncut = cut / vol + cut / (total - vol)
    ncut[-1] = np.inf
    k = int(np.nanargmin(ncut[:-1])) + 1
    side = np.zeros(m, dtype=bool)
    side[order[:k]] = True
    return side


def spectral_clusters(
    vis: np.ndarray, tau: float, min_size: int, max_parts: int
) -> np.ndarray:
    """(m,) labels by recursive normalised-cut bisection of the visibility graph.

    A part is split while its convexity rank is below tau (it is not weakly convex),
    it is big enough to give two parts of `min_size`, and fewer than `max_parts` parts
    exist; the least convex part is split first. The number of parts is thus found by
    the convexity criterion, not given.
    """
    m = len(vis)
    lab = np.zeros(m, dtype=np.int64)
    w_all = vis.astype(np.float64)
    done: set[int] = set()
    while int(lab.max()) + 1 < max_parts:
        ranks = part_ranks(vis, lab)
        cand = [
            k
            for k in range(len(ranks))
            if k not in done
            and ranks[k] < tau
            and np.count_nonzero(lab == k) >= 2 * min_size
        ]
        if not cand:
            break
        k = min(cand, key=lambda c: ranks[c])
        idx = np.flatnonzero(lab == k)
        side = _fiedler_split(w_all[np.ix_(idx, idx)])
        if side.sum() < min_size or (~side).sum() < min_size:
            done.add(k)
            continue
        lab[idx[side]] = int(lab.max()) + 1
    return lab


def _block_counts(
    vis: np.ndarray, lab: np.ndarray, k: int
) -> tuple[np.ndarray, np.ndarray]:
    z = np.zeros((len(lab), k))
    z[np.arange(len(lab)), lab] = 1.0
    v = vis.astype(np.float64)
    np.fill_diagonal(v, 0.0)
    return z.T @ v @ z, z.sum(axis=0)


def _absorb_tiny(
    vis: np.ndarray, lab: np.ndarray, min_part_fraction: float
) -> np.ndarray:
    """Parts with < min_part_fraction of the samples join the part they see best.

    Conservative (their points stay covered by a bigger hull) and it keeps the
    cross-rank estimates of the merge step from resting on a handful of pairs.
    """
    lab = lab.copy()
    min_size = max(int(np.ceil(min_part_fraction * len(lab))), 1)
    while True:
        k = int(lab.max()) + 1
        if k <= 1:
            break
        blk, size = _block_counts(vis, lab, k)
        small = np.flatnonzero(size < min_size)
        if len(small) == 0:
            break
        s = int(small[np.argmin(size[small])])
        cross = blk[s] / np.maximum(size[s] * size, 1.0)
        cross[s] = -1.0
        tgt = int(np.argmax(cross))
        lab[lab == s] = tgt
        _, lab = np.unique(lab, return_inverse=True)
    return lab.reshape(-1).astype(np.int64)


def merge_weakly_convex(
    vis: np.ndarray, lab: np.ndarray, tau: float, min_part_fraction: float
) -> np.ndarray:
    """Merge candidate parts greedily while the union stays weakly convex (steps 5-6).

    Complete linkage on cross-visibility: two groups of candidate parts merge only if
    *every* pair of their candidate parts sees each other with cross rank >= tau and
    the union's convexity rank is >= tau; the pair with the highest such linkage merges
    first. Averaging instead (rank of the union alone) lets a small part hide among the
    pairs of a large one: a bottle neck would vanish into the body.
    """
    lab = _absorb_tiny(vis, lab, min_part_fraction)
    k0 = int(lab.max()) + 1
    blk0, size0 = _block_counts(vis, lab, k0)
    cross0 = blk0 / np.maximum(np.outer(size0, size0), 1.0)
    group = np.arange(k0)
    while True:
        g = np.unique(group)
        if len(g) <= 1:
            break
        best, pair = -1.0, None
        for i, a in enumerate(g):
            ma = group == a
            for b in g[i + 1 :]:
                mb = group == b
                link = float(cross0[np.ix_(ma, mb)].min())
                if link < tau or link <= best:
                    continue
                sel = ma | mb
                s = size0[sel]
                tot = s.sum()
                within = blk0[np.ix_(sel, sel)].sum()
                if within / max(tot * (tot - 1), 1.0) < tau:
                    continue
                best, pair = link, (a, b)
        if pair is None:
            break
        group[group == pair[1]] = pair[0]
    _, lab = np.unique(group[lab], return_inverse=True)
    lab = lab.reshape(-1)
    return _absorb_tiny(vis, lab, min_part_fraction)


def part_ranks(vis: np.ndarray, lab: np.ndarray) -> np.ndarray:
    """(k,) convexity rank of each part: fraction of its distinct sample pairs visible."""
    k = int(lab.max()) + 1
    blk, size = _block_counts(vis, lab, k)
    pairs = size * (size - 1)
    return np.where(pairs > 0, np.diag(blk) / np.maximum(pairs, 1.0), 1.0)


def n_samples_for(n_points: int, p: LosParams) -> int:
    """Samples for an object of `n_points`: one per `points_per_sample`, clipped to
    [min_samples, n_samples]; pair tests grow with its square, so small clutter stays
    cheap while the objects that matter get the full count."""
    return int(
        min(
            n_points, np.clip(n_points // p.points_per_sample, p.min_samples, p.n_samples)
        )
    )


def wcseg(
    points: np.ndarray,
    camera: Camera,
    free_depth: np.ndarray | None,
    p: LosParams,
    rng: np.random.Generator,
    refine: bool = True,
) -> WcsegResult:
    """Segment one object's (n, 3) world-frame points into weakly convex parts.

    `free_depth` is the output of `free_space_image` for the frame (None when the cloud
    has no depth image; then only the normal test (b) is used). `refine`: move the cut
    of the point labels onto the line-of-sight boundary (`refine_cut`, step 8); False
    leaves every point the label of its nearest sample. With `refine` and
    `p.snap_creases` the cut is then snapped to the concave crease between the parts
    (`snap_to_creases`, step 9).
    """
    pts = transform_points(camera.world2camera, np.asarray(points, dtype=np.float64))
    n = len(pts)
    eye = np.zeros(3)
    if n > p.max_surface_points:
        surf_idx = np.sort(rng.choice(n, p.max_surface_points, replace=False))
    else:
        surf_idx = np.arange(n)
    surface, normals, tree = smooth_and_normals(pts[surf_idx], eye, p.normal_k)
    m_target = n_samples_for(n, p)
    # farthest-point sampling over a random candidate subset: same spread, much faster
    cand = np.arange(n)
    if n > 4 * m_target:
        cand = np.sort(rng.choice(n, 4 * m_target, replace=False))
    sidx = cand[farthest_point_sample(pts[cand], m_target, rng)]
    # samples sit on the smoothed surface too: the mean of their surface neighbours
    _, nb = tree.query(pts[sidx], k=int(min(p.normal_k, len(surface))), workers=1)
    samples = surface[nb.reshape(len(sidx), -1)].mean(axis=1)
    m = len(samples)
    if m < p.min_samples:
        lab_s = np.zeros(m, dtype=np.int64)
        vis = np.ones((m, m), dtype=bool)
    else:
        lookup = _NearestLookup(
            surface, p.lookup_voxel_m, p.lookup_max_cells, pad_m=2 * p.normal_tol_m
        )
        vis = visibility_matrix(samples, lookup, surface, normals, camera, free_depth, p)
        min_size = max(int(np.ceil(p.min_part_fraction * m)), 2)
        lab_s = spectral_clusters(vis, p.tau, min_size, p.n_clusters_max)
        lab_s = merge_weakly_convex(vis, lab_s, p.tau, p.min_part_fraction)
    if m and int(lab_s.max()) == 0:  # one part: every point's label is 0
        labels = np.zeros(n, dtype=np.int64)
    else:
        sample_tree = cKDTree(samples)
        _, nearest = sample_tree.query(pts, workers=1)
        labels = lab_s[nearest]
        if refine:
            labels = refine_cut(
                pts, labels, samples, lab_s, nearest, sample_tree, lookup, surface,
                normals, camera, free_depth, p,
            )  # fmt: skip
            if p.snap_creases:
                sd, _ = sample_tree.query(samples, k=2, workers=1)
                labels = snap_to_creases(
                    pts, labels, surface, normals, surf_idx, tree,
                    float(np.median(sd[:, 1])),
                )
    return WcsegResult(
        labels=labels.astype(np.int64),
        n_parts=int(lab_s.max()) + 1 if m else 0,
        sample_index=sidx,
        sample_labels=lab_s,
        visibility=vis,
        part_rank=part_ranks(vis, lab_s) if m else np.zeros(0),
    )


def cap_parts(res: WcsegResult, max_parts: int) -> np.ndarray:
    """Point labels of `res` after merging best-seeing part pairs down to `max_parts`."""
    lab = res.sample_labels.copy()
    mapping = np.arange(int(lab.max()) + 1)
    while int(lab.max()) + 1 > max_parts:
        k = int(lab.max()) + 1
        blk, size = _block_counts(res.visibility, lab, k)
        cross = blk / np.maximum(np.outer(size, size), 1.0)
        np.fill_diagonal(cross, -1.0)
        a, b = sorted(np.unravel_index(int(np.argmax(cross)), cross.shape))
        lab[lab == b] = a
        mapping[mapping == b] = a
        _, lab = np.unique(lab, return_inverse=True)
        _, mapping = np.unique(mapping, return_inverse=True)
    return mapping[res.labels].astype(np.int64)
