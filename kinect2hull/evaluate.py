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


@dataclass(frozen=True)
class TrueObject:
    """A ground-truth object: closed outward triangle mesh in the world frame."""

    name: str
    vertices: np.ndarray
    faces: np.ndarray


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


def occupancy(obj: TrueObject, points: np.ndarray) -> np.ndarray:
    """(n,) bool: points inside the closed mesh (Open3D ray-casting parity test)."""
    import open3d as o3d

    scene = o3d.t.geometry.RaycastingScene()
    tm = o3d.t.geometry.TriangleMesh()
    tm.vertex.positions = o3d.core.Tensor(np.asarray(obj.vertices, np.float32))
    tm.triangle.indices = o3d.core.Tensor(np.asarray(obj.faces, np.int32))
    scene.add_triangles(tm)
    q = o3d.core.Tensor(np.asarray(points, np.float32).reshape(-1, 3))
    return scene.compute_occupancy(q).numpy().astype(bool)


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
) -> dict:
    """Metrics of a hull set against ground-truth objects (see module docstring).

    Returns {"objects": [{name, coverage, coverage_margin, excess_volume,
    excess_volume_se, true_volume_m3, hull_union_volume_m3, parts, hull_ids}],
    "phantom_hulls": int, "phantom_ids": [...], "n_hulls": int}.
    """
    if not objects:
        raise DataError("evaluation: the scene holds no objects")
    surf = [
        sample_surface(o.vertices, o.faces, config.n_surface_samples, rng)
        for o in objects
    ]
    assigned: list[list[Hull]] = [[] for _ in objects]
    phantom: list[str] = []
    for h in hulls:
        inner = sample_in_hull(h, config.n_hull_samples, rng)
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
        true_vol = mesh_volume(o.vertices, o.faces)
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
            }
        )
    return {
        "objects": rows,
        "phantom_hulls": len(phantom),
        "phantom_ids": phantom,
        "n_hulls": len(hulls),
    }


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
