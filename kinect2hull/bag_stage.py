"""ROS bags through the pipeline: `scan-to-hulls BAG` and `batch BAG`.

A bag's depth frames (`exchange.rosbag`) become frame folders, which the stage
functions read exactly as they read recorded frames, so a bag gives the same hulls as
the frame folders it was recorded from:

- `scan_bag`: one frame (by message index or time) into a temporary frame folder, then
  `pipeline.scan_to_hulls`; the manifest records the bag, topic, index and stamp.
- `batch_bag`: every frame into `OUT/bag_frames/<index>/` (depth.pgm: no compression,
  so writing and reading it costs ~1 ms) with `OUT/bag_frames/bag_index.json` (stamp,
  TF frames, status per message), then `batch.run_batch` on that folder. Messages
  without CameraInfo or TF are failed frames in `summary.json` with their one-line
  reason; the rest go on.
"""

from __future__ import annotations

import logging
import shutil
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from .errors import DataError
from .exchange.rosbag import (
    BagFrameError,
    BagSelection,
    frame_record,
    read_bag_frames,
    write_frame_folder,
)

log = logging.getLogger("kinect2hull")

BAG_FRAMES = "bag_frames"


def frame_name(index: int) -> str:
    """Frame id of depth message `index` (sorts in bag order)."""
    return f"{index:06d}"


def scan_bag(
    bag: Path,
    sel: BagSelection,
    out_dir: Path,
    icfg,
    fcfg,
    scfg,
    seed: int,
    index: int | None = None,
    time_s: float | None = None,
    preview: bool = True,
    require_objects: bool = False,
) -> dict:
    """scan-to-hulls on one depth frame of `bag` (message `index`, default 0, or the
    first at or after `time_s` s from the bag's start)."""
    from .pipeline import FrameInput, scan_to_hulls

    if index is None and time_s is None:
        index = 0
    frame = next(iter(read_bag_frames(bag, sel, index=index, time_s=time_s)))
    if isinstance(frame, BagFrameError):
        raise DataError(frame.error)
    for w in frame.warnings:
        log.warning("%s: %s", bag, w)
    tmp = Path(tempfile.mkdtemp(prefix="kinect2hull_bag_"))
    try:
        files = write_frame_folder(frame, tmp)
        names = {p.name: p for p in files}
        inp = FrameInput(
            depth=names["depth.pgm"],
            color=names.get("color.ppm"),
            camera=names["camera.json"],
        )
        rec = {"path": str(bag), "topic": sel.topic, **frame_record(frame)}
        s = scan_to_hulls(
            inp, out_dir, icfg, fcfg, scfg, seed, preview=preview,
            require_objects=require_objects, extra_manifest={"bag": rec},
        )  # fmt: skip
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    s["bag"] = rec
    return s


def extract_bag(bag: Path, sel: BagSelection, frames_dir: Path) -> dict:
    """Write every depth frame of `bag` as `frames_dir/<index>/`; returns the bag index
    (also `frames_dir/bag_index.json`)."""
    from .exchange.atomic import write_json_atomic

    t0 = time.perf_counter()
    records = []
    frames_dir.mkdir(parents=True, exist_ok=True)
    for frame in read_bag_frames(bag, sel):
        rec = frame_record(frame)
        rec["frame"] = frame_name(frame.index)
        target = frames_dir / rec["frame"]
        if isinstance(frame, BagFrameError):
            shutil.rmtree(target, ignore_errors=True)  # no stale frame of an older run
        else:
            write_frame_folder(frame, target)
        records.append(rec)
    if not records:
        raise DataError(f"{bag}: topic {sel.topic} holds no message")
    doc = {
        "schema": "kinect2hull.bag_index/1",
        "bag": str(bag),
        "topic": sel.topic,
        "info_topic": sel.info_topic,
        "color_topic": sel.color_topic,
        "world_frame": sel.world_frame,
        "frames": records,
        "extract_s": round(time.perf_counter() - t0, 4),
    }
    write_json_atomic(frames_dir / "bag_index.json", doc)
    return doc


def batch_bag(
    bag: Path,
    sel: BagSelection,
    out_dir: Path,
    icfg,
    fcfg,
    scfg,
    seed: int,
    cfg: Any,
    progress: Callable | None = None,
) -> dict:
    """`batch` over the depth frames of a bag; failed messages join the summary."""
    from .batch import run_batch
    from .exchange.atomic import check_output_dir, write_json_atomic

    check_output_dir(out_dir)
    index = extract_bag(bag, sel, out_dir / BAG_FRAMES)
    failed = [r for r in index["frames"] if r["status"] == "failed"]
    if len(failed) == len(index["frames"]):
        raise DataError(f"{bag}: no usable depth frame (first: {failed[0]['error']})")
    summary = run_batch(
        out_dir / BAG_FRAMES, out_dir, icfg, fcfg, scfg, seed, cfg, progress=progress
    )
    rows = {r["frame_id"]: r for r in summary["frames"]}
    for r in failed:
        rows[r["frame"]] = {
            "frame_id": r["frame"],
            "status": "failed",
            "error": r["error"],
        }
    summary["frames"] = [rows[k] for k in sorted(rows)]
    summary["n_frames"] = len(rows)
    summary["n_failed"] = sum(r["status"] == "failed" for r in rows.values())
    summary["input"] = str(bag)
    summary["bag"] = {k: index[k] for k in ("topic", "info_topic", "color_topic",
                                             "world_frame", "extract_s")}  # fmt: skip
    write_json_atomic(out_dir / "summary.json", summary)
    return summary
