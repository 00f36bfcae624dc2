"""What the filter chain returns (`FilterResult`) and the small pieces both of its
paths (organised and unorganised clouds) finish with: counting the points the planes
claimed, building the result from the plane scene, the no-object error.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .config import FilterConfig
from .errors import DataError, NoObjectsError
from .planes import PlaneScene, to_obstacles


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


def _no_objects(cfg: FilterConfig) -> DataError:
    return NoObjectsError(
        f"no object left after filtering (no cluster of >= {cfg.cluster_min_points} "
        "points above the support plane)"
    )
