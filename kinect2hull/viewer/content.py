"""What `kinect2hull view OUT` shows, read from a result folder (no viser here).

OUT is recognised by what it holds:
- a scan (`hulls.json`, optionally `objects.ply` and `manifest.json`): the hulls, the
  filtered cloud (coloured by the object of its nearest hull), the support plane
  (hulls.json "planes", else the manifest's filter plane), the camera frustum (the
  manifest's camera.json when it still exists);
- a batch (`summary.json` + `frames/<id>/hulls.json`): one hull set per frame (batch
  outputs keep no cloud);
- a replay (`metrics.json` + `<controller>/trajectory.csv`): the hull set it ran on
  (`metrics.json` "hulls") and each controller's joint trajectory.
A bare hulls.json file works too. Everything missing is said in `notes`.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import DataError
from ..exchange.hulls_json import read_hulls
from ..hulls import Hull

#: points drawn at most (the browser stays responsive with 200 hulls and this many
#: points; larger clouds are subsampled deterministically and the page says so)
MAX_POINTS = 100_000


@dataclass
class Frame:
    """One hull set to show. planes: (polygon (k, 3), kind) per planar obstacle."""

    label: str
    hulls: list[Hull]
    planes: list[tuple[np.ndarray, str]] = field(default_factory=list)
    points: np.ndarray | None = None
    point_objects: np.ndarray | None = None
    camera: object | None = None  # kinect2hull.camera.Camera


@dataclass
class Trajectory:
    """A replay run: controller name, times (T,), joint values (T, n), clearance (T,)."""

    controller: str
    t_s: np.ndarray
    q: np.ndarray
    min_distance_m: np.ndarray


@dataclass
class Content:
    kind: str  # "scan" | "batch" | "replay" | "hulls"
    source: Path
    frames: list[Frame]
    trajectories: list[Trajectory] = field(default_factory=list)
    robot: str | None = None
    notes: list[str] = field(default_factory=list)


def _planes_of(doc: dict, hulls: list[Hull], manifest: dict | None) -> list:
    """Planar obstacles as polygons: hulls.json "planes" (schema /2), else the support
    plane of the manifest's filter stage as a patch under the hulls."""
    out = []
    for p in doc.get("planes", []) or []:
        if isinstance(p, dict) and p.get("polygon"):
            out.append(
                (
                    np.asarray(p["polygon"], dtype=np.float64).reshape(-1, 3),
                    str(p.get("kind", "plane")),
                )
            )
    if out or manifest is None or not hulls:
        return out
    eq = None
    for st in manifest.get("stages", []):
        if isinstance(st, dict) and st.get("support_plane") is not None:
            eq = np.asarray(st["support_plane"], dtype=np.float64)
    if eq is None or eq.shape != (4,):
        return out
    n, d = eq[:3] / np.linalg.norm(eq[:3]), eq[3] / np.linalg.norm(eq[:3])
    pts = np.concatenate([h.vertices for h in hulls])
    a = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
    a /= np.linalg.norm(a)
    b = np.cross(n, a)
    u, v = pts @ a, pts @ b
    lo_u, hi_u, lo_v, hi_v = (
        u.min() - 0.15,
        u.max() + 0.15,
        v.min() - 0.15,
        v.max() + 0.15,
    )
    corners = [(lo_u, lo_v), (hi_u, lo_v), (hi_u, hi_v), (lo_u, hi_v)]
    poly = np.array([cu * a + cv * b - d * n for cu, cv in corners])
    out.append((poly, "support"))
    return out


def _label_points(points: np.ndarray, hulls: list[Hull], k: int = 4) -> np.ndarray:
    """(n,) object index of each point's nearest hull by its plane bound (exact inside a
    hull, close outside), among the `k` hulls with the nearest centroids (a KD-tree
    keeps this ~k plane tests per point instead of one per hull)."""
    from scipy.spatial import cKDTree

    if not hulls:
        return np.full(len(points), -1, dtype=np.int64)
    k = min(k, len(hulls))
    _, cand = cKDTree(np.array([h.centroid for h in hulls])).query(points, k=k)
    cand = np.asarray(cand).reshape(len(points), k)
    best = np.full(len(points), np.inf)
    obj = np.full(len(points), -1, dtype=np.int64)
    for j, h in enumerate(hulls):
        rows = np.flatnonzero((cand == j).any(axis=1))
        if not len(rows):
            continue
        d = h.signed_distance_bound(points[rows])
        take = d < best[rows]
        best[rows[take]] = d[take]
        obj[rows[take]] = h.object
    return obj


def _read_json(path: Path) -> dict | None:
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return doc if isinstance(doc, dict) else None


def _scan_frame(hulls_path: Path, label: str, max_points: int, notes: list) -> Frame:
    hulls, doc = read_hulls(hulls_path)
    raw = _read_json(hulls_path) or {}
    folder = hulls_path.parent
    manifest = _read_json(folder / "manifest.json")
    frame = Frame(label, hulls, _planes_of(raw, hulls, manifest))
    ply = folder / "objects.ply"
    if ply.is_file():
        from ..exchange.clouds import read_cloud

        pts = read_cloud(ply).points
        if len(pts) > max_points:
            idx = np.linspace(0, len(pts) - 1, max_points).astype(np.int64)
            notes.append(
                f"cloud: {len(pts)} points, {max_points} drawn (every "
                f"{len(pts) / max_points:.1f}th)"
            )
            pts = pts[idx]
        frame.points = pts
        frame.point_objects = _label_points(pts, hulls)
    cam_path = None
    for inp in (manifest or {}).get("inputs", []):
        if isinstance(inp, dict) and inp.get("role") == "camera":
            cam_path = Path(inp.get("path", ""))
    if cam_path is not None and cam_path.is_file():
        from ..exchange.camera_json import read_camera

        frame.camera = read_camera(cam_path)
    elif cam_path is not None:
        notes.append(f"camera frustum: {cam_path} no longer exists")
    return frame


def load_content(out: str | Path, max_points: int = MAX_POINTS) -> Content:
    """The Content of a result folder (or hulls.json); DataError if it holds none."""
    out = Path(out)
    notes: list[str] = []
    if out.is_file():
        return Content(
            "hulls", out, [_scan_frame(out, out.stem, max_points, notes)], notes=notes
        )
    if not out.is_dir():
        raise DataError(f"{out}: no such result folder")
    if (out / "summary.json").is_file() and (out / "frames").is_dir():
        frames = []
        for d in sorted(p for p in (out / "frames").iterdir() if p.is_dir()):
            if (d / "hulls.json").is_file():
                hulls, _ = read_hulls(d / "hulls.json")
                raw = _read_json(d / "hulls.json") or {}
                frames.append(Frame(d.name, hulls, _planes_of(raw, hulls, None)))
        if not frames:
            raise DataError(f"{out}: batch output without any finished frame")
        notes.append("batch outputs keep no point cloud: hulls only")
        return Content("batch", out, frames, notes=notes)
    if (out / "metrics.json").is_file():
        metrics = _read_json(out / "metrics.json") or {}
        hp = Path(str(metrics.get("hulls", "")))
        if not hp.is_file():
            raise DataError(f"{out}: replay of {hp}, which no longer exists")
        frame = _scan_frame(hp, hp.parent.name or hp.stem, max_points, notes)
        from ..exchange.trajectory_csv import read_trajectory_csv

        trajs = []
        for csv in sorted(out.glob("*/trajectory.csv")):
            cols, data = read_trajectory_csv(csv)
            qc = [
                i for i, c in enumerate(cols) if c.startswith("q") and c.endswith("_rad")
            ]
            trajs.append(
                Trajectory(
                    csv.parent.name,
                    data[:, cols.index("t_s")],
                    data[:, qc],
                    data[:, cols.index("min_distance_m")],
                )
            )
        if not trajs:
            raise DataError(f"{out}: replay output without a trajectory.csv")
        return Content(
            "replay", out, [frame], trajs, str(metrics.get("robot", "jaco")), notes
        )
    if (out / "hulls.json").is_file():
        return Content(
            "scan",
            out,
            [_scan_frame(out / "hulls.json", out.name, max_points, notes)],
            notes=notes,
        )
    raise DataError(
        f"{out}: not a result folder (expected hulls.json, a batch summary.json with "
        "frames/, or a replay metrics.json)"
    )
