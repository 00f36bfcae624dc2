"""Stable object and part ids across the frames of a static or slowly changing scene.

Frames are matched in order. Objects match tracks by the overlap (intersection over
union) of their axis-aligned bounds, one-to-one (Hungarian assignment); parts of a
matched object match the track's parts by centroid distance. Unmatched objects and
parts start new ids, so a controller can update hulls by id instead of replacing the
whole set.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

from .hulls import Hull


@dataclass(frozen=True)
class TrackConfig:
    """Matching thresholds."""

    min_iou: float = 0.25
    """Least bounding-box overlap for an object to continue a track."""
    part_max_dist_m: float = 0.05
    """Farthest centroid move for a part to keep its id."""


def _bounds(hulls: list[Hull]) -> np.ndarray:
    v = np.concatenate([h.vertices for h in hulls])
    return np.stack([v.min(axis=0), v.max(axis=0)])


def box_iou(a: np.ndarray, b: np.ndarray) -> float:
    """IoU of two (2, 3) axis-aligned boxes [min; max]."""
    lo, hi = np.maximum(a[0], b[0]), np.minimum(a[1], b[1])
    inter = float(np.prod(np.clip(hi - lo, 0.0, None)))
    va, vb = float(np.prod(a[1] - a[0])), float(np.prod(b[1] - b[0]))
    union = va + vb - inter
    return inter / union if union > 0 else 0.0


def assign_ids(
    frames: list[list[Hull]], cfg: TrackConfig = TrackConfig()
) -> list[dict[str, str]]:
    """For each frame, a map from its hull ids to stable ids "obj{track}-p{part}"."""
    tracks: list[dict] = []  # {"bounds", "parts": {part_id: centroid}, "next_part"}
    out: list[dict[str, str]] = []
    for hulls in frames:
        by_obj: dict[int, list[Hull]] = {}
        for h in hulls:
            by_obj.setdefault(h.object, []).append(h)
        objs = sorted(by_obj)
        mapping: dict[str, str] = {}
        assigned: dict[int, int] = {}
        if objs and tracks:
            iou = np.array(
                [[box_iou(_bounds(by_obj[o]), t["bounds"]) for t in tracks] for o in objs]
            )
            rows, cols = linear_sum_assignment(-iou)
            for r, c in zip(rows, cols, strict=True):
                if iou[r, c] >= cfg.min_iou:
                    assigned[objs[r]] = int(c)
        for o in objs:
            if o not in assigned:
                tracks.append({"bounds": None, "parts": {}, "next_part": 0})
                assigned[o] = len(tracks) - 1
            t = tracks[assigned[o]]
            parts = by_obj[o]
            cen = np.array([h.centroid for h in parts])
            pids = list(t["parts"])
            part_of: dict[int, int] = {}
            if pids:
                prev = np.array([t["parts"][p] for p in pids])
                dist = np.linalg.norm(cen[:, None, :] - prev[None, :, :], axis=2)
                rows, cols = linear_sum_assignment(dist)
                for r, c in zip(rows, cols, strict=True):
                    if dist[r, c] <= cfg.part_max_dist_m:
                        part_of[int(r)] = pids[c]
            for i in range(len(parts)):
                if i not in part_of:
                    part_of[i] = t["next_part"]
                    t["next_part"] += 1
            t["parts"] = {part_of[i]: cen[i] for i in range(len(parts))}
            t["bounds"] = _bounds(parts)
            for i, h in enumerate(parts):
                mapping[h.id] = f"obj{assigned[o]}-p{part_of[i]}"
        out.append(mapping)
    return out
