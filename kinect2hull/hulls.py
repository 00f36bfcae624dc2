"""Convex hulls as V- and H-representations.

A `Hull` holds its vertices, outward-oriented triangles and deduplicated planes
`[a, b, c, d]` with unit normals and `a x + b y + c z + d <= 0` inside. Frame "world",
metres.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from .constants import PLANE_DEDUP_DECIMALS
from .errors import DataError
from .validate import check_points


@dataclass(frozen=True)
class Hull:
    """One convex piece.

    id : str, stable identifier (e.g. "obj0-p0").
    object : int, index of the object (cluster) the piece belongs to.
    vertices : (k, 3) float64, metres, world frame; hull vertices only.
    faces : (m, 3) int64, triangles indexing `vertices`, counter-clockwise seen from
        outside (outward normals by the right-hand rule).
    planes : (p, 4) float64, unit outward normal and offset; inside is `<= 0`.
    centroid : (3,) float64, volume centroid, metres.
    volume_m3 : float, enclosed volume.
    n_points : int, how many input points the piece was built from.
    meta : dict, free-form provenance (e.g. completion method, margin).
    """

    id: str
    object: int
    vertices: np.ndarray
    faces: np.ndarray
    planes: np.ndarray
    centroid: np.ndarray
    volume_m3: float
    n_points: int
    meta: dict = field(default_factory=dict)

    def contains(self, points: np.ndarray, tol_m: float = 1e-9) -> np.ndarray:
        """(n,) bool: which (n, 3) points lie inside or within `tol_m` of the hull."""
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        return np.all(pts @ self.planes[:, :3].T + self.planes[:, 3] <= tol_m, axis=1)

    def signed_distance_bound(self, points: np.ndarray) -> np.ndarray:
        """(n,) max plane distance: the signed distance inside, a lower bound outside."""
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        return np.max(pts @ self.planes[:, :3].T + self.planes[:, 3], axis=1)

    def transformed(self, a2b: np.ndarray) -> Hull:
        """This hull moved by the rigid (4, 4) transform `a2b` (its frame a -> frame b).

        Vertices and centroid are mapped, plane normals rotated and offsets shifted
        (`d' = d - n'.t`); faces keep their orientation since a proper rotation does
        not mirror. Raises ConfigError when `a2b` is not a proper rigid transform.
        """
        from .validate import check_transform

        t = check_transform(a2b, name=f"hull {self.id} transform")
        rot, trans = t[:3, :3], t[:3, 3]
        normals = self.planes[:, :3] @ rot.T
        planes = np.column_stack([normals, self.planes[:, 3] - normals @ trans])
        return Hull(
            id=self.id,
            object=self.object,
            vertices=self.vertices @ rot.T + trans,
            faces=self.faces,
            planes=planes,
            centroid=rot @ np.asarray(self.centroid, dtype=np.float64) + trans,
            volume_m3=self.volume_m3,
            n_points=self.n_points,
            meta=dict(self.meta),
        )


def dedup_planes(
    equations: np.ndarray, decimals: int = PLANE_DEDUP_DECIMALS
) -> np.ndarray:
    """Drop repeated rows of (m, 4) plane equations (unit normals, metres).

    Coplanar triangles of a hull repeat their plane up to rounding; rows equal after
    rounding to `decimals` are merged, keeping the first. A pair that straddles a
    rounding boundary survives as two nearly equal planes, which is redundant but never
    wrong. Order of first occurrence is kept, so output is deterministic.
    """
    eq = np.asarray(equations, dtype=np.float64).reshape(-1, 4)
    if len(eq) == 0:
        return eq
    _, first = np.unique(np.round(eq, decimals), axis=0, return_index=True)
    return eq[np.sort(first)]


def _orient_faces(
    vertices: np.ndarray, faces: np.ndarray, interior: np.ndarray
) -> np.ndarray:
    """Flip triangles whose right-hand normal points toward `interior`."""
    a, b, c = vertices[faces[:, 0]], vertices[faces[:, 1]], vertices[faces[:, 2]]
    n = np.cross(b - a, c - a)
    flip = np.einsum("ij,ij->i", n, a - interior) < 0
    out = faces.copy()
    out[flip] = out[flip][:, [0, 2, 1]]
    return out


def _volume_and_centroid(
    vertices: np.ndarray, faces: np.ndarray
) -> tuple[float, np.ndarray]:
    """Signed-tetrahedron volume and centroid of a closed outward-oriented mesh."""
    origin = vertices.mean(axis=0)
    a = vertices[faces[:, 0]] - origin
    b = vertices[faces[:, 1]] - origin
    c = vertices[faces[:, 2]] - origin
    vol6 = np.einsum("ij,ij->i", a, np.cross(b, c))
    vol = float(vol6.sum() / 6.0)
    if vol <= 0:
        return 0.0, origin
    cen = origin + (vol6[:, None] * (a + b + c)).sum(axis=0) / (4.0 * vol6.sum())
    return vol, cen


def hull_from_points(
    points: np.ndarray,
    hull_id: str,
    object_index: int,
    n_points: int | None = None,
    meta: dict | None = None,
) -> Hull:
    """Convex hull of (n, 3) points (metres) as a `Hull`.

    Raises DataError when the points are fewer than 4 or (numerically) coplanar, since a
    flat set has no volume to act as an obstacle; callers that need a hull of a flat
    patch must give it thickness first.
    """
    pts = check_points(points, name=f"hull {hull_id} points")
    if len(pts) < 4:
        raise DataError(f"hull {hull_id}: needs at least 4 points, got {len(pts)}")
    try:
        ch = ConvexHull(pts)
    except QhullError as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else "degenerate"
        raise DataError(
            f"hull {hull_id}: points are degenerate (flat or collinear): {first}"
        ) from None
    vidx = ch.vertices  # sorted-ish, deterministic for same input
    remap = -np.ones(len(pts), dtype=np.int64)
    remap[vidx] = np.arange(len(vidx))
    vertices = pts[vidx]
    faces = remap[ch.simplices]
    interior = vertices.mean(axis=0)
    faces = _orient_faces(vertices, faces.astype(np.int64), interior)
    planes = dedup_planes(ch.equations)
    vol, cen = _volume_and_centroid(vertices, faces)
    return Hull(
        id=hull_id,
        object=int(object_index),
        vertices=vertices,
        faces=faces,
        planes=planes,
        centroid=cen,
        volume_m3=vol,
        n_points=int(len(pts) if n_points is None else n_points),
        meta=dict(meta or {}),
    )


#: Kinds of planar obstacle: the support the objects stand on, the floor (when the
#: support is a table), walls (vertical), table tops (horizontal, not the support) and
#: any other large planar structure (cabinet fronts, tilted boards).
PLANE_KINDS = ("support", "floor", "wall", "table", "structure")


@dataclass(frozen=True)
class PlanarObstacle:
    """A large planar surface of the scene (floor, wall, table top) as a bounded plane.

    id : str, stable identifier ("plane0", ...).
    normal : (3,) float64 unit normal, pointing toward the side the camera saw.
    offset : float, metres; the plane is n.x + offset = 0 and, as for hull planes,
        n.x + offset <= 0 is inside (behind the surface, the solid side).
    polygon : (k, 3) float64, convex boundary of the measured surface on the plane,
        counter-clockwise seen from the normal side, world frame, metres.
    n_points : int, how many points the plane was fitted to.
    kind : one of PLANE_KINDS.
    meta : dict, free-form provenance (tilt, area, how it was chosen).
    """

    id: str
    normal: np.ndarray
    offset: float
    polygon: np.ndarray
    n_points: int
    kind: str
    meta: dict = field(default_factory=dict)

    @property
    def equation(self) -> np.ndarray:
        """(4,) [a, b, c, d], inside `<= 0`."""
        return np.append(np.asarray(self.normal, dtype=np.float64), float(self.offset))

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        """(n,) signed distance of (n, 3) points to the infinite plane (> 0 in front)."""
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        return pts @ np.asarray(self.normal, dtype=np.float64) + float(self.offset)

    def transformed(self, a2b: np.ndarray) -> PlanarObstacle:
        """This plane moved by the rigid (4, 4) transform `a2b` (frame a -> frame b)."""
        from .validate import check_transform

        t = check_transform(a2b, name=f"plane {self.id} transform")
        rot, trans = t[:3, :3], t[:3, 3]
        normal = rot @ np.asarray(self.normal, dtype=np.float64)
        poly = np.asarray(self.polygon, dtype=np.float64).reshape(-1, 3)
        return replace(
            self,
            normal=normal,
            offset=float(self.offset) - float(normal @ trans),
            polygon=poly @ rot.T + trans,
            meta=dict(self.meta),
        )

    def within_bounds(self, points: np.ndarray, margin_m: float = 0.0) -> np.ndarray:
        """(n,) bool: the projection of each point onto the plane lies inside the
        polygon grown by `margin_m` (e.g. a controller's activation distance)."""
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        return polygon_edge_distance(self.polygon, self.normal, pts) <= margin_m


def polygon_edge_distance(
    polygon: np.ndarray, normal: np.ndarray, points: np.ndarray
) -> np.ndarray:
    """(n,) max over the edges of a convex planar polygon of the in-plane distance of
    each point's projection beyond the edge (<= 0 inside; > 0 outside, a lower bound of
    the distance to the polygon that is exact next to an edge). Either winding works."""
    poly = np.asarray(polygon, dtype=np.float64).reshape(-1, 3)
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    nrm = np.asarray(normal, dtype=np.float64)
    if len(poly) < 3:
        return np.full(len(pts), np.inf)
    area_vec = np.cross(poly, np.roll(poly, -1, axis=0)).sum(axis=0)  # Newell
    if area_vec @ nrm < 0:
        poly = poly[::-1]
    edges = np.roll(poly, -1, axis=0) - poly
    outward = np.cross(edges, nrm)  # counter-clockwise about nrm: points outward
    ln = np.linalg.norm(outward, axis=1)
    ok = ln > 1e-12
    outward, base = outward[ok] / ln[ok, None], poly[ok]
    return np.max(pts @ outward.T - np.einsum("ij,ij->i", outward, base), axis=1)


@dataclass(frozen=True)
class HullSet:
    """Everything a hulls.json file describes: convex pieces and planar obstacles.

    hulls : tuple of Hull; planes : tuple of PlanarObstacle; frame : "world".
    (Not to be confused with `kinect2hull.collision.HullSet`, the packed arrays of a
    distance query.) Indexing, iteration and `len` act on `hulls`, so code written for
    a list of hulls works unchanged.
    """

    hulls: tuple[Hull, ...] = ()
    planes: tuple[PlanarObstacle, ...] = ()
    frame: str = "world"

    def __post_init__(self) -> None:
        object.__setattr__(self, "hulls", tuple(self.hulls))
        object.__setattr__(self, "planes", tuple(self.planes))

    def __len__(self) -> int:
        return len(self.hulls)

    def __iter__(self):
        return iter(self.hulls)

    def __getitem__(self, index):
        if isinstance(index, slice):
            return HullSet(self.hulls[index], self.planes, self.frame)
        return self.hulls[index]

    def by_id(self, hull_id: str) -> Hull:
        """The hull whose id is `hull_id`; KeyError naming it when absent."""
        for h in self.hulls:
            if h.id == hull_id:
                return h
        raise KeyError(f"no hull with id {hull_id!r}")

    def transformed(self, a2b: np.ndarray, frame: str | None = None) -> HullSet:
        """Every hull and plane moved by the rigid (4, 4) `a2b`; `frame` names frame b."""
        return HullSet(
            tuple(h.transformed(a2b) for h in self.hulls),
            tuple(p.transformed(a2b) for p in self.planes),
            self.frame if frame is None else frame,
        )

    def support(self) -> PlanarObstacle | None:
        """The plane of kind "support", or None."""
        return next((p for p in self.planes if p.kind == "support"), None)
