"""Incremental hulls: objects whose points did not change keep their hulls.

Objects are matched to tracks as `tracking.assign_ids` matches them (bounding-box
IoU, one-to-one by Hungarian assignment), so a tracked object keeps its id
(hull ids `obj{track}-p{k}`). A matched object is *unchanged* when, against the
points its hulls were built from (its key frame, not the previous frame, so slow
motion accumulates until it counts), its centroid moved at most `max_shift_m`, its
bounds at most `max_bounds_m`, and its occupied 1 cm voxels overlap (Jaccard) at
least `min_jaccard`; then its hulls are reused. A changed object is first tracked
(`live.rigid`): when a small rigid motion of its key-frame points explains its current
points within the noise band, its key-frame hulls moved by that motion are published
and the comparison above restarts from this frame (counted as `tracked`). Otherwise,
or after `rigid.max_tracked_frames` tracked frames, it is re-segmented on its
own, with its own seeded generator (seed, track id), so the hulls of an object do not
depend on which other objects were re-segmented in the same frame: on static frames
the incremental result equals a full recomputation exactly.

An object hidden by the robot (a share of its key-frame pixels now covered by the
self-filter mask) keeps its hulls instead of shrinking to its visible part; a track
that is not seen stays published for `keep_unseen_frames` frames when hidden by the
robot, otherwise it is dropped.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from scipy.optimize import linear_sum_assignment

from ..hulls import Hull
from ..segment import ObjectCloud, SegmentConfig, decompose_objects_labeled
from ..tracking import TrackConfig, box_iou
from .refine import provisional_hulls
from .rigid import KeyCloud, RigidConfig, key_cloud, register


@dataclass(frozen=True)
class IncrementalConfig:
    """When an object counts as unchanged. Lengths in metres."""

    voxel_m: float = 0.01
    """Voxel edge of the occupancy comparison (2x the filter's voxel)."""
    min_jaccard: float = 0.6
    """Least voxel overlap with the key frame (Kinect noise alone keeps ~0.8)."""
    max_shift_m: float = 0.004
    """Largest centroid move from the key frame (noise moves it < 1 mm)."""
    max_bounds_m: float = 0.012
    """Largest move of any bounding-box face from the key frame."""
    occluded_fraction: float = 0.05
    """Share of key-frame pixels under the robot mask that makes an object occluded."""
    keep_unseen_frames: int = 90
    """Frames a robot-occluded, unseen track stays published (3 s at 30 Hz)."""
    track: TrackConfig = field(default_factory=TrackConfig)
    """Object matching (IoU threshold)."""
    rigid: RigidConfig = field(default_factory=RigidConfig)
    """Rigid tracking of changed objects (`live.rigid`)."""
    full: bool = False
    """Re-segment every object on every frame (the reference for tests)."""


@dataclass
class Track:
    """One tracked object: the points summary its published hulls stand for (the key
    frame, or the last frame it was tracked in), its hulls, and for rigid tracking the
    key frame's points and hulls and the motion key -> published."""

    id: int
    bounds: np.ndarray
    centroid: np.ndarray
    voxels: np.ndarray
    pixels: np.ndarray
    hulls: list[Hull]
    unseen: int = 0
    segmented: int = 1
    key: KeyCloud | None = None
    key_hulls: list[Hull] = field(default_factory=list)
    pose: np.ndarray = field(default_factory=lambda: np.eye(4))
    tracked: int = 0
    """Frames tracked since the key frame."""
    gen: int = 0
    """Key frames so far (a refined result of an older one is ignored)."""
    refining: bool = False
    """A full segmentation of the key frame is on its way (live.refine)."""
    rest: int = 0
    """Frames unchanged since it was last tracked."""


@dataclass
class IncrementalState:
    tracks: list[Track] = field(default_factory=list)
    next_id: int = 0
    frames: int = 0


@dataclass(frozen=True)
class FrameHulls:
    """hulls : the published set (all tracks, by id). counts : per-frame statistics."""

    hulls: list[Hull]
    counts: dict


def _voxels(points: np.ndarray, voxel_m: float) -> np.ndarray:
    k = np.floor(points / voxel_m).astype(np.int64)
    code = (k[:, 0] * 73856093) ^ (k[:, 1] * 19349663) ^ (k[:, 2] * 83492791)
    return np.unique(code)


def _jaccard(a: np.ndarray, b: np.ndarray) -> float:
    inter = len(np.intersect1d(a, b, assume_unique=True))
    union = len(a) + len(b) - inter
    return inter / union if union else 1.0


def _segment_one(
    obj: ObjectCloud, camera, depth_m, plane, scfg: SegmentConfig, seed: int
) -> tuple[list[Hull], list[str]]:
    rng = np.random.default_rng([seed, obj.object])
    depth = None if depth_m is None else np.asarray(depth_m, dtype=np.float64)
    dec = decompose_objects_labeled([obj], camera, depth, plane, scfg, rng)
    return dec.hulls, dec.skipped


def _hidden(t: Track, flat_mask, icfg: IncrementalConfig) -> bool:
    return bool(
        flat_mask is not None
        and len(t.pixels)
        and np.mean(flat_mask[t.pixels]) >= icfg.occluded_fraction
    )


def _apply_refined(tracks: list[Track], refiner, counts: dict) -> None:
    """Full segmentations that came back replace the track's key hulls (moved by the
    motion tracked since the job's key frame)."""
    by_id = {t.id: t for t in tracks}
    for tid, gen, hulls, skipped in refiner.poll():
        t = by_id.get(tid)
        if t is None or t.gen != gen:
            continue  # the track is gone or was re-segmented again since
        t.key_hulls = hulls
        t.hulls = [h.transformed(t.pose) for h in hulls]
        t.refining = False
        counts["refined"] += 1
        counts["skipped"] += skipped


def update(
    state: IncrementalState,
    objects: list[tuple[np.ndarray, np.ndarray]],
    camera,
    depth_m: np.ndarray | None,
    plane: np.ndarray | None,
    robot_mask: np.ndarray | None,
    scfg: SegmentConfig,
    icfg: IncrementalConfig,
    seed: int,
    refiner=None,
) -> tuple[FrameHulls, IncrementalState]:
    """One frame: match `objects` ((points_world (n, 3), pixel_index (n,)) each) to the
    tracks, reuse, track or re-segment, return the hull set and the new state.

    refiner : a `live.refine.Refiner` to segment off the frame path (provisional hulls
    meanwhile), or None to segment here and now (deterministic)."""
    tracks = state.tracks
    counts = {"objects": len(objects), "reused": 0, "tracked": 0, "segmented": 0,
              "provisional": 0, "refined": 0, "refreshed": 0, "track_failed": 0,
              "occluded_kept": 0, "new": 0, "dropped_tracks": 0,
              "skipped": []}  # fmt: skip
    if refiner is not None:
        _apply_refined(tracks, refiner, counts)
    summ = []
    for pts, _ in objects:
        summ.append(
            (np.stack([pts.min(axis=0), pts.max(axis=0)]), pts.mean(axis=0),
             _voxels(pts, icfg.voxel_m))
        )  # fmt: skip
    match: dict[int, int] = {}
    if objects and tracks:
        iou = np.array([[box_iou(s[0], t.bounds) for t in tracks] for s in summ])
        rows, cols = linear_sum_assignment(-iou)
        for r, c in zip(rows, cols, strict=True):
            if iou[r, c] >= icfg.track.min_iou:
                match[int(r)] = int(c)
    flat_mask = None if robot_mask is None else robot_mask.reshape(-1)
    new_tracks: list[Track] = []
    rcfg = icfg.rigid
    center = np.asarray(camera.center_world, dtype=np.float64)
    next_id = state.next_id
    seen = set()

    def segment_now(tid, pts, pix, prev: Track | None, keep_hulls=None) -> Track:
        """A new key frame for the track from this frame's points: segmented here, or
        submitted to the refiner with `keep_hulls` (or a provisional hull) published
        meanwhile."""
        obj = ObjectCloud(pts, pix, tid)
        key = key_cloud(pts, center, camera.fx, rcfg) if rcfg.enabled else None
        gen = prev.gen + 1 if prev is not None else 0
        nseg = prev.segmented + 1 if prev is not None else 1
        if refiner is None:
            hulls, skipped = _segment_one(obj, camera, depth_m, plane, scfg, seed)
            counts["segmented"] += 1
            counts["skipped"] += skipped
            refining = False
        else:
            hulls = keep_hulls
            if hulls is None:
                hulls = provisional_hulls(pts, tid, center, plane)
                counts["provisional"] += 1
            refiner.submit(tid, gen, obj, camera, depth_m, plane, scfg, seed)
            refining = True
        return Track(tid, *summ_of[tid], pix, hulls, 0, nseg, key, hulls,
                     gen=gen, refining=refining)  # fmt: skip

    summ_of: dict[int, tuple] = {}
    for i, (pts, pix) in enumerate(objects):
        bounds, cen, vox = summ[i]
        t = tracks[match[i]] if i in match else None
        if t is None:
            tid = next_id
            next_id += 1
            counts["new"] += 1
            summ_of[tid] = (bounds, cen, vox)
            new_tracks.append(segment_now(tid, pts, pix, None))
            continue
        seen.add(match[i])
        summ_of[t.id] = (bounds, cen, vox)
        occluded = _hidden(t, flat_mask, icfg)
        same = (
            not icfg.full
            and float(np.linalg.norm(cen - t.centroid)) <= icfg.max_shift_m
            and float(np.max(np.abs(bounds - t.bounds))) <= icfg.max_bounds_m
            and _jaccard(vox, t.voxels) >= icfg.min_jaccard
        )
        if same and t.tracked and not t.refining and not occluded:
            t.rest += 1
            if t.rest >= rcfg.refresh_rest_frames:  # come to rest after a push
                counts["refreshed"] += 1
                new_tracks.append(segment_now(t.id, pts, pix, t, t.hulls))
                continue
        if same or (occluded and not icfg.full):
            counts["reused" if same else "occluded_kept"] += 1
            t.unseen = 0
            new_tracks.append(t)
            continue
        if rcfg.enabled and not icfg.full and t.key is not None:
            reg = register(t.key, pts, t.pose, rcfg)
            if reg.ok:
                counts["tracked"] += 1
                moved = [h.transformed(reg.transform) for h in t.key_hulls]
                tt = replace(t, bounds=bounds, centroid=cen, voxels=vox, pixels=pix,
                             hulls=moved, unseen=0, pose=reg.transform,
                             tracked=t.tracked + 1, rest=0)  # fmt: skip
                if tt.tracked >= rcfg.max_tracked_frames and not tt.refining:
                    counts["refreshed"] += 1
                    tt = segment_now(t.id, pts, pix, tt, moved)
                new_tracks.append(tt)
                continue
            counts["track_failed"] += 1
        new_tracks.append(segment_now(t.id, pts, pix, t))
    for j, t in enumerate(tracks):
        if j in seen:
            continue
        if _hidden(t, flat_mask, icfg) and t.unseen < icfg.keep_unseen_frames and (
            not icfg.full
        ):
            t.unseen += 1
            counts["occluded_kept"] += 1
            new_tracks.append(t)
        else:
            counts["dropped_tracks"] += 1
    new_tracks.sort(key=lambda t: t.id)
    hulls = [h for t in new_tracks for h in t.hulls]
    return FrameHulls(hulls, counts), IncrementalState(
        new_tracks, next_id, state.frames + 1
    )
