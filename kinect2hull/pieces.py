"""Shared types of the convex-piece stage, below both methods (wcseg in `segment`,
CoACD in `decompose`): an object's cloud, the result of decomposing a frame's objects,
and the range denoising hulls are built from. `segment` re-exports them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .errors import DataError
from .hulls import Hull
from .validate import check_points


@dataclass(frozen=True)
class ObjectCloud:
    """The points of one object (cluster) after filtering and table removal.

    points_world : (n, 3) float64, metres, world frame.
    pixel_index : (n,) int64, flat row-major pixel index (v * width + u) of each point
        in the depth image, or -1 for every point when the cloud is unorganised.
    object : int, index of the object in the frame.
    """

    points_world: np.ndarray
    pixel_index: np.ndarray
    object: int

    def __post_init__(self) -> None:
        pts = check_points(
            self.points_world, name=f"object {self.object} points", allow_empty=True
        )
        pix = np.asarray(self.pixel_index, dtype=np.int64).reshape(-1)
        if len(pix) != len(pts):
            raise DataError(
                f"object {self.object}: {len(pix)} pixel indices for {len(pts)} points"
            )
        object.__setattr__(self, "points_world", pts)
        object.__setattr__(self, "pixel_index", pix)
        object.__setattr__(self, "object", int(self.object))


@dataclass(frozen=True)
class Decomposition:
    """Result of `decompose_objects_labeled`.

    hulls : list[Hull], all objects, ordered by object then part.
    labels : dict object index -> (n,) int64 part index k of each input point of that
        object (hull id f"obj{object}-p{k}"), -1 for points in no hull.
    skipped : list[str], one line per object or part that produced no hull, and why.
    """

    hulls: list[Hull]
    labels: dict[int, np.ndarray]
    skipped: list[str] = field(default_factory=list)

    def label_image(
        self, objects: list[ObjectCloud], width: int, height: int
    ) -> np.ndarray:
        """(height, width) int64 image: index into `hulls` per pixel, -1 elsewhere."""
        img = -np.ones(width * height, dtype=np.int64)
        where = {h.id: i for i, h in enumerate(self.hulls)}
        for obj in objects:
            lab = self.labels.get(obj.object)
            if lab is None:
                continue
            ids = np.array(
                [where.get(f"obj{obj.object}-p{k}", -1) for k in range(lab.max() + 2)]
            )
            ok = (obj.pixel_index >= 0) & (obj.pixel_index < width * height) & (lab >= 0)
            img[obj.pixel_index[ok]] = ids[lab[ok]]
        return img.reshape(height, width)


def denoise(points: np.ndarray, k: int, eye: np.ndarray | None = None) -> np.ndarray:
    """(n, 3) positions with their range averaged over the k nearest neighbours.

    Hulls of raw points reach out to the largest noise excursion on every face (about
    3 sigma, 7 mm at 1.2 m), which inflates volume for nothing. Kinect noise is axial,
    so each point keeps its own viewing ray (from `eye`) and only its range is replaced
    by the mean range of its neighbours: noise drops by about sqrt(k) while silhouettes
    (the angular extent of the object) stay where they were seen. Without `eye` the
    positions themselves are averaged. k <= 1: unchanged.
    """
    if k <= 1 or len(points) <= k:
        return points
    from scipy.spatial import cKDTree

    _, nb = cKDTree(points).query(points, k=k, workers=1)
    if eye is None:
        return points[nb].mean(axis=1)
    d = points - eye
    r = np.linalg.norm(d, axis=1)
    return eye + d * (r[nb].mean(axis=1) / np.maximum(r, 1e-12))[:, None]
