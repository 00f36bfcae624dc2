"""Dominant planes of a scene: the support (floor or table top) and planar structures.

Pure core, no I/O. `detect_planes` finds, on the (decimated) points of one frame:

1. **Horizontal planes** by a height histogram over directions in a cone around "up"
   (every direction in the cone is tried, so a floor holding 10 % of the points is
   found as surely as a table holding 60 %): for each direction the points' heights
   are binned at the inlier threshold and the fullest bin wins; the best
   (direction, height) is refined by least squares, its inliers are set aside, and the
   search repeats. "Up" is the given `up` (a `--support-up` hint or the world z of a
   known pose) or, without a pose, the image's up (the camera's -y): images are
   upright within ~35 deg.
2. **Other planes** (walls, cabinet fronts) by seeded RANSAC on what is left.

A plane counts as a structure only through its connected patches (image-grid
connectivity) whose surface area reaches `min_area_m2`; the support needs no area.
Sign matters: a horizontal plane the camera sees from below (a ceiling, a table's
underside) faces the other way and is never the support.

Support choice among the horizontal planes facing up: the floor is the lowest one; a
table is one above the floor with object points on it; the support is the table with
most inliers when it has at least as many as the floor, else the floor. A vertical
plane is never the support. Uncertain choices (two comparable candidates, a support
tilted from up, far from the hint, none found) are returned as warnings.

Inlier bands are depth-adaptive: max(threshold, 2 sigma_z(z) + q(z) / 2), so a floor at
3 m (sigma_z 1.4 cm, disparity step 2.9 cm) is claimed whole instead of leaving a halo
of stray points that would become dozens of "objects".
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from .plane_ransac import fit_plane_ransac
from .plane_search import (
    horizontal_candidates,
    inlier_band_m,
    plane_polygon,
    polygon_width_m,
)
from .plane_search import refine_plane as _refine

#: A horizontal plane more than this above the floor is a table candidate.
TABLE_MIN_HEIGHT_M = 0.2
#: A planar patch narrower than this (its polygon's smallest width) is no structure,
#: nor narrower than this many inlier bands (a strip where a wall crosses the plane).
STRUCTURE_MIN_WIDTH_M = 0.3
STRIP_WIDTH_BANDS = 4.0
#: A patch's points' local normals agree with its plane's: median |cos| at least this.
PATCH_MIN_NORMAL_COS = 0.6
#: A table the optical axis meets within this range is the one the camera looks at
#: (a workspace: the Kinect resolves objects on it up to ~2 m).
TABLE_VIEW_MAX_M = 2.0
#: A table support takes its top's edge faces: points down to this depth below the
#: top, within this margin of its polygon.
TABLE_SLAB_M = 0.06
TABLE_EDGE_M = 0.03
#: Object points within this height above a table's polygon count as "on" it.
ON_TABLE_HEIGHT_M = 0.4
#: Two support candidates are "comparable" (warned about) above this inlier ratio.
COMPARABLE_RATIO = 0.5
#: A plane whose normal is within this of horizontal is a wall.
WALL_MAX_TILT_DEG = 20.0
#: Warn when the chosen support is tilted this much from a given up / the image up.
TILT_WARN_DEG = 10.0
TILT_WARN_UPRIGHT_DEG = 30.0
#: The search for walls stops after this many RANSAC planes in a row without a patch.
RANSAC_MAX_MISSES = 3
#: At most this many horizontal planes.
MAX_HORIZONTAL = 4


@dataclass(frozen=True)
class PlaneParams:
    """How planes are searched and judged. Lengths in metres, angles in degrees."""

    up: np.ndarray
    """Unit 'up' in the points' frame (hint, known pose or image up)."""
    up_source: str
    """"hint" (--support-up), "pose" (world z of a known pose) or "upright" (image)."""
    cone_deg: float
    """Horizontal planes have normals within this of `up`."""
    threshold_m: float
    """Inlier distance near the camera (the band grows with depth)."""
    clearance_m: float
    """Points this close above the support (contact points) go with it."""
    min_points: int
    """A support needs at least this many inliers (points as given)."""
    min_area_m2: float
    """A patch is a planar structure from this surface area on."""
    max_planes: int
    """At most this many planes in all."""
    iterations: int
    """RANSAC hypotheses per non-horizontal plane."""
    min_object_points: int
    """Object points on a table that make it a table (points as given)."""


@dataclass(frozen=True)
class DetectedPlane:
    """A plane found in the points: equation (normal toward the camera side), the
    points it claims (indices into the points given), its patches' convex polygon,
    kind and provenance."""

    equation: np.ndarray
    claimed: np.ndarray
    polygon: np.ndarray
    kind: str
    n_points: int
    area_m2: float
    meta: dict = field(default_factory=dict)


@dataclass(frozen=True)
class PlaneScene:
    """What `detect_planes` found: planes (structures, support among them), the index
    of the support in `planes` (None when none), the support's role ("floor" or
    "table"), the points claimed by any plane, warnings and the choice record."""

    planes: tuple[DetectedPlane, ...]
    support: int | None
    support_role: str | None
    claimed: np.ndarray
    warnings: tuple[str, ...]
    choice: dict

    @property
    def support_equation(self) -> np.ndarray | None:
        return None if self.support is None else self.planes[self.support].equation


def _patches(
    members: np.ndarray,
    area: np.ndarray,
    components: Callable[[np.ndarray], np.ndarray],
    min_area_m2: float,
    pts: np.ndarray,
    n: np.ndarray,
    d: float,
    band: np.ndarray,
    normals: np.ndarray | None = None,
) -> list[np.ndarray]:
    """Connected patches (index arrays) of `members` with surface area >= min_area_m2,
    largest first. A patch's area is the smaller of its points' areas and its convex
    polygon's, and its polygon must be at least max(STRUCTURE_MIN_WIDTH_M,
    STRIP_WIDTH_BANDS x its median inlier band) wide: where a wall crosses another
    plane's band the inliers form a strip as wide as the wall's depth noise. With
    `normals` (local surface normals, NaN unknown) the patch's median |cos| to the
    plane normal must reach PATCH_MIN_NORMAL_COS (a strip of a crossing wall has
    normals across the plane's)."""
    if len(members) == 0:
        return []
    lab = components(members)
    tot = np.bincount(lab, weights=area[members])
    out = []
    for k in np.flatnonzero(tot >= min_area_m2):
        patch = members[lab == k]
        poly, pa = plane_polygon(pts[patch], n, d)
        a = min(float(tot[k]), pa)
        wmin = max(
            STRUCTURE_MIN_WIDTH_M, STRIP_WIDTH_BANDS * float(np.median(band[patch]))
        )
        if a < min_area_m2 or polygon_width_m(poly) < wmin:
            continue
        if normals is not None:
            c = np.abs(normals[patch] @ n)
            c = c[np.isfinite(c)]
            if len(c) and float(np.median(c)) < PATCH_MIN_NORMAL_COS:
                continue
        out.append((a, int(patch[0]), patch))
    out.sort(key=lambda t: (-t[0], t[1]))
    return [t[2] for t in out]


def _looked_at(view, forward, n, d, poly) -> bool:
    """Whether the optical axis from `view` meets the plane inside its polygon."""
    if forward is None or len(poly) < 3:
        return False
    from .hulls import polygon_edge_distance

    den = float(n @ forward)
    if abs(den) < 1e-9:
        return False
    t = -(float(n @ view) + d) / den
    if t <= 0 or t > TABLE_VIEW_MAX_M:
        return False
    hit = np.asarray(view, dtype=np.float64) + t * np.asarray(forward, dtype=np.float64)
    return bool(polygon_edge_distance(poly, n, hit[None])[0] <= 0.0)


def _band_claim(pts, band, n, d, poly, params: PlaneParams, is_support: bool):
    """(n,) bool: points in the plane's band whose projection lies inside its polygon
    grown by the threshold. A table support claims a slab: from TABLE_SLAB_M below its
    top to the clearance above, over its polygon grown by TABLE_EDGE_M (the top's edge
    faces); everything lower (chairs, legs, the floor's objects) stays."""
    from .hulls import polygon_edge_distance

    sd = pts @ n + d
    if is_support:  # the table top as a slab: its edge faces go with it
        top = np.maximum(band, params.clearance_m)
        bottom, margin = np.maximum(band, TABLE_SLAB_M), TABLE_EDGE_M
    else:
        top, bottom, margin = band, band, params.threshold_m
    out = (sd >= -bottom) & (sd <= top)
    idx = np.flatnonzero(out)
    out[idx] = polygon_edge_distance(poly, n, pts[idx]) <= margin
    return out


def claim_points(
    scene: PlaneScene, pts: np.ndarray, depth: np.ndarray, params: PlaneParams
) -> np.ndarray:
    """(n,) bool: which of other (n, 3) points (e.g. full-resolution pixels) the planes
    of `scene` claim, by the same rules as in `detect_planes` (the floor takes its band
    and all below it; other planes their band over their polygon)."""
    band = inlier_band_m(depth, params.threshold_m)
    out = np.zeros(len(pts), dtype=bool)
    for k, p in enumerate(scene.planes):
        n, d = p.equation[:3], float(p.equation[3])
        if p.meta.get("claim") == "below":
            out |= pts @ n + d <= np.maximum(band, params.clearance_m)
        else:
            out |= _band_claim(pts, band, n, d, p.polygon, params, k == scene.support)
    return out


def _tilt_deg(n: np.ndarray, up: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip(abs(n @ up), -1.0, 1.0))))


def detect_planes(
    pts: np.ndarray,
    view: np.ndarray,
    depth: np.ndarray,
    area: np.ndarray,
    params: PlaneParams,
    rng: np.random.Generator,
    components: Callable[[np.ndarray], np.ndarray],
    find_structures: bool = True,
    forward: np.ndarray | None = None,
    normals: np.ndarray | None = None,
) -> PlaneScene:
    """Planes of (n, 3) points seen from `view` (see module docstring).

    depth : (n,) camera depth of each point (sets its inlier band); area : (n,) surface
    area each point stands for at normal incidence (m^2; divided by the cosine of the
    incidence here); components(idx) -> connected-component labels of the points idx;
    forward : the camera's optical axis (a table it looks at is preferred as support);
    normals : (n, 3) local surface normals (NaN unknown) or None.
    """
    n_pts = len(pts)
    up = np.asarray(params.up, dtype=np.float64)
    up = up / np.linalg.norm(up)
    band = inlier_band_m(depth, params.threshold_m)
    ray = pts - view
    ray /= np.maximum(np.linalg.norm(ray, axis=1, keepdims=True), 1e-9)
    warnings: list[str] = []
    claimed = np.zeros(n_pts, dtype=bool)

    def patches_of(members: np.ndarray, n: np.ndarray, d: float) -> list[np.ndarray]:
        return _patches(
            members, eff_area(n), components, params.min_area_m2, pts, n, d, band, normals
        )

    found: list[dict] = []

    def eff_area(n: np.ndarray) -> np.ndarray:
        return area / np.maximum(np.abs(ray @ n), 0.2)

    horiz = horizontal_candidates(
        pts,
        band,
        up,
        params.cone_deg,
        params.min_points,
        min(MAX_HORIZONTAL, params.max_planes),
        rng,
    )
    for n, d, inl in horiz:
        cam_h = float(n @ view + d)
        facing_up = cam_h > 0
        found.append(
            {
                "n": n if facing_up else -n,
                "d": d if facing_up else -d,
                "inl": inl,
                "horizontal": True,
                "facing_up": facing_up,
                "cam_height": cam_h,
            }
        )
    # support choice among the large horizontal planes facing up
    for f in found:  # connected patches: a slice through walls and clutter has none
        f["patches"] = patches_of(np.flatnonzero(f["inl"]), f["n"], f["d"])
        f["area"] = float(eff_area(f["n"])[f["inl"]].sum())
    ups = [f for f in found if f["facing_up"] and f["patches"]]
    floor = max(ups, key=lambda f: f["cam_height"]) if ups else None
    tables = []
    rest = ~np.any([f["inl"] for f in found], axis=0) if found else np.ones(n_pts, bool)
    for f in ups:
        if f is floor or floor["cam_height"] - f["cam_height"] < TABLE_MIN_HEIGHT_M:
            continue
        f["patch"] = f["patches"][0]  # a table is one connected top
        poly, _ = plane_polygon(pts[f["patch"]], f["n"], f["d"])
        if len(poly) < 3:
            continue
        hgt = pts @ f["n"] + f["d"]
        near = rest & (hgt > band) & (hgt < ON_TABLE_HEIGHT_M)
        from .hulls import polygon_edge_distance

        cand = np.flatnonzero(near)
        on = cand[polygon_edge_distance(poly, f["n"], pts[cand]) <= 0.0]
        f["objects_on"] = int(len(on))
        f["looked_at"] = _looked_at(view, forward, f["n"], f["d"], poly)
        if len(on) >= params.min_object_points:
            tables.append(f)
    table = max(tables, key=lambda f: len(f["patch"])) if tables else None
    support = None
    role = None
    n_floor = np.count_nonzero(floor["inl"]) if floor else 0
    n_table = len(table["patch"]) if table else 0
    if table is not None and (n_table >= n_floor or table["looked_at"]):
        support, role = table, "table"
    elif floor is not None:
        support, role = floor, "floor"
    if table is not None and floor is not None:
        lo, hi = sorted((n_floor, n_table))
        if lo >= COMPARABLE_RATIO * hi:
            warnings.append(
                f"support: two candidates, a floor ({n_floor} points, camera "
                f"{floor['cam_height']:.2f} m above) and a table ({n_table} points, "
                f"{floor['cam_height'] - table['cam_height']:.2f} m above the floor); "
                f"chose the {role}"
            )
    if support is None:
        downs = [f for f in found if not f["facing_up"]]
        warnings.append(
            "support: no horizontal plane facing up "
            f"(within {params.cone_deg:.0f} deg of the {params.up_source} up)"
            + (f"; {len(downs)} seen from below (ceiling) rejected" if downs else "")
            + "; nothing removed as support"
        )
    else:
        tilt = _tilt_deg(support["n"], up)
        lim = TILT_WARN_UPRIGHT_DEG if params.up_source == "upright" else TILT_WARN_DEG
        if tilt > lim:
            what = {
                "hint": "from the --support-up hint",
                "pose": "from the world z of the camera pose",
                "upright": "from the image's up (is the camera upright?)",
            }[params.up_source]
            warnings.append(f"support: plane tilted {tilt:.1f} deg {what}")
    # the support's normal is the best estimate of up from here on
    up_true = up if support is None else support["n"]
    # claims of the horizontal planes
    planes: list[DetectedPlane] = []
    sup_index = None

    def add(n, d, cl, poly_pts, kind, n_inl, meta) -> bool:
        poly, a = plane_polygon(pts[poly_pts], n, d)
        if len(poly) < 3:
            return False
        claimed[cl] = True
        planes.append(DetectedPlane(np.append(n, d), cl, poly, kind, n_inl, a, meta))
        return True

    for f in found:
        n, d, inl = f["n"], f["d"], f["inl"]
        meta = {
            "tilt_deg": round(_tilt_deg(n, up), 2),
            "camera_height_m": round(f["cam_height"], 4),
            "horizontal": True,
        }
        n_inl = int(np.count_nonzero(inl))
        if f is floor or f is support:
            if f is floor:  # its band and everything below it
                sd = pts @ n + d
                cl = np.flatnonzero(sd <= np.maximum(band, params.clearance_m))
                claim = "below"
                poly_pts = np.flatnonzero(inl)
            else:  # a table support: its band over its top's polygon only
                poly_pts = f["patch"]
                poly, _ = plane_polygon(pts[poly_pts], n, d)
                cl = np.flatnonzero(_band_claim(pts, band, n, d, poly, params, True))
                claim = "band"
                n_inl = len(poly_pts)
            kind = "support" if f is support else "floor"
            meta.update(claim=claim, role="floor" if f is floor else "table")
            if add(n, d, cl, poly_pts, kind, n_inl, meta) and f is support:
                sup_index = len(planes) - 1
            if f is floor:
                continue
            inl = inl & ~claimed  # other tops at the table's height: tables
        if not find_structures:
            continue
        patches = f["patches"]
        if f is support:  # its top is claimed: other tops at its height
            patches = patches_of(np.flatnonzero(inl), n, d)
        for patch in patches:
            kind = "table" if f["facing_up"] else "structure"
            add(n, d, patch, patch, kind, len(patch), dict(meta, claim="band"))
    # other planes: walls and large structures, by RANSAC on what is left
    if find_structures:
        pool = ~claimed
        misses = 0  # RANSAC planes in a row without a large patch
        while len(planes) < params.max_planes and misses < RANSAC_MAX_MISSES:
            misses += 1
            idx = np.flatnonzero(pool)
            if len(idx) < params.min_points:
                break
            pl = fit_plane_ransac(
                pts[idx], params.threshold_m, rng, params.iterations, viewpoint=view
            )
            if pl is None or len(pl.inliers) < params.min_points:
                break
            n, d, inl = _refine(pts, band, pl.normal, pl.d)
            if n @ view + d < 0:
                n, d = -n, -d
            inl &= pool
            pool[idx[pl.inliers]] = False
            pool &= ~inl
            tilt = _tilt_deg(n, up_true)
            kind = "wall" if tilt >= 90.0 - WALL_MAX_TILT_DEG else "structure"
            meta = {"tilt_deg": round(tilt, 2), "horizontal": False, "claim": "band"}
            for patch in patches_of(np.flatnonzero(inl), n, d):
                if len(planes) < params.max_planes:
                    add(n, d, patch, patch, kind, len(patch), dict(meta))
                    misses = 0
    choice = {
        "up": np.round(up, 4).tolist(),
        "up_source": params.up_source,
        "cone_deg": params.cone_deg,
        "support_role": role,
        "horizontal_candidates": [
            {
                "points": int(np.count_nonzero(f["inl"])),
                "camera_height_m": round(f["cam_height"], 3),
                "facing_up": bool(f["facing_up"]),
                "objects_on": f.get("objects_on"),
                "looked_at": f.get("looked_at"),
                "area_m2": round(f["area"], 3),
            }
            for f in found
        ],
    }
    return PlaneScene(tuple(planes), sup_index, role, claimed, tuple(warnings), choice)


def plane_params_for(cfg, camera2world: np.ndarray, grid_stride: int = 1) -> PlaneParams:
    """PlaneParams from a FilterConfig and the camera pose.

    Up is, in order: cfg.support_up (a hint, cone plane_max_tilt_deg); the world z of a
    known pose (camera2world not the identity; the robot-base world is z-up); else the
    image's up, the camera's -y in the world frame (cone upright_max_tilt_deg).
    """
    c2w = np.asarray(camera2world, dtype=np.float64)
    if cfg.support_up is not None:
        up, src, cone = np.asarray(cfg.support_up, float), "hint", cfg.plane_max_tilt_deg
    elif not np.allclose(c2w, np.eye(4)):
        up, src, cone = np.array([0.0, 0.0, 1.0]), "pose", cfg.plane_max_tilt_deg
    else:
        up, src, cone = -c2w[:3, 1], "upright", cfg.upright_max_tilt_deg
    s2 = max(int(grid_stride), 1) ** 2
    return PlaneParams(
        up=up / np.linalg.norm(up),
        up_source=src,
        cone_deg=float(cone),
        threshold_m=cfg.plane_threshold_m,
        clearance_m=cfg.plane_clearance_m,
        min_points=int(cfg.plane_min_points),
        min_area_m2=cfg.structure_min_area_m2,
        max_planes=int(cfg.max_planes),
        iterations=int(cfg.plane_iterations),
        min_object_points=max(1, int(cfg.cluster_min_points) // s2),
    )


def to_obstacles(scene: PlaneScene, scale_points: int = 1) -> tuple:
    """The planes of `scene` as `kinect2hull.hulls.PlanarObstacle`s ("plane0", ...);
    n_points counts full-resolution points (grid nodes times `scale_points`)."""
    from .hulls import PlanarObstacle

    out = []
    for k, p in enumerate(scene.planes):
        meta = {kk: v for kk, v in p.meta.items() if v is not None and kk != "claim"}
        meta["area_m2"] = round(float(p.area_m2), 4)
        out.append(
            PlanarObstacle(
                id=f"plane{k}",
                normal=np.asarray(p.equation[:3], dtype=np.float64),
                offset=float(p.equation[3]),
                polygon=np.asarray(p.polygon, dtype=np.float64),
                n_points=int(p.n_points) * int(scale_points),
                kind=p.kind,
                meta=meta,
            )
        )
    return tuple(out)
