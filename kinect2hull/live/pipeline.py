"""The live pipeline: per-frame stages and how they run (inline or as processes).

Stage 1 `prepare` (read | ingest | filter): depth to metres, range clip, flying
pixels, the robot self-filter at the frame's joint state, the tracked support plane,
and the batch filter chain (outliers, clustering, voxels; its own plane and flying
pixel steps off, since they ran here) -> object point sets.
Stage 2 `segment`: incremental hulls (`live.incremental`).
Stage 3 publish: done by the caller's `on_result` (ZeroMQ, recording, statistics).

`run_inline` runs the stages one after the other in this process (segmentations at
once: deterministic). `run_processes` runs stage 3 in the calling process and stages
1 and 2 in a spawned one (`fused_segment`, the default: stage 2 is cheap since full
segmentations go to its background worker, `live.refine`) or in two joined by a
one-frame queue, so that throughput, not one frame's latency, sets the rate. There a
frame that arrives while stage 2 is still busy replaces the one waiting for it, which
is dropped (live data: the newest frame matters) and counted; a frame the reader
hands out more than 50 ms late is dropped and counted too; nothing is dropped
silently.
"""

from __future__ import annotations

import logging
import queue as queue_mod
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from ..config import FilterConfig
from ..errors import DataError
from ..segment import SegmentConfig
from .crop import cropped_cloud, object_filter_config, plane_rays
from .incremental import IncrementalConfig, IncrementalState, update
from .plane import PlaneState, PlaneTrackConfig, track_plane
from .selffilter import SelfFilterConfig
from .static import StaticConfig, StaticRef, above_image, camera_key, unchanged

log = logging.getLogger("kinect2hull")

PLANE_GRID_STRIDE = 4  # plane tracking samples every 4th pixel: ~19k points at VGA


@dataclass(frozen=True)
class LiveConfig:
    """Everything the live stages need (each part is the stage's own config)."""

    filter: FilterConfig = field(default_factory=FilterConfig)
    segment: SegmentConfig = field(default_factory=SegmentConfig)
    selffilter: SelfFilterConfig = field(default_factory=SelfFilterConfig)
    plane: PlaneTrackConfig = field(default_factory=PlaneTrackConfig)
    incremental: IncrementalConfig = field(default_factory=IncrementalConfig)
    seed: int = 0
    """Seed of every random step (RANSAC, segmentation per track)."""
    queue_size: int = 1
    """Frames waiting between stages; more are dropped (and counted)."""
    keep_truth: bool = False
    """Carry synthetic ground truth (hit ids) through the stages (benchmarks)."""
    compiled_front: bool = True
    """Depth to metres, range clip and flying pixels by the compiled kernel (the same
    result as the numpy filters, `live._front_kernel`)."""
    background_segmentation: bool = True
    """Over processes, segment new and changed objects in a worker (provisional hulls
    meanwhile, live.refine) instead of stalling the segment stage."""
    static: StaticConfig = field(default_factory=StaticConfig)
    """Skip the object filter on frames where nothing above the support changed."""
    fused_segment: bool = True
    """Over processes, run the (incremental, cheap) segment stage in the read/filter
    process instead of a process of its own; full segmentations still go to the
    background worker. Saves the hand-over of every frame between processes (measured:
    3 vs 9 drops in 1200 frames at load 5, latency median 16 vs 19 ms)."""
    crop: bool = True
    """Run the object filter on the image window around the object candidates only
    (same result as on the full image, less work)."""


@dataclass(frozen=True)
class Prepared:
    """Output of stage 1 for one frame."""

    seq: int
    stamp_s: float
    wall_s: float
    camera: Any
    depth_m: np.ndarray  # (h, w) float32, robot and flying pixels removed (table kept)
    objects: list[tuple[np.ndarray, np.ndarray]]
    plane: np.ndarray | None
    robot_mask: np.ndarray | None
    q: np.ndarray | None
    timings_ms: dict
    counts: dict
    truth: dict | None = None


@dataclass(frozen=True)
class LiveResult:
    """Output of stage 2 for one frame: the hull set to publish."""

    seq: int
    stamp_s: float
    wall_s: float
    hulls: list
    plane: np.ndarray | None
    q: np.ndarray | None
    timings_ms: dict
    counts: dict
    truth: dict | None = None


@dataclass
class PrepareState:
    plane: PlaneState = field(default_factory=PlaneState)
    ref: StaticRef | None = None
    """The last frame the object filter ran on (`live.static`)."""


def prepare(
    frame, robot, state: PrepareState, cfg: LiveConfig
) -> tuple[Prepared, PrepareState]:
    """Stage 1 on one Frame (see the module doc). `robot`: RobotInView or None."""
    from ..depth_masks import configured_flying_mask, range_mask
    from ..filters import filter_cloud
    from ..ingest import Cloud, depth_to_m, world_rays
    from .selffilter import robot_mask as robot_mask_of

    t0 = time.perf_counter()
    tm: dict[str, float] = {}
    cam = frame.camera
    fcfg = cfg.filter
    if cfg.compiled_front and fcfg.flying_dilate_px == 0:
        from ._front_kernel import front_mask

        if np.shape(frame.depth_raw) != (cam.height, cam.width):
            depth_to_m(frame.depth_raw, cam)  # raises the size error
        z, good = front_mask(frame.depth_raw, cam, fcfg)
    else:
        z = depth_to_m(frame.depth_raw, cam)
        good = range_mask(z, fcfg.min_depth_m, fcfg.max_depth_m)
    if fcfg.flying_pixels and not (cfg.compiled_front and fcfg.flying_dilate_px == 0):
        good &= ~configured_flying_mask(z, good, cam.fx, fcfg)
    t1 = time.perf_counter()
    tm["ingest_ms"] = 1e3 * (t1 - t0)
    robot_mask = None
    if robot is not None:
        if frame.q is None:
            raise DataError(
                f"frame {frame.seq}: the robot self-filter needs the joint state "
                "(give --q, or a joint_states.csv beside the recording)"
            )
        robot_mask = robot_mask_of(z, cam, robot, frame.q, cfg.selffilter)
        good &= ~robot_mask
    t2 = time.perf_counter()
    tm["self_filter_ms"] = 1e3 * (t2 - t1)
    if cfg.compiled_front:
        from ._front_kernel import masked_depth

        zs, zs32 = masked_depth(z, good)
    else:
        zs = np.where(good, z, 0.0)
        zs32 = zs.astype(np.float32)
    rays = world_rays(cam)
    flat = zs.reshape(-1)
    h, w = zs.shape
    s = PLANE_GRID_STRIDE
    gpix = (np.arange(0, h, s)[:, None] * w + np.arange(0, w, s)[None, :]).reshape(-1)
    gpix = gpix[flat[gpix] > 0]
    plane = None
    refit = False
    pstate = state.plane
    if fcfg.support_plane and len(gpix):
        gp = np.take(rays, gpix, axis=0) * flat[gpix, None] + cam.center_world
        rng = np.random.default_rng([cfg.seed, frame.seq])
        plane, pstate, refit = track_plane(
            gp, state.plane, fcfg, cfg.plane, rng, cam.center_world
        )
    # above the plane per pixel without back-projecting every pixel: a point is
    # c + z r (c the optical centre, r the pixel's world ray), so its signed distance
    # is (n.c + d) + z (n.r); only the pixels above are back-projected
    if plane is not None:
        nr = plane_rays(cam, rays, plane)
        off = float(plane[:3] @ cam.center_world + plane[3])
        clear = max(fcfg.plane_threshold_m, fcfg.plane_clearance_m)
        if cfg.compiled_front:
            from ._front_kernel import above_plane_pixels

            pix = above_plane_pixels(flat, nr, off, float(clear))
        else:
            sd = flat * nr
            sd += off
            pix = np.flatnonzero((flat > 0) & (sd > clear))
    else:
        pix = np.flatnonzero(flat > 0)
    pts = np.take(rays, pix, axis=0)
    pts *= flat[pix, None]
    pts += cam.center_world
    t3 = time.perf_counter()
    tm["plane_ms"] = 1e3 * (t3 - t2)
    objects: list[tuple[np.ndarray, np.ndarray]] = []
    ref, reused = None, False
    if cfg.static.enabled and plane is not None:
        above = above_image(pix, (h, w))
        if unchanged(state.ref, zs, above, plane, cam, cfg.static):
            objects, reused = state.ref.objects, True
            ref = replace(state.ref, age=state.ref.age + 1)
    if len(pix) and not reused:
        fc = object_filter_config(fcfg)
        cloud = cropped_cloud(pts, pix, flat, cam, fc) if cfg.crop else None
        if cloud is None:
            zo = np.zeros(h * w)
            zo[pix] = flat[pix]
            cloud = Cloud(pts, pix.astype(np.int64), None, zo.reshape(h, w), cam)
        try:
            res = filter_cloud(cloud, fc, np.random.default_rng([cfg.seed, frame.seq]))
            objects = [(pts[o], pix[o].astype(np.int64)) for o in res.objects]
        except DataError:  # nothing above the table: an empty hull set
            objects = []
    if cfg.static.enabled and plane is not None and not reused:
        ref = StaticRef(zs, above, objects, plane, camera_key(cam))
    tm["filter_ms"] = 1e3 * (time.perf_counter() - t3)
    counts = {
        "robot_pixels": 0 if robot_mask is None else int(np.count_nonzero(robot_mask)),
        "plane_refit": bool(refit),
        "plane_fits": pstate.fits,
        "objects": len(objects),
        "filter_skipped": reused,
    }
    truth = frame.truth if cfg.keep_truth else None
    prep = Prepared(
        frame.seq, frame.stamp_s, frame.wall_s, cam, zs32, objects,
        plane, robot_mask, frame.q, tm, counts, truth,
    )  # fmt: skip
    return prep, PrepareState(pstate, ref)


def segment(
    prep: Prepared, state: IncrementalState, cfg: LiveConfig, refiner=None
) -> tuple[LiveResult, IncrementalState]:
    """Stage 2: incremental hulls for one prepared frame (`refiner`: segment off the
    frame path, see live.refine)."""
    t0 = time.perf_counter()
    fh, state = update(
        state,
        prep.objects,
        prep.camera,
        prep.depth_m,  # float32; segmentation reads it as float64 (same values)
        prep.plane,
        prep.robot_mask,
        cfg.segment,
        cfg.incremental,
        cfg.seed,
        refiner,
    )
    tm = dict(prep.timings_ms)
    tm["segment_ms"] = 1e3 * (time.perf_counter() - t0)
    counts = {**prep.counts, **fh.counts, "hulls": len(fh.hulls)}
    if refiner is not None:
        counts["refine_pending"] = refiner.pending()
    res = LiveResult(
        prep.seq, prep.stamp_s, prep.wall_s, fh.hulls, prep.plane, prep.q, tm, counts,
        prep.truth,
    )  # fmt: skip
    return res, state


# --------------------------------------------------------------------------- running
def warm_up(cfg: LiveConfig, robot=None) -> None:
    """Run both stages once on a small made-up frame (a table and a box seen from
    above; with `robot`, its self-filter at home), so imports, compiled kernels and
    caches (the URDF meshes of the mesh self-filter) are ready before the first real
    frame; otherwise the first frames of a stream arrive late and are dropped."""
    from ..camera import Camera
    from .sources import Frame

    down = np.diag([1.0, -1.0, -1.0, 1.0])  # looking straight down from 1.2 m
    down[2, 3] = 1.2
    cam = Camera(320, 240, 262.5, 262.5, 159.5, 119.5, 1000.0, 4.0, down)
    z = np.full((240, 320), 1.2)
    z[100:140, 140:180] = 1.1  # a 17 cm box, 10 cm high, on the table
    raw = np.round(z * 1000).astype(np.uint16)
    from .selffilter import self_filter_mask

    self_filter_mask(z, cam, np.array([[[0.0, 0.0, 0.1], [0.1, 0.0, 0.1]]]), [0.05])
    q = None if robot is None else robot.model.configuration("home")
    try:
        f = Frame(0, 0.0, time.time(), raw, cam, q=q)
        prep, ps = prepare(f, robot, PrepareState(), cfg)
        _, ss = segment(prep, IncrementalState(), cfg)
        prep, _ = prepare(replace(f, seq=1), robot, ps, cfg)  # the change test too
        segment(prep, ss, cfg)
    except DataError:  # a warm-up that finds nothing still loaded everything
        pass


@dataclass
class RunStats:
    """What happened to the frames: every frame is published or counted as dropped."""

    frames_in: int = 0
    published: int = 0
    dropped_segment_busy: int = 0
    dropped_late: int = 0
    errors: list = field(default_factory=list)

    @property
    def dropped(self) -> int:
        return self.dropped_segment_busy + self.dropped_late


def run_inline(
    source, robot, cfg: LiveConfig, on_result: Callable[[LiveResult], None]
) -> RunStats:
    """All stages in this process, frame after frame (tests, single core)."""
    stats = RunStats()
    ps, ss = PrepareState(), IncrementalState()
    warm_up(cfg, robot)
    for frame in source:
        stats.frames_in += 1
        prep, ps = prepare(frame, robot, ps, cfg)
        res, ss = segment(prep, ss, cfg)
        on_result(res)
        stats.published += 1
    stats.dropped_late = int(getattr(source, "dropped_late", 0))
    return stats


_STOP = "stop"


def _put_latest(q, item) -> int:
    """Put `item` on the bounded queue `q`; when it is full the frame waiting there is
    taken out and dropped (the newest frame wins: the segment stage never works more
    than one frame behind). Returns the number of frames dropped (0, 1, or 2 when the
    queue stays full)."""
    try:
        q.put_nowait(item)
        return 0
    except queue_mod.Full:
        pass
    dropped = 0
    try:
        q.get_nowait()  # the stale frame
        dropped += 1
    except queue_mod.Empty:  # taken by the segment stage meanwhile (or in transit)
        pass
    try:
        q.put_nowait(item)
    except queue_mod.Full:  # still full: this one is dropped too
        dropped += 1
    return dropped


def _stage1(make_source, make_robot, cfg, q_out, ready, stop, report) -> None:
    import os

    os.environ.setdefault("OMP_NUM_THREADS", "1")
    n_in = dropped = 0
    err = None
    refiner = None
    try:
        source = make_source()
        robot = make_robot() if make_robot is not None else None
        warm_up(cfg, robot)
        if cfg.fused_segment:  # stage 2 runs here, its segmentations in a worker
            if cfg.background_segmentation:
                from .refine import Refiner

                refiner = Refiner()
            ss = IncrementalState()
        else:
            ready.wait(120.0)  # the segment stage has started (imports done)
        ps = PrepareState()
        for frame in source:
            if stop.is_set():
                break
            n_in += 1
            prep, ps = prepare(frame, robot, ps, cfg)
            if cfg.fused_segment:
                res, ss = segment(prep, ss, cfg, refiner)
                q_out.put(res)
            else:
                dropped += _put_latest(q_out, prep)
        late = int(getattr(source, "dropped_late", 0))
    except Exception as exc:  # reported to the parent as one line
        err, late = f"stage 1: {type(exc).__name__}: {exc}", 0
    finally:
        err = _close_refiner(refiner, err)
    report.put({"frames_in": n_in, "dropped_segment_busy": dropped, "dropped_late": late,
                "error": err})  # fmt: skip
    q_out.put(_STOP)


def _close_refiner(refiner, err: str | None) -> str | None:
    """Stop a stage's background segmentation worker; its failures join `err`."""
    if refiner is None:
        return err
    refiner.close()
    if not refiner.failed:
        return err
    failed = "background segmentation: " + "; ".join(refiner.failed[:3])
    return (err + "; " if err else "") + failed


def _stage2(cfg, q_in, q_out, ready, report) -> None:
    import os

    os.environ.setdefault("OMP_NUM_THREADS", "1")
    err = None
    refiner = None
    try:
        warm_up(cfg)
        if cfg.background_segmentation:
            from .refine import Refiner

            refiner = Refiner()
        ready.set()
        ss = IncrementalState()
        while True:
            item = q_in.get()
            if isinstance(item, str) and item == _STOP:
                break
            res, ss = segment(item, ss, cfg, refiner)
            q_out.put(res)
    except Exception as exc:
        err = f"stage 2: {type(exc).__name__}: {exc}"
        ready.set()
    finally:
        err = _close_refiner(refiner, err)
    report.put({"error": err})
    q_out.put(_STOP)


def run_processes(
    make_source: Callable,
    make_robot: Callable | None,
    cfg: LiveConfig,
    on_result: Callable[[LiveResult], None],
    timeout_s: float = 3600.0,
) -> RunStats:
    """Stage 1 and stage 2 in two spawned processes, stage 3 (`on_result`) here.

    make_source, make_robot : picklable callables (module-level functions or
    functools.partial of them) building the source and the RobotInView in the child.
    """
    import multiprocessing as mp

    ctx = mp.get_context("spawn")
    q1 = ctx.Queue(maxsize=max(int(cfg.queue_size), 1))
    q2 = ctx.Queue(maxsize=64)
    report = ctx.Queue()
    ready, stop = ctx.Event(), ctx.Event()
    fused = cfg.fused_segment
    p1 = ctx.Process(  # not a daemon when it runs the background segmentation worker
        target=_stage1,
        args=(make_source, make_robot, cfg, q2 if fused else q1, ready, stop, report),
        name="k2h-read-filter" + ("-segment" if fused else ""),
        daemon=not (fused and cfg.background_segmentation),
    )  # fmt: skip
    p2 = ctx.Process(  # not a daemon: it runs the background segmentation worker
        target=_stage2, args=(cfg, q1, q2, ready, report), name="k2h-segment",
        daemon=not cfg.background_segmentation,
    )  # fmt: skip
    stats = RunStats()
    last = p1 if fused else p2
    procs = (p1,) if fused else (p1, p2)
    if not fused:
        p2.start()
    p1.start()
    deadline = time.monotonic() + timeout_s
    try:
        while time.monotonic() < deadline:
            try:
                item = q2.get(timeout=1.0)
            except queue_mod.Empty:
                if not last.is_alive() and q2.empty():
                    break
                continue
            if isinstance(item, str) and item == _STOP:
                break
            on_result(item)
            stats.published += 1
        else:
            stats.errors.append(
                f"live pipeline: stopped after the {timeout_s:.0f} s limit"
            )
    finally:
        stop.set()
        for p in procs:
            p.join(timeout=10.0)
            if p.is_alive():
                p.terminate()
                p.join(timeout=5.0)
    while True:
        try:
            r = report.get(timeout=0.5)
        except queue_mod.Empty:
            break
        if r.get("error"):
            stats.errors.append(r["error"])
        stats.frames_in += r.get("frames_in", 0)
        stats.dropped_segment_busy += r.get("dropped_segment_busy", 0)
        stats.dropped_late += r.get("dropped_late", 0)
    return stats
