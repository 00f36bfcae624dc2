"""Hull sets against ground truth: coverage, excess volume, phantom hulls, part counts.

Definitions (all world frame, metres):

- coverage: fraction of true object surface samples (uniform by area, seeded) inside
  the union of *all* hulls (plane test, tolerance `INSIDE_TOL_M`). A robot only cares
  that the obstacle is covered, whichever hull covers it. `coverage_margin` is the same
  with the plane tolerance `margin_m` (every hull plane moved out by the margin: the
  conservative offset of `hullops`).
- excess_volume: volume of the union of the hulls assigned to the object divided by the
  object's true volume. The union volume is a seeded Monte-Carlo estimate in the
  bounding box of the hulls; `excess_volume_se` is its standard error
  (box_volume * sqrt(p (1 - p) / n) / true_volume).
- assignment: each hull goes to the object that holds the largest share of its volume
  (Monte-Carlo samples inside the hull, occupancy of the true closed mesh); a hull with
  no sample inside any object goes to the object with most surface samples within
  `phantom_tol_m` of it; otherwise it is a phantom (touches no true object).
- parts: hulls assigned per object.
- volume_recall: fraction of the true solid inside the union of *all* hulls (seeded
  Monte-Carlo samples uniform inside the true mesh, plane tolerance `INSIDE_TOL_M`).
- seen_free_volume (with a `View` of the scene): volume of the object's assigned hulls
  that lies in space the noise-free ground-truth depth shows empty, divided by the
  object's true volume. A point x is seen free when the camera ray toward it meets the
  first true surface more than the noise band (`seen_free_tol_m` + `seen_free_sigma`
  sigma_z(range): the band the segmentation itself allows) beyond x (exact ray casting
  of every scene mesh, so it is the geometry's free space, not the pixel grid's).
- cut_error_m (multi-part objects, whose parts the scene lists): a true surface
  sample is mislabelled when no hull of its own part contains it but a hull of another
  part does; each assigned hull belongs to the part that leaves the fewest samples
  mislabelled (every mapping of hulls to parts is tried, up to `MAX_PART_MAPPINGS`;
  beyond that, and on ties, the part holding most of the hull's volume, from the
  Monte-Carlo samples of the assignment above: a hull built from one part's points
  whose completion swells into the other part's hidden volume is still the first
  part's). A mislabelled sample's distance to the nearest
  surface sample of another part (the true boundary) is its cut error; the 95th
  percentile is reported (0 when nothing is mislabelled, None when fewer hulls than
  parts were assigned: no cut was made). Samples no hull contains are coverage
  misses, not cut errors. Hulls of touching parts overlap where completion extends
  one part into space the camera cannot see (behind it, into the other part): a
  sample inside its own part's hull is not mislabelled because another part's hull
  reaches over it too.
- cut_error_deepest_m: the previous definition, kept for comparison: every sample goes
  to the assigned hull it lies deepest in, every hull to the part holding most of its
  samples. It counts such overlaps as mislabelling: with every visible point given
  its true part (an oracle segmentation, random layouts 1-16 + l-endon +
  touching-boxes, 28 two-part objects) its median is 6.4 cm (1 object within 1 cm),
  cut_error_m's is 0 (19 within 1 cm; the others are parts whose own hull leaves
  some of their hidden surface to the other part's hull).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .constants import INSIDE_TOL_M
from .errors import DataError
from .hullops import inside_any, union_volume_mc
from .hulls import Hull


@dataclass(frozen=True)
class EvalConfig:
    """Sampling parameters of the evaluation."""

    n_surface_samples: int = 20000
    """True-surface samples per object for coverage."""
    n_volume_samples: int = 200000
    """Monte-Carlo samples per object for the union volume."""
    n_hull_samples: int = 4000
    """Samples inside each hull for the assignment to objects."""
    margin_m: float = 0.01
    """Plane tolerance of `coverage_margin`."""
    phantom_tol_m: float = 0.005
    """A hull within this distance of a true surface touches it (not a phantom)."""
    n_recall_samples: int = 20000
    """Monte-Carlo samples inside each true solid for the volume recall."""
    seen_free_tol_m: float = 0.006
    """Constant part of the seen-free test's noise band (the segmentation's
    `free_space_tol_m`: a hull may reach this far into seen-free space)."""
    seen_free_sigma: float = 3.0
    """Multiple of the Kinect sigma_z(range) added to the band (the segmentation's
    `free_space_tol_sigma`)."""


@dataclass(frozen=True)
class TrueObject:
    """A ground-truth object: closed outward triangle mesh in the world frame.

    `parts`: for objects made of several solids (an L of two boxes, touching pairs),
    one (vertices, faces) closed mesh per part; the object's occupancy is then the
    union of the parts' (the object mesh may be their unmerged concatenation).
    """

    name: str
    vertices: np.ndarray
    faces: np.ndarray
    kind: str = "mesh"
    parts: tuple = ()
    volume_m3: float | None = None


@dataclass(frozen=True)
class View:
    """What the camera of a synthetic scene could see: its centre and every surface.

    eye : (3,) camera centre, world frame. surfaces : list of (vertices, faces) closed
    or open meshes (objects, table, floor, walls), world frame.
    """

    eye: np.ndarray
    surfaces: list


def mesh_volume(vertices: np.ndarray, faces: np.ndarray) -> float:
    """Volume of a closed outward-oriented triangle mesh (signed tetrahedra), m^3."""
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def sample_surface(
    vertices: np.ndarray, faces: np.ndarray, n: int, rng: np.random.Generator
) -> np.ndarray:
    """(n, 3) points uniform by area on a triangle mesh."""
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)
    tri = rng.choice(len(f), size=n, p=area / area.sum())
    r1, r2 = rng.random(n), rng.random(n)
    s = np.sqrt(r1)
    return (
        (1 - s)[:, None] * a[tri]
        + (s * (1 - r2))[:, None] * b[tri]
        + (s * r2)[:, None] * c[tri]
    )


def _raycasting_scene(meshes):
    import open3d as o3d

    scene = o3d.t.geometry.RaycastingScene()
    for v, f in meshes:
        tm = o3d.t.geometry.TriangleMesh()
        tm.vertex.positions = o3d.core.Tensor(np.asarray(v, np.float32))
        tm.triangle.indices = o3d.core.Tensor(np.asarray(f, np.int32))
        scene.add_triangles(tm)
    return scene


def _mesh_occupancy(vertices, faces, points: np.ndarray) -> np.ndarray:
    import open3d as o3d

    scene = _raycasting_scene([(vertices, faces)])
    q = o3d.core.Tensor(np.asarray(points, np.float32).reshape(-1, 3))
    return scene.compute_occupancy(q).numpy().astype(bool)


def occupancy(obj: TrueObject, points: np.ndarray) -> np.ndarray:
    """(n,) bool: points inside the object (Open3D ray-casting parity test; the union
    of its parts' solids when it has parts)."""
    pts = np.asarray(points, np.float64).reshape(-1, 3)
    if not obj.parts:
        return _mesh_occupancy(obj.vertices, obj.faces, pts)
    out = np.zeros(len(pts), dtype=bool)
    for v, f in obj.parts:
        out |= _mesh_occupancy(v, f, pts)
    return out


def true_volume(obj: TrueObject) -> float:
    """The object's exact volume: given, or of its mesh (its parts touch, not overlap)."""
    if obj.volume_m3 is not None:
        return float(obj.volume_m3)
    if obj.parts:
        return float(sum(mesh_volume(v, f) for v, f in obj.parts))
    return mesh_volume(obj.vertices, obj.faces)


def sample_in_object(obj: TrueObject, n: int, rng: np.random.Generator) -> np.ndarray:
    """About n points uniform inside the true solid (rejection in its bounding box)."""
    v = np.asarray(obj.vertices, np.float64)
    if obj.parts:
        v = np.vstack([np.asarray(p[0], np.float64) for p in obj.parts])
    lo, hi = v.min(axis=0), v.max(axis=0)
    box = float(np.prod(hi - lo))
    frac = min(max(true_volume(obj) / max(box, 1e-300), 0.02), 1.0)
    x = lo + rng.random((int(1.3 * n / frac) + 64, 3)) * (hi - lo)
    return x[occupancy(obj, x)][:n]


def surface_samples(
    obj: TrueObject, n: int, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """(m, 3) samples uniform by area on the object's outer surface and (m,) the index
    of the part each lies on (0 without parts). Samples of a part's faces that lie
    inside another part (touching faces) are dropped: they are not surface."""
    if not obj.parts:
        return sample_surface(obj.vertices, obj.faces, n, rng), np.zeros(n, np.int64)
    areas = []
    for v, f in obj.parts:
        v, f = np.asarray(v, np.float64), np.asarray(f, np.int64)
        a = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
        areas.append(0.5 * float(np.linalg.norm(a, axis=1).sum()))
    tot = sum(areas)
    pts, lab = [], []
    for i, ((v, f), a) in enumerate(zip(obj.parts, areas, strict=True)):
        s = sample_surface(v, f, max(int(round(n * a / tot)), 1), rng)
        others = np.zeros(len(s), dtype=bool)
        for j, (vj, fj) in enumerate(obj.parts):
            if j != i:
                # a touching face lies on the other part's boundary: probe just inside
                # along the direction to that part's centre
                c = np.asarray(vj, np.float64).mean(axis=0)
                d = c - s
                probe = s + 1e-4 * d / np.maximum(
                    np.linalg.norm(d, axis=1, keepdims=True), 1e-12
                )
                others |= _mesh_occupancy(vj, fj, probe)
        pts.append(s[~others])
        lab.append(np.full(int((~others).sum()), i, np.int64))
    return np.vstack(pts), np.concatenate(lab)


def seen_free(
    view: View, points: np.ndarray, sigma: float, tol_m: float = 0.0
) -> np.ndarray:
    """(n,) bool: world points the noise-free camera sees to be empty (module doc)."""
    import open3d as o3d

    from .noise import axial_sigma_m

    pts = np.asarray(points, np.float64).reshape(-1, 3)
    if len(pts) == 0:
        return np.zeros(0, dtype=bool)
    eye = np.asarray(view.eye, np.float64)
    d = pts - eye
    r = np.linalg.norm(d, axis=1)
    u = d / np.maximum(r, 1e-12)[:, None]
    scene = _raycasting_scene(view.surfaces)
    rays = np.hstack([np.broadcast_to(eye, pts.shape), u]).astype(np.float32)
    t = scene.cast_rays(o3d.core.Tensor(rays))["t_hit"].numpy().astype(np.float64)
    band = tol_m + sigma * axial_sigma_m(r, np.zeros(len(r)))
    # the ray reached beyond x by more than the band (or hit nothing at all): x is
    # empty; a hit before x (or within the band) leaves x hidden or on the surface
    return ~(t <= r + band)


def sample_in_hull(hull: Hull, n: int, rng: np.random.Generator) -> np.ndarray:
    """About n points uniform inside a hull (rejection sampling in its bounding box)."""
    lo, hi = hull.vertices.min(axis=0), hull.vertices.max(axis=0)
    frac = max(hull.volume_m3 / max(float(np.prod(hi - lo)), 1e-300), 0.05)
    x = lo + rng.random((int(n / frac) + 16, 3)) * (hi - lo)
    return x[hull.contains(x, tol_m=0.0)][:n]


def evaluate_hulls(
    hulls: list[Hull],
    objects: list[TrueObject],
    rng: np.random.Generator,
    config: EvalConfig = EvalConfig(),
    view: View | None = None,
    support_plane: np.ndarray | None = None,
) -> dict:
    """Metrics of a hull set against ground-truth objects (see module docstring).

    Returns {"objects": [{name, kind, coverage, coverage_margin, excess_volume,
    excess_volume_se, true_volume_m3, hull_union_volume_m3, parts, hull_ids,
    volume_recall, seen_free_volume (with `view`), cut_error_m (objects with parts)}],
    "phantom_hulls": int, "phantom_ids": [...], "n_hulls": int,
    "support_penetration_m" (with `support_plane`: deepest hull vertex below it)}.
    """
    if not objects:
        raise DataError("evaluation: the scene holds no objects")
    surf_lab = [surface_samples(o, config.n_surface_samples, rng) for o in objects]
    surf = [s for s, _ in surf_lab]
    assigned: list[list[Hull]] = [[] for _ in objects]
    phantom: list[str] = []
    inner_of: dict[int, np.ndarray] = {}  # id(hull) -> its samples (for cut_error_m)
    for h in hulls:
        inner = sample_in_hull(h, config.n_hull_samples, rng)
        inner_of[id(h)] = inner
        share = np.array(
            [occupancy(o, inner).mean() if len(inner) else 0.0 for o in objects]
        )
        if share.max() > 0:
            assigned[int(np.argmax(share))].append(h)
            continue
        near = np.array(
            [
                np.count_nonzero(h.signed_distance_bound(s) <= config.phantom_tol_m)
                for s in surf
            ]
        )
        if near.max() > 0:
            assigned[int(np.argmax(near))].append(h)
        else:
            phantom.append(h.id)
    rows = []
    for o, s, mine in zip(objects, surf, assigned, strict=True):
        true_vol = true_volume(o)
        if true_vol <= 0:
            raise DataError(f"evaluation: object {o.name} mesh has no positive volume")
        cov = float(inside_any(hulls, s, tol_m=INSIDE_TOL_M).mean()) if hulls else 0.0
        cov_m = (
            float(inside_any(hulls, s, tol_m=config.margin_m).mean()) if hulls else 0.0
        )
        vol, se = union_volume_mc(mine, rng, config.n_volume_samples)
        rows.append(
            {
                "name": o.name,
                "coverage": round(cov, 6),
                "coverage_margin": round(cov_m, 6),
                "margin_m": config.margin_m,
                "excess_volume": round(vol / true_vol, 4),
                "excess_volume_se": round(se / true_vol, 4),
                "true_volume_m3": round(true_vol, 9),
                "hull_union_volume_m3": round(vol, 9),
                "parts": len(mine),
                "hull_ids": [h.id for h in mine],
                "kind": o.kind,
            }
        )
    # the newer figures draw their samples after the ones above, so coverage and
    # excess stay the numbers they were for the same seed
    for o, (s, lab), mine, row in zip(objects, surf_lab, assigned, rows, strict=True):
        inner = sample_in_object(o, config.n_recall_samples, rng)
        row["volume_recall"] = (
            round(float(inside_any(hulls, inner, tol_m=INSIDE_TOL_M).mean()), 6)
            if hulls and len(inner)
            else 0.0
        )
        if view is not None:
            row["seen_free_volume"] = round(
                seen_free_volume(mine, view, rng, config) / row["true_volume_m3"], 4
            )
        if o.parts:
            row["cut_error_m"] = cut_error(
                mine, s, lab, [part_of_hull(o, inner_of[id(h)]) for h in mine]
            )
            row["cut_error_deepest_m"] = cut_error(mine, s, lab)
    out = {
        "objects": rows,
        "phantom_hulls": len(phantom),
        "phantom_ids": phantom,
        "n_hulls": len(hulls),
    }
    if support_plane is not None:
        pl = np.asarray(support_plane, np.float64)
        pl = pl / np.linalg.norm(pl[:3])
        depth = [float(-(h.vertices @ pl[:3] + pl[3]).min()) for h in hulls]
        out["support_penetration_m"] = round(max([0.0, *depth]), 6)
    return out


def seen_free_volume(
    hulls: list[Hull], view: View, rng: np.random.Generator, config: EvalConfig
) -> float:
    """Volume (m^3) of the union of `hulls` that the noise-free camera sees empty."""
    if not hulls:
        return 0.0
    allv = np.vstack([h.vertices for h in hulls])
    lo, hi = allv.min(axis=0), allv.max(axis=0)
    box = float(np.prod(hi - lo))
    if box <= 0:
        return 0.0
    x = lo + rng.random((config.n_volume_samples, 3)) * (hi - lo)
    x = x[inside_any(hulls, x, tol_m=0.0)]
    free = seen_free(view, x, config.seen_free_sigma, config.seen_free_tol_m)
    return box * float(np.count_nonzero(free)) / config.n_volume_samples


MAX_PART_MAPPINGS = 4096
"""Most hull-to-part mappings `cut_error` tries (2 parts: up to 12 hulls)."""


def _best_mapping(inside: np.ndarray, part: np.ndarray, n_parts: int, first: np.ndarray):
    """(h,) part of each hull leaving the fewest mislabelled samples (module doc);
    `first` (the volume mapping) wins ties, and is kept beyond MAX_PART_MAPPINGS."""
    import itertools

    h = inside.shape[1]
    if n_parts**h > MAX_PART_MAPPINGS:
        return first
    # samples grouped by (part, set of hulls holding them): a few hundred groups
    key = np.column_stack([part, inside]).astype(np.int64)
    groups, counts = np.unique(key, axis=0, return_counts=True)
    gpart, gin = groups[:, 0], groups[:, 1:].astype(bool)

    def n_wrong(hp):
        mine = hp[None, :] == gpart[:, None]
        own = (gin & mine).any(axis=1)
        other = (gin & ~mine).any(axis=1)
        return int(counts[~own & other].sum())

    best, best_n = first, n_wrong(first)
    for hp in itertools.product(range(n_parts), repeat=h):
        hp = np.asarray(hp, np.int64)
        n = n_wrong(hp)
        if n < best_n:
            best, best_n = hp, n
    return best


def part_of_hull(obj: TrueObject, inner: np.ndarray) -> int:
    """The part of `obj` holding most of the hull samples `inner`; -1 when none holds
    any (a hull assigned by touching the surface only)."""
    share = [_mesh_occupancy(v, f, inner).mean() if len(inner) else 0.0
             for v, f in obj.parts]  # fmt: skip
    return int(np.argmax(share)) if max(share, default=0.0) > 0 else -1


def cut_error(
    hulls: list[Hull],
    samples: np.ndarray,
    part: np.ndarray,
    hull_part: list[int] | None = None,
) -> float | None:
    """95th-percentile distance (m) of mislabelled surface samples from the true part
    boundary (module docstring); None when fewer hulls than true parts.

    hull_part : the part holding most of each hull's volume (`part_of_hull`, -1 =
        none): cut_error_m, a sample is mislabelled when no hull of its part contains
        it and a hull of another part does, hulls mapped to parts as the module
        docstring says. None: cut_error_deepest_m, each sample to the hull it lies
        deepest in and each hull to the part holding most of its samples.
    """
    n_parts = int(part.max()) + 1 if len(part) else 0
    if len(hulls) < n_parts or n_parts < 2:
        return None
    from scipy.spatial import cKDTree

    # deepest-inside hull per sample (largest negative plane distance)
    depth = np.stack([-h.signed_distance_bound(samples) for h in hulls], axis=1)
    if hull_part is None:
        win = np.argmax(depth, axis=1)
        counts = np.zeros((len(hulls), n_parts), np.int64)
        np.add.at(counts, (win, part), 1)
        wrong = np.argmax(counts, axis=1)[win] != part
    else:
        inside = depth >= -INSIDE_TOL_M
        hp = _best_mapping(inside, part, n_parts, np.asarray(hull_part, np.int64))
        own = (inside & (hp[None, :] == part[:, None])).any(axis=1)
        other = (inside & (hp[None, :] != part[:, None])).any(axis=1)
        wrong = ~own & other
    if not wrong.any():
        return 0.0
    dist = np.full(len(samples), np.inf)
    for k in range(n_parts):
        other = samples[part != k]
        sel = wrong & (part == k)
        if sel.any() and len(other):
            dist[sel] = cKDTree(other).query(samples[sel], workers=1)[0]
    return round(float(np.percentile(dist[wrong], 95)), 5)


def evaluate_points(
    hulls: list[Hull], points: np.ndarray, margin_m: float = 0.01
) -> dict:
    """Without ground truth: fraction of (n, 3) observed object points in the hulls.

    "points_inside" uses the plane tolerance `INSIDE_TOL_M`, "points_inside_margin"
    `margin_m`. Hulls are built from denoised positions, so raw points up to about
    3 sigma of sensor noise in front of a surface can fall just outside.
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if len(pts) == 0:
        raise DataError("evaluation: no points to test")
    inside = np.zeros(len(pts), dtype=bool)
    near = np.zeros(len(pts), dtype=bool)
    if hulls:
        inside = inside_any(hulls, pts, tol_m=INSIDE_TOL_M)
        near = inside_any(hulls, pts, tol_m=margin_m)
    return {
        "points": int(len(pts)),
        "points_inside": round(float(inside.mean()), 6),
        "points_inside_margin": round(float(near.mean()), 6),
        "margin_m": float(margin_m),
        "n_hulls": len(hulls),
    }
