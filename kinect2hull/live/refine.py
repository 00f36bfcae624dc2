"""Segmentation off the frame path: provisional hulls now, the full ones when ready.

Re-segmenting one object takes 50-100 ms, three camera frames. With a `Refiner` the
segment stage does not wait for it: a new object, or one whose change rigid tracking
cannot explain, is published at once with a *provisional* hull (below), and its full
segmentation runs in a worker process; when it comes back (a few frames later) it
replaces the provisional hull. The job is computed from the points the track's key
cloud holds, so the result is moved by the motion tracked since (`Track.pose`) and is
valid on arrival. An object tracked for a long time or come to rest after a push is
refreshed the same way while its tracked hulls stay published.

The provisional hull is the convex hull of the object's points and of the points
where their viewing rays meet the support plane (at most `PROVISIONAL_MAX_DEPTH_M`
behind each point; without a plane, that far): it holds everything the camera cannot
see behind the object's visible surface down to the table, so it contains the object
(conservative: larger, never smaller).

Without a refiner (`run_inline`, tests) segmentation runs at once, so results are
deterministic; with it, which frame a full segmentation lands in depends on timing
(as which frames are dropped does).
"""

from __future__ import annotations

import logging
import multiprocessing as mp
from concurrent.futures import Future, ProcessPoolExecutor

import numpy as np

from ..errors import DataError
from ..hulls import Hull, hull_from_points

log = logging.getLogger("kinect2hull")

PROVISIONAL_MAX_DEPTH_M = 0.3  # a provisional hull reaches at most this far behind
_MIN_RAY_PLANE_COS = 1e-6


def provisional_hulls(
    points: np.ndarray, track_id: int, viewpoint: np.ndarray, plane: np.ndarray | None
) -> list[Hull]:
    """One conservative hull of an object's (n, 3) world points (see module doc)."""
    p = np.asarray(points, dtype=np.float64)
    ray = p - viewpoint
    ray /= np.maximum(np.linalg.norm(ray, axis=1, keepdims=True), 1e-12)
    depth = np.full(len(p), PROVISIONAL_MAX_DEPTH_M)
    if plane is not None:
        n, d = np.asarray(plane[:3], dtype=np.float64), float(plane[3])
        cos = ray @ n
        down = cos < -_MIN_RAY_PLANE_COS  # rays going toward the table
        s = np.where(down, -(p @ n + d) / np.where(down, cos, -1.0), np.inf)
        depth = np.clip(s, 0.0, PROVISIONAL_MAX_DEPTH_M)
    far = p + ray * depth[:, None]
    try:
        h = hull_from_points(np.vstack([p, far]), f"obj{track_id}-p0", track_id,
                             n_points=len(p),
                             meta={"completion": "provisional"})  # fmt: skip
    except DataError:
        return []
    return [h]


def _exit_with_parent(parent: int) -> None:
    import os
    import time

    while os.getppid() == parent:
        time.sleep(1.0)
    os._exit(0)  # the segment stage is gone (killed): do not linger as an orphan


def _worker_init() -> None:
    import os
    import threading

    os.environ.setdefault("OMP_NUM_THREADS", "1")
    threading.Thread(target=_exit_with_parent, args=(os.getppid(),), daemon=True).start()
    from .pipeline import LiveConfig, warm_up

    try:
        warm_up(LiveConfig())
    except Exception:  # noqa: BLE001 (a failed warm-up only costs time later)
        log.debug("refiner warm-up failed", exc_info=True)


def _segment_job(obj, camera, depth32, plane, scfg, seed):
    from .incremental import _segment_one

    return _segment_one(obj, camera, depth32, plane, scfg, seed)


class Refiner:
    """Full segmentations in one spawned worker process (see the module doc)."""

    def __init__(self) -> None:
        self._pool = ProcessPoolExecutor(
            max_workers=1, mp_context=mp.get_context("spawn"), initializer=_worker_init
        )
        self._jobs: dict[int, tuple[int, Future]] = {}
        self.submitted = 0
        self.failed: list[str] = []
        self._pool.submit(int, 0).result(timeout=300.0)  # started and warmed up

    def submit(self, track_id: int, gen: int, obj, camera, depth_m, plane, scfg,
               seed: int) -> None:  # fmt: skip
        """Segment `obj` for generation `gen` of the track (an older job of the same
        track is superseded: cancelled when not started, ignored when it lands)."""
        old = self._jobs.pop(track_id, None)
        if old is not None:
            old[1].cancel()
        depth32 = None if depth_m is None else np.asarray(depth_m, dtype=np.float32)
        fut = self._pool.submit(_segment_job, obj, camera, depth32, plane, scfg, seed)
        self._jobs[track_id] = (gen, fut)
        self.submitted += 1

    def pending(self) -> int:
        return len(self._jobs)

    def poll(self) -> list[tuple[int, int, list[Hull], list[str]]]:
        """Finished jobs: (track id, generation, hulls, skipped notes)."""
        out = []
        for tid in [t for t, (_, f) in self._jobs.items() if f.done()]:
            gen, fut = self._jobs.pop(tid)
            if fut.cancelled():
                continue
            exc = fut.exception()
            if exc is not None:
                self.failed.append(f"track {tid}: {type(exc).__name__}: {exc}")
                continue
            hulls, skipped = fut.result()
            out.append((tid, gen, hulls, skipped))
        return out

    def close(self) -> None:
        for _, f in self._jobs.values():
            f.cancel()
        self._pool.shutdown(wait=True, cancel_futures=True)
