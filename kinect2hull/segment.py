"""Object clouds to convex pieces: the pure core of the `segment` stage.

One entry point, `decompose_objects` (hulls only), and `decompose_objects_labeled`
(hulls plus per-point part labels, so every hull traces back to its pixels). Methods:

- "wcseg" (default): line-of-sight weak-convex segmentation (`wcseg.py`), then
  single-view completion (`completion.py`) and a vertex-capped, optionally inflated
  hull per part (`hullops.bounded_hull`).
- "coacd": completion of the whole object, watertight voxel mesh, CoACD in a guarded
  subprocess (`decompose.py`), the same hull post-processing per CoACD part.

Hull ids are `obj{object}-p{k}` with parts ordered by the height of their visible
points' centroid above the support plane (world z without one), ties by point count
(larger first), then by label: stable for the same input and seed.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, fields

import numpy as np

from .camera import Camera
from .completion import COMPLETION_METHODS, CompletionParams, complete_points
from .errors import ConfigError, DataError
from .freespace import FreeSpace, free_depth_image, owner_image
from .hullops import bounded_hull
from .hulls import Hull
from .pieces import Decomposition, ObjectCloud, denoise  # noqa: F401 (re-exported)
from .validate import check_choice, check_nonnegative, check_positive
from .wcseg import LosParams, free_space_image, wcseg

METHODS = ("wcseg", "coacd")


@dataclass(frozen=True)
class SegmentConfig:
    """Parameters of the convex-piece stage. Lengths in metres.

    Defaults were chosen on ray-cast Kinect scenes and checked on the TUM fr2 desk and
    PCL milk/bottles frames; they are not tuned per scene.
    """

    method: str = "wcseg"
    """"wcseg" (line-of-sight segmentation, fast) or "coacd" (mesh + CoACD, slow)."""
    tau: float = 0.95
    """Weak-convexity threshold: parts merge while their union's convexity rank (and
    the cross rank between them) stays >= tau. 1 = strictly convex."""
    n_samples: int = 100
    """Most points sampled per object (farthest-point) for the line-of-sight graph."""
    min_samples: int = 24
    """Fewest samples per object; objects that give fewer are one part."""
    points_per_sample: int = 12
    """Object points per sample below `n_samples` (small clutter gets fewer samples)."""
    n_segment_samples: int = 5
    """Interior points tested on each sample-pair segment."""
    normal_k: int = 12
    """Neighbours of the local plane fit (smoothed position and normal per point)."""
    normal_tol_m: float = 0.002
    """Constant part of the normal-test tolerance: a segment point farther than this
    plus `normal_tol_sigma` * sigma_z(range) in front of its nearest (smoothed) surface
    point, along that point's outward normal, is outside."""
    normal_tol_sigma: float = 1.0
    """Multiple of the Kinect axial noise added to the normal-test tolerance."""
    free_space_tol_m: float = 0.006
    """Constant part of the free-space tolerance: a segment point is in seen free space
    when the measured depth at its pixel exceeds its depth by more than this plus
    `free_space_tol_sigma` * sigma_z(z)."""
    free_space_tol_sigma: float = 3.0
    """Multiple of the Kinect axial noise sigma_z(z) added to the free-space tolerance."""
    free_space_erode_px: int = 2
    """Min-filter radius (pixels) on the depth image before the free-space test, so
    silhouette rounding never opens a false line of sight."""
    lookup_voxel_m: float = 0.004
    """Voxel size of the nearest-surface-point lookup table (grown for large objects
    to stay within `lookup_max_cells`)."""
    lookup_max_cells: int = 20000
    """Cap on the lookup table size per object."""
    n_clusters_max: int = 10
    """Most parts the spectral bisection may create per object (the count is found by
    the convexity criterion below that)."""
    min_part_fraction: float = 0.05
    """Parts with fewer samples than this fraction join the part they see best."""
    max_surface_points: int = 1000
    """Points per object used as the surface for the normal test (random subset)."""
    snap_creases: bool = False
    """Snap wcseg's cut to the concave crease between parts (`wcseg_refine.
    snap_to_creases`, wcseg step 9): visible cut error median 1.5 -> 1.2 cm on the
    random tabletops, but the hulls of some named layouts get worse (see wcseg);
    False leaves the line-of-sight refined cut."""
    max_parts: int = -1
    """Cap on parts per object for wcseg (-1 = no cap); extra parts merge best-first."""
    completion: str = "extrude"
    """Single-view completion: "extrude", "plane" or "none" (see completion.py)."""
    completion_depth_factor: float = 1.05
    """Assumed depth of a part along the view = factor * its visible width (1.05: a
    circle is as deep as wide, plus 5% for the width lost to noise)."""
    min_thickness_m: float = 0.01
    """Lower bound of the extrusion thickness."""
    max_thickness_m: float = 0.3
    """Upper bound of the extrusion thickness (and of "plane" extrusion)."""
    ground_contact_m: float = 0.02
    """A part whose lowest point is within this height of the support plane rests on
    it and is also dropped vertically onto it."""
    ground_below_m: float = 0.002
    """Dropped parts reach this far below the fitted support plane (its fit error)."""
    silhouette_px: float = 1.25
    """Pixels of silhouette assumed lost per side (edge filter, mixed pixels); the
    completion widens each part by this many pixels at its depth."""
    denoise_k: int = 8
    """Hulls are built from positions averaged over this many neighbours (1 = raw)."""
    margin_m: float = 0.0
    """Safety margin: hull planes are moved outward by this (conservative offset)."""
    max_vertices: int = 64
    """Vertex cap per hull (physics engines want <= 64); capped hulls still contain
    every point (see hullops.bounded_hull)."""
    coacd_threshold: float = 0.05
    """CoACD concavity threshold (smaller = more parts)."""
    max_hulls: int = -1
    """CoACD max_convex_hull per object (-1 = no cap)."""
    coacd_voxel_m: float = 0.005
    """Voxel size of the occupancy grid meshed for CoACD."""
    coacd_smooth_iterations: int = 10
    """Taubin smoothing passes on the voxel mesh before CoACD (0 = none)."""
    coacd_timeout_s: float = 300.0
    """Wall-time limit for the CoACD subprocess (all objects of a frame)."""
    min_segment_points: int = 300
    """Objects with fewer points are one part without the line-of-sight analysis (about
    3 x 3 cm at 1 m: too small to split reliably, and it keeps clutter cheap)."""
    min_object_points: int = 10
    """Objects with fewer points are skipped (reported in `Decomposition.skipped`)."""
    free_space_carving: bool = True
    """With a depth image, "extrude" completion is bounded per point by the seen-free
    space and grows into occluded (unknown) space (`completion.complete_carved`);
    False restores the fixed rules (extrusion, drop when the lowest point is within
    `ground_contact_m` of the support)."""
    occluded_extent_factor: float = 1.5
    """How far a part may be completed into occluded space across or toward the view,
    in multiples of its visible extent (the free space usually stops it sooner). 2.0
    until the sweeps went past occluder edges (`sweep_past_occluder_edges`). With
    them and the rules after it (`occluded_width_factor`, `flat_top_base_probe_m`),
    on the random layouts 1-24, 301-316, 341-372, 373-404 (328 objects): under 99 %
    coverage 24 / 23 / 23 at 1.5 / 1.75 / 2.0, seen-free over true volume 0.293 /
    0.241 / 0.260 / 0.229 at 1.5, 0.304 / 0.260 / 0.285 / 0.248 at 1.75, 0.311 /
    0.279 / 0.314 / 0.268 at 2.0. At 1.75 the named touching boxes are covered (98.8 %
    at 1.5), but on the real frames the hulls grow into every occluded gap of the
    clutter: TUM desk hull volume 0.36 -> 0.50 m^3, TUM ...166 0.38 -> 0.52 m^3, and
    TUM ...165 over 5 % seen-free (bench/real_frames.py). Chosen on those seeds, the
    named layouts and the real frames."""
    back_from_sources: bool = True
    """The carved extrusion away from the camera starts from the visible source points
    as well as from the hull vertices (`completion.complete_carved` step 2): per-point
    clipping makes it non-affine, and a bottle's body under its shoulder, whose paths
    stop at once, lost a few millimetres of its back (random 1-24 and 301-316: objects
    under 99 % coverage 16 -> 10 of 129)."""
    occluded_width_factor: float = 0.5
    """The thickness behind a part (the depth prior "as deep as wide") counts this
    share of the width its sweeps found hidden beside it, across the view, on top of
    its seen width: a part whose outline an occluder cuts may be wider, and so deeper,
    behind it (a bottle half hidden behind a box beside it). Random layouts
    1-24, 301-316, 341-372, 373-404 (with the sweeps past occluder edges): objects
    under 99 % coverage 31 / 27 / 24 at 0 / 0.25 / 0.5, seen-free over true volume
    0.274 / 0.234 / 0.264 / 0.213 at 0 and 0.292 / 0.232 / 0.261 / 0.228 at 0.5;
    chosen on those diagnostic seeds."""
    flat_top_base_probe_m: float = 0.02
    """The flat-top rule (only `min_thickness_m` behind a part whose top outlines its
    footprint) does not apply when the space this far below the part's lowest
    visible points is mostly hidden behind another object: the camera then sees only
    the part's upper end above an occluder, and the part may be wider below (0
    disables). Random layouts (as `occluded_width_factor`): a bottle seen by its
    shoulder above a box, 0.65 -> 0.86 covered; a standing pair 0.91 -> 0.94; no
    object lower; seen-free over true volume 0.292 / 0.232 / 0.261 / 0.228 ->
    0.293 / 0.241 / 0.260 / 0.229. The 2 cm is a round figure, not tuned."""
    sweep_past_occluder_edges: bool = True
    """A part's own pixel mask for its sweeps leaves out the pixels that show a
    surface nearer than the part (`FreeSpace.part_mask`): the mask is closed over the
    sparse pixels and reached over an occluder's edge, where a sweep then counted the
    occluder's pixels as the part's own and stopped (random layouts 1-24, 301-316,
    341-372, 373-404: objects under 99 % coverage 35 -> 31 of 328, under 99 % within
    1 cm 12 -> 8; a cylinder seen only by part of its top beside a box in front, 0.71
    -> 1.00 covered)."""
    corner_sweep: bool = True
    """Occluded-space sweeps take a second, perpendicular step from where the first
    stopped (across then along the view, and along the view then across), so a part
    hidden in an occluder's shadow is completed into the shadow's far corners."""
    thin_split: bool = True
    """With a depth image, pieces whose hulls are more than 4 % seen-free (slatted
    backs, shelves, L-shaped completions) are split further (`thin_split.py`)."""

    def __post_init__(self) -> None:
        from .validate import check_fields

        check_fields(self, "segment")  # types first (issue 16); ranges below
        check_choice(self.method, METHODS, "segment method")
        check_choice(self.completion, COMPLETION_METHODS, "completion method")
        if not 0.0 < float(self.tau) <= 1.0:
            raise ConfigError(f"segment tau: must be in (0, 1], got {self.tau!r}")
        for name in (
            "n_samples",
            "min_samples",
            "points_per_sample",
            "n_segment_samples",
            "normal_k",
            "n_clusters_max",
            "max_surface_points",
            "lookup_max_cells",
            "denoise_k",
            "min_object_points",
            "min_segment_points",
        ):
            v = getattr(self, name)
            if not isinstance(v, (int, np.integer)) or isinstance(v, bool) or v < 1:
                raise ConfigError(
                    f"segment {name}: must be a positive integer, got {v!r}"
                )
        if not isinstance(self.max_vertices, (int, np.integer)) or self.max_vertices < 8:
            raise ConfigError(
                f"segment max_vertices: must be an integer >= 8, got "
                f"{self.max_vertices!r}"
            )
        for name in ("max_hulls", "max_parts"):
            v = getattr(self, name)
            if not isinstance(v, (int, np.integer)) or (v < 1 and v != -1):
                raise ConfigError(
                    f"segment {name}: must be -1 or a positive integer, got {v!r}"
                )
        for name in (
            "lookup_voxel_m",
            "completion_depth_factor",
            "min_thickness_m",
            "max_thickness_m",
            "coacd_threshold",
            "coacd_voxel_m",
            "coacd_timeout_s",
        ):
            check_positive(getattr(self, name), f"segment {name}")
        for name in (
            "normal_tol_m",
            "free_space_tol_m",
            "free_space_tol_sigma",
            "normal_tol_sigma",
            "ground_contact_m",
            "margin_m",
            "ground_below_m",
            "silhouette_px",
            "min_part_fraction",
            "free_space_erode_px",
            "occluded_extent_factor",
        ):
            check_nonnegative(getattr(self, name), f"segment {name}")
        if self.min_thickness_m > self.max_thickness_m:
            raise ConfigError("segment min_thickness_m: must not exceed max_thickness_m")

    def los_params(self) -> LosParams:
        names = {f.name for f in fields(LosParams)}
        return LosParams(**{k: getattr(self, k) for k in names})

    def completion_params(self) -> CompletionParams:
        return CompletionParams(
            method=self.completion,
            depth_factor=self.completion_depth_factor,
            min_thickness_m=self.min_thickness_m,
            max_thickness_m=self.max_thickness_m,
            ground_contact_m=self.ground_contact_m,
            ground_below_m=self.ground_below_m,
            silhouette_px=self.silhouette_px,
            occluded_extent_factor=self.occluded_extent_factor,
            corner_sweep=self.corner_sweep,
            back_from_sources=self.back_from_sources,
            occluded_width_factor=self.occluded_width_factor,
            flat_top_base_probe_m=self.flat_top_base_probe_m,
        )


def order_parts(
    points: np.ndarray, labels: np.ndarray, support_plane: np.ndarray | None
) -> np.ndarray:
    """Map (n,) raw part labels to ordered part indices (centroid height, then size)."""
    raw = np.unique(labels[labels >= 0])
    up = (
        np.asarray(support_plane[:3])
        if support_plane is not None
        else np.array([0, 0, 1.0])
    )
    keys = []
    for r in raw:
        sel = labels == r
        keys.append(
            (round(float(points[sel].mean(axis=0) @ up), 6), -int(sel.sum()), int(r))
        )
    order = [k[2] for k in sorted(keys)]
    remap = -np.ones(int(labels.max()) + 1 if len(labels) else 0, dtype=np.int64)
    remap[np.array(order, dtype=np.int64)] = np.arange(len(order))
    out = -np.ones(len(labels), dtype=np.int64)
    out[labels >= 0] = remap[labels[labels >= 0]]
    return out


def part_hull(
    obj: ObjectCloud,
    sel: np.ndarray,
    k: int,
    camera: Camera,
    support_plane: np.ndarray | None,
    config: SegmentConfig,
    extra_meta: dict,
    completed: np.ndarray | None = None,
    points: np.ndarray | None = None,
    free: FreeSpace | None = None,
) -> Hull:
    """Hull of part k of `obj` (points `sel`): completion, margin, vertex cap, meta.

    `points` replaces `obj.points_world` for the hull (e.g. denoised positions).
    """
    pts = (obj.points_world if points is None else points)[sel]
    pix = obj.pixel_index[sel]
    if completed is None:
        z = (pts - camera.center_world) @ camera.camera2world[:3, 2]  # depth along axis
        pixel_m = float(np.median(z)) / camera.fx if len(z) else 0.0
        base = None
        if support_plane is not None:
            base = float((obj.points_world @ support_plane[:3]).min() + support_plane[3])
        completed, info = complete_points(
            pts,
            camera.center_world,
            support_plane,
            config.completion_params(),
            pixel_m,
            base_height_m=base,
            free=free,
            owner_id=obj.object,
            own_part=(
                None
                if free is None
                else free.part_mask(pix, z if config.sweep_past_occluder_edges else None)
            ),
        )
    else:
        info = {}
    meta = {
        "method": config.method,
        "margin_m": float(config.margin_m),
        "max_vertices": int(config.max_vertices),
        "part": int(k),
        "n_pixels": int(np.count_nonzero(pix >= 0)),
        "organised": bool(np.any(pix >= 0)),
        "labels": "per-point labels: Decomposition.labels[object] == part",
    }
    meta.update(info)
    meta.update(extra_meta)
    return bounded_hull(
        completed,
        f"obj{obj.object}-p{k}",
        obj.object,
        margin_m=config.margin_m,
        max_vertices=config.max_vertices,
        n_points=int(len(pts)),
        meta=meta,
    )


def _check_plane(support_plane: np.ndarray | None) -> np.ndarray | None:
    if support_plane is None:
        return None
    p = np.asarray(support_plane, dtype=np.float64).reshape(-1)
    if p.shape != (4,) or not np.all(np.isfinite(p)):
        raise DataError(f"support plane: expected 4 finite numbers, got {p.tolist()}")
    nrm = np.linalg.norm(p[:3])
    if nrm < 1e-9:
        raise DataError("support plane: normal is zero")
    return p / nrm


def decompose_objects_labeled(
    objects: list[ObjectCloud],
    camera: Camera,
    depth_m: np.ndarray | None,
    support_plane: np.ndarray | None,
    config: SegmentConfig,
    rng: np.random.Generator,
) -> Decomposition:
    """Convex pieces of every object plus per-point part labels.

    objects : the frame's object clouds (world frame, metres).
    camera : intrinsics and camera2world of the frame.
    depth_m : (height, width) float depth image in metres (0 or NaN = no return), the
        one the clouds were back-projected from; None for unorganised clouds (then the
        free-space test is off and only the normal test decides lines of sight).
    support_plane : [a, b, c, d] of the table top, normal up, or None.
    config : `SegmentConfig`. rng : the only source of randomness.
    """
    plane = _check_plane(support_plane)
    if depth_m is not None:
        depth_m = np.asarray(depth_m, dtype=np.float64)
        if depth_m.shape != (camera.height, camera.width):
            raise DataError(
                f"depth image: shape {depth_m.shape} does not match the camera "
                f"({camera.height}, {camera.width})"
            )
    if config.method == "coacd":
        from .decompose import coacd_objects

        return coacd_objects(objects, camera, plane, config, rng)
    free = (
        free_space_image(depth_m, int(config.free_space_erode_px))
        if depth_m is not None
        else None
    )
    los = config.los_params()
    space = None
    if free is not None and config.free_space_carving:
        space = FreeSpace(
            free_depth_image(depth_m, int(config.free_space_erode_px)),
            camera,
            float(config.free_space_tol_m),
            float(config.free_space_tol_sigma),
            raw=np.nan_to_num(depth_m.astype(np.float32), nan=0.0, posinf=0.0),
            owner=owner_image(objects, camera.width, camera.height),
        )
    hulls: list[Hull] = []
    labels: dict[int, np.ndarray] = {}
    skipped: list[str] = []
    for obj in sorted(objects, key=lambda o: o.object):
        n = len(obj.points_world)
        if n < config.min_object_points:
            labels[obj.object] = -np.ones(n, dtype=np.int64)
            skipped.append(f"object {obj.object}: {n} points < min_object_points")
            continue
        if n < config.min_segment_points:  # small clutter: one part, no line of sight
            raw = np.zeros(n, dtype=np.int64)
            res = None
        else:
            res = wcseg(obj.points_world, camera, free, los, rng)
            raw = res.labels
        if res is not None and config.max_parts > 0 and res.n_parts > config.max_parts:
            from .wcseg import cap_parts

            raw = cap_parts(res, config.max_parts)
        lab = order_parts(obj.points_world, raw, plane)
        hull_pts = denoise(obj.points_world, config.denoise_k, camera.center_world)
        first = len(hulls)
        for k in range(int(lab.max()) + 1):
            sel = lab == k
            r = int(raw[np.argmax(sel)])  # the raw label of part k
            rank = None  # not measured for objects too small to segment
            if res is not None and r < len(res.part_rank):
                rank = round(float(res.part_rank[r]), 4)
            try:
                h = part_hull(
                    obj,
                    sel,
                    k,
                    camera,
                    plane,
                    config,
                    {"convexity_rank": rank},
                    points=hull_pts,
                    free=space,
                )
            except DataError as exc:
                lab[sel] = -1
                skipped.append(f"object {obj.object} part {k}: {exc}")
                continue
            hulls.append(h)
        if space is not None and config.thin_split and len(hulls) > first:
            from .thin_split import split_object  # pieces bridging seen-free space

            def build(s, kk, obj=obj, hull_pts=hull_pts):
                meta = {"convexity_rank": None}
                return part_hull(
                    obj, s, kk, camera, plane, config, meta, points=hull_pts, free=space
                )

            lab, hulls[first:] = split_object(
                obj.object, obj.points_world, lab, hulls[first:], hull_pts, build,
                space, plane, max_total=config.max_parts,
            )  # fmt: skip
            # a hull cut's sides keep their parent's meta: count their own pixels
            for i in range(first, len(hulls)):
                m = hulls[i].meta
                n = int(np.count_nonzero(obj.pixel_index[lab == m["part"]] >= 0))
                if m.get("n_pixels") != n:
                    hulls[i] = dataclasses.replace(hulls[i], meta={**m, "n_pixels": n})
        labels[obj.object] = lab
    return Decomposition(hulls, labels, skipped)


def decompose_objects(
    objects: list[ObjectCloud],
    camera: Camera,
    depth_m: np.ndarray | None,
    support_plane: np.ndarray | None,
    config: SegmentConfig,
    rng: np.random.Generator,
) -> list[Hull]:
    """Convex pieces (hulls) of every object; see `decompose_objects_labeled`."""
    return decompose_objects_labeled(
        objects, camera, depth_m, support_plane, config, rng
    ).hulls
