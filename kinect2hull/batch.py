"""Batch processing of recorded depth sequences: one task per frame, on a local process
pool (spawn, OMP_NUM_THREADS=1 per worker) or on a Dask cluster.

Per frame, `OUT/frames/<id>/` is one output set (`exchange.atomic.output_set`, swapped
in by rename): `frame_hulls.json` (frame-local ids), `hulls.json` (the same hulls; ids
frame-local until the batch ends, `"ids": "frame-local"`) and `manifest.json` holding
the task hash (inputs' sha256 + resolved config + package version) and the frame's
figures. So after a kill at any instant a frame folder is absent, the complete old
result or the complete new one, and its hulls.json always matches its manifest. A frame
whose manifest holds the same hash is finished and skipped (its figures are kept in
the summary). After all tasks, ids are made stable across frames
(`tracking.assign_ids`) and each frame's `hulls.json` is rewritten (atomically) with
them, `"ids": "tracked"`; `OUT/summary.json` records every frame's status, counts,
timings and the one-line error of frames that failed.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from . import __version__
from .config import FilterConfig, IngestConfig, config_from_mapping, config_to_dict
from .errors import ConfigError, DataError, Kinect2HullError
from .exchange.atomic import check_output_dir, output_set, write_json_atomic
from .exchange.sequence import FrameSpec, discover_frames
from .manifest import sha256_file

log = logging.getLogger("kinect2hull")

ENGINES = ("local", "dask")
FRAME_HULLS = "frame_hulls.json"
_DOC_KEYS = ("schema", "frame", "units", "ids", "frame_id", "planes")


@dataclass(frozen=True)
class BatchConfig:
    """How a batch runs."""

    workers: int = 1
    """Worker processes (local pool) or Dask workers of a started LocalCluster."""
    engine: str = "local"
    """"local" process pool or "dask"."""
    scheduler: str | None = None
    """Dask scheduler address (tcp://host:port); None starts a LocalCluster."""
    force: bool = False
    """Recompute frames even when a finished result with the same hash exists."""
    fail_fast: bool = False
    """Stop at the first failed frame."""


def _task_hash(
    spec: FrameSpec, configs: dict[str, Any], seed: int, robot: dict | None = None
) -> str:
    h = hashlib.sha256()
    for p in (spec.depth, spec.color, spec.camera):
        h.update((sha256_file(p) if p is not None and p.is_file() else "-").encode())
    doc = {
        "configs": configs,
        "camera_doc": spec.camera_doc,
        "seed": seed,
        "version": __version__,
    }
    if robot is not None:  # the self-filter and this frame's q (absent: as before)
        doc["robot_filter"] = robot
    h.update(json.dumps(doc, sort_keys=True).encode())
    return h.hexdigest()


def _read_manifest(frame_dir: Path) -> dict:
    try:
        man = json.loads((frame_dir / "manifest.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    return man if isinstance(man, dict) else {}


def _is_done(frame_dir: Path, task_hash: str) -> bool:
    man = _read_manifest(frame_dir)
    return (
        man.get("config", {}).get("task_hash") == task_hash
        and (frame_dir / FRAME_HULLS).is_file()
        and (frame_dir / "hulls.json").is_file()
    )


_ROW_KEYS = (
    "objects", "hulls", "points", "robot_points_removed", "timings_s", "seconds",
    "warnings",
)  # fmt: skip


def _cached_row(frame_dir: Path, frame_id: str) -> dict:
    """A skipped frame's summary row: its figures from the run that computed it."""
    res = _read_manifest(frame_dir).get("frame_result", {})
    kept = {k: res[k] for k in _ROW_KEYS if isinstance(res, dict) and k in res}
    return {"frame_id": frame_id, "status": "cached", **kept}


def process_frame(task: dict) -> dict:
    """Run scan-to-hulls on one frame (in a worker process). Never raises: failures come
    back as {"status": "failed", "error": one line}."""
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    from .exchange.hulls_json import planes_from_doc, read_hulls, write_hulls
    from .pipeline import FrameInput, scan_to_hulls
    from .segment import SegmentConfig

    t0 = time.perf_counter()
    fid = task["frame_id"]
    try:
        icfg = config_from_mapping(IngestConfig, task["configs"]["ingest"], "ingest")
        fcfg = config_from_mapping(FilterConfig, task["configs"]["filter"], "filter")
        scfg = config_from_mapping(SegmentConfig, task["configs"]["segment"], "segment")
        inp = FrameInput(
            depth=Path(task["depth"]),
            color=Path(task["color"]) if task["color"] else None,
            camera=Path(task["camera"]) if task["camera"] else None,
            camera_doc=task["camera_doc"],
        )
        man_extra: dict[str, Any] = {"task_hash": task["hash"]}
        robot_filter = None
        if task.get("robot") is not None:  # batch --robot: this frame's joint state
            if task.get("q") is None:
                raise DataError(task["q_error"])
            from .batch_robot import CountingFilter

            robot_filter = CountingFilter(task["robot"], task["q"])
            man_extra["robot_filter"] = {**task["robot"], "q": task["q"]}
        with output_set(task["out_dir"]) as tmp:
            s = scan_to_hulls(
                inp,
                Path(task["out_dir"]),
                icfg,
                fcfg,
                scfg,
                task["seed"],
                preview=False,
                command="batch",
                objects_ply=False,
                hulls_name=FRAME_HULLS,
                extra_manifest=man_extra,
                write_dir=tmp,
                robot_filter=robot_filter,
            )
            hulls, meta = read_hulls(tmp / FRAME_HULLS)
            extra = {k: v for k, v in meta.items() if k not in _DOC_KEYS}
            planes = planes_from_doc(meta, str(tmp / FRAME_HULLS))
            local = {"frame_id": fid, "ids": "frame-local"}
            write_hulls(tmp / "hulls.json", hulls, planes, **extra, **local)
            row = {
                "frame_id": fid,
                "status": "ok",
                "objects": s["objects"],
                "hulls": len(s["hulls"]),
                "points": s["points"],
                **(
                    {"robot_points_removed": robot_filter.removed}
                    if robot_filter is not None
                    else {}
                ),
                "timings_s": s["timings_s"],
                "seconds": round(time.perf_counter() - t0, 4),
            }
            if s["warnings"]:
                row["warnings"] = s["warnings"]
            man = json.loads((tmp / "manifest.json").read_text(encoding="utf-8"))
            man["outputs"] = sorted({*man["outputs"], "hulls.json"})
            man["frame_result"] = {k: row[k] for k in _ROW_KEYS if k in row}
            write_json_atomic(tmp / "manifest.json", man)
        return row
    except Kinect2HullError as exc:
        err = str(exc)
    except Exception as exc:  # isolation: one bad frame must not stop the batch
        err = f"internal error {type(exc).__name__}: {exc}"
    return {
        "frame_id": fid,
        "status": "failed",
        "error": err.splitlines()[0] if err else "",
        "seconds": round(time.perf_counter() - t0, 4),
    }


def _run_local(
    tasks: list[dict], workers: int, fail_fast: bool, on_result: Callable
) -> None:
    if workers <= 1:
        for t in tasks:
            r = process_frame(t)
            on_result(r)
            if fail_fast and r["status"] == "failed":
                return
        return
    import multiprocessing as mp
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    old = os.environ.get("OMP_NUM_THREADS")
    os.environ["OMP_NUM_THREADS"] = "1"  # inherited by the spawned workers
    try:
        with ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn")) as pool:
            pending = {pool.submit(process_frame, t) for t in tasks}
            while pending:
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for f in sorted(done, key=lambda f: f.result()["frame_id"]):
                    r = f.result()
                    on_result(r)
                    if fail_fast and r["status"] == "failed":
                        for p in pending:
                            p.cancel()
                        pool.shutdown(wait=True, cancel_futures=True)
                        return
    finally:
        if old is None:
            os.environ.pop("OMP_NUM_THREADS", None)
        else:
            os.environ["OMP_NUM_THREADS"] = old


def _run_dask(tasks: list[dict], cfg: BatchConfig, on_result: Callable) -> None:
    try:
        from dask.distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise ConfigError(
            "--engine dask needs Dask: pip install 'kinect2hull[dask]'"
        ) from None
    old = os.environ.get("OMP_NUM_THREADS")
    os.environ["OMP_NUM_THREADS"] = "1"
    cluster = None
    try:
        if cfg.scheduler:
            try:
                client = Client(cfg.scheduler, timeout="10s")
            except (OSError, TimeoutError) as exc:
                raise DataError(
                    f"cannot reach Dask scheduler {cfg.scheduler}: {exc}"
                ) from None
        else:
            import dask

            # Dask's nanny sets MALLOC_TRIM_THRESHOLD_=65536 in its workers: glibc then
            # hands freed memory back to the OS at once, so every frame's large arrays
            # are page-faulted in again. Measured: the filter stage 2x slower (57 vs 27
            # ms). Leave malloc at its default; threads stay at 1 (OMP/MKL/OpenBLAS).
            trim = "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_"
            with dask.config.set({trim: None}):
                cluster = LocalCluster(
                    n_workers=max(cfg.workers, 1),
                    threads_per_worker=1,
                    processes=True,
                    dashboard_address=None,
                )
            client = Client(cluster)
        try:
            futs = client.map(process_frame, tasks, pure=False)
            for fut in as_completed(futs):
                r = fut.result()
                on_result(r)
                if cfg.fail_fast and r["status"] == "failed":
                    client.cancel(futs)
                    return
        finally:
            client.close()
    finally:
        if cluster is not None:
            cluster.close()
        if old is None:
            os.environ.pop("OMP_NUM_THREADS", None)
        else:
            os.environ["OMP_NUM_THREADS"] = old


def run_batch(
    input_dir: Path,
    out_dir: Path,
    icfg: IngestConfig,
    fcfg: FilterConfig,
    scfg: Any,
    seed: int,
    cfg: BatchConfig,
    progress: Callable[[int, int, dict], None] | None = None,
    robot: Any = None,
) -> dict:
    """Process every frame of a sequence; returns the summary (also OUT/summary.json).

    robot : `batch_robot.BatchRobot` or None: remove the robot's own pixels from every
    frame at its joint state (a frame without one fails)."""
    from .exchange.hulls_json import planes_from_doc, read_hulls, write_hulls
    from .tracking import assign_ids

    if cfg.engine not in ENGINES:
        raise ConfigError(
            f"--engine: expected one of {', '.join(ENGINES)}, got {cfg.engine!r}"
        )
    if cfg.workers < 1:
        raise ConfigError(f"--workers: must be >= 1, got {cfg.workers}")
    check_output_dir(out_dir)
    frames = discover_frames(input_dir)
    joints: dict[str, Any] = {}
    if robot is not None:
        from .batch_robot import frame_joint_states

        joints = frame_joint_states(Path(input_dir), frames, robot)
    for stale in out_dir.glob(".summary.json.*.tmp"):  # a killed run's half write
        stale.unlink(missing_ok=True)
    try:  # writable? said now, not after the first frame's work
        (out_dir / "frames").mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise DataError(
            f"{out_dir}: output folder not writable ({exc.strerror}); "
            "choose another folder"
        ) from None
    configs = {
        "ingest": config_to_dict(icfg),
        "filter": config_to_dict(fcfg),
        "segment": config_to_dict(scfg),
    }
    t_start = time.perf_counter()
    results: dict[str, dict] = {}
    tasks = []
    for spec in frames:
        fdir = out_dir / "frames" / spec.frame_id
        q = joints.get(spec.frame_id)
        rdoc = None
        if robot is not None:
            q = q if isinstance(q, list) else None
            rdoc = {**robot.filter_doc(), "q": q}
        h = _task_hash(spec, configs, seed, rdoc)
        if not cfg.force and _is_done(fdir, h):
            results[spec.frame_id] = _cached_row(fdir, spec.frame_id)
            continue
        tasks.append(
            {
                "frame_id": spec.frame_id,
                "depth": str(spec.depth),
                "color": str(spec.color) if spec.color else None,
                "camera": str(spec.camera) if spec.camera else None,
                "camera_doc": spec.camera_doc,
                "out_dir": str(fdir),
                "configs": configs,
                "seed": seed,
                "hash": h,
                "robot": None if robot is None else robot.filter_doc(),
                "q": q,
                "q_error": joints.get(spec.frame_id) if q is None else None,
            }
        )
    n_total = len(frames)

    from . import progress as _progress

    with _progress.task("batch", total=n_total, unit="frame") as bar:

        def on_result(r: dict) -> None:
            results[r["frame_id"]] = r
            bar.update(1)
            bar.set_postfix_str(f"{r['frame_id']}: {r['status']}")
            if progress is not None:
                progress(len(results), n_total, r)

        if results:
            bar.update(len(results))
            bar.set_postfix_str(f"{len(results)} cached")
            if progress is not None:
                progress(
                    len(results),
                    n_total,
                    {"status": "cached", "frame_id": f"{len(results)} cached"},
                )
        if tasks:
            if cfg.engine == "local":
                _run_local(tasks, cfg.workers, cfg.fail_fast, on_result)
            else:
                _run_dask(tasks, cfg, on_result)

    # stable ids across frames, in frame order, from every finished frame
    ok_ids = [
        s.frame_id
        for s in frames
        if results.get(s.frame_id, {}).get("status") in ("ok", "cached")
    ]
    frame_hulls = []
    for fid in ok_ids:
        hulls, meta = read_hulls(out_dir / "frames" / fid / FRAME_HULLS)
        frame_hulls.append((fid, hulls, meta))
    maps = assign_ids([h for _, h, _ in frame_hulls])
    from dataclasses import replace as dc_replace

    for (fid, hulls, meta), mp_ in zip(frame_hulls, maps, strict=True):
        stable = [
            dc_replace(
                h,
                id=mp_[h.id],
                object=int(mp_[h.id][3:].split("-")[0]),
                meta={**h.meta, "frame_id": h.id},
            )
            for h in hulls
        ]
        extra = {k: v for k, v in meta.items() if k not in _DOC_KEYS}
        # through the frame's output set too: a kill leaves no temporary file inside
        with output_set(out_dir / "frames" / fid, merge=True) as tmp:
            write_hulls(
                tmp / "hulls.json",
                stable,
                planes_from_doc(meta, fid),
                **extra,
                frame_id=fid,
                ids="tracked",
            )
        results[fid]["hull_ids"] = [h.id for h in stable]
    rows = [
        results.get(s.frame_id, {"frame_id": s.frame_id, "status": "not run"})
        for s in frames
    ]
    failed = [r for r in rows if r["status"] == "failed"]
    summary = {
        "schema": "kinect2hull.batch/1",
        "input": str(input_dir),
        "engine": cfg.engine,
        "workers": cfg.workers,
        "frames": rows,
        "n_frames": n_total,
        "n_ok": sum(r["status"] == "ok" for r in rows),
        "n_cached": sum(r["status"] == "cached" for r in rows),
        "n_failed": len(failed),
        "n_not_run": sum(r["status"] == "not run" for r in rows),
        "n_tracks": len({i.split("-")[0] for m in maps for i in m.values()}),
        **({} if robot is None else {"robot_filter": robot.filter_doc()}),
        "wall_s": round(time.perf_counter() - t_start, 3),
    }
    write_json_atomic(out_dir / "summary.json", summary)
    return summary
