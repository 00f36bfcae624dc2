"""Batch throughput: frames per second on the sample sequence with 1 and 2 local
workers and with Dask (LocalCluster, 2 workers).

    OMP_NUM_THREADS=1 python bench/batch.py --json [--copies 4]

The 8-frame sample sequence is repeated `--copies` times (as distinct frame ids), as a
longer recording. Two figures per engine, medians of `--repeats` runs of
`run_batch(..., force=True)`:
- `fps_*`: steady-state throughput, frames completed after the first quarter of the run
  divided by the time they took (pool/cluster start-up and the workers' first imports
  excluded: what a long recording sees);
- `e2e_fps_*`: end-to-end, all frames over the whole wall time, start-up included.
Results of the three engines are checked to be byte-identical.

`fps_bag`: the same frames as a ROS 2 MCAP bag (16UC1 + CameraInfo + TF, written with
rosbags), `batch BAG` with 1 worker end-to-end (reading and extracting the bag
included), against `batch` on the frame folders, 1 worker end-to-end, the runs
alternated (`bag_vs_folders`; target >= 0.9). `--bag-only` measures just these two.
"""

from __future__ import annotations

import argparse
import json
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SEQ = ROOT / "data/sample_scans/box_bottle_seq"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--copies", type=int, default=8)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--bag-only", action="store_true", help="only fps_bag vs folders")
    args = ap.parse_args()

    from kinect2hull.batch import BatchConfig, run_batch
    from kinect2hull.config import FilterConfig, IngestConfig
    from kinect2hull.segment import SegmentConfig

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        seq = tmp / "seq"
        for c in range(args.copies):
            for f in sorted(SEQ.glob("frame_*")):
                shutil.copytree(f, seq / f"c{c}_{f.name}")
        n = len(list(seq.iterdir()))
        runs = {
            "1_worker": BatchConfig(workers=1, force=True),
            "2_workers": BatchConfig(workers=2, force=True),
            "dask_2_workers": BatchConfig(workers=2, engine="dask", force=True),
        }
        if args.bag_only:
            runs = {}
        fps, e2e, outputs = {}, {}, {}
        for name, cfg in runs.items():
            ts, steady = [], []
            for _ in range(args.repeats):
                stamps: list[float] = []
                t0 = time.perf_counter()
                s = run_batch(
                    seq,
                    tmp / name,
                    IngestConfig(),
                    FilterConfig(),
                    SegmentConfig(),
                    0,
                    cfg,
                    progress=lambda *_, st=stamps: st.append(time.perf_counter()),
                )
                ts.append(time.perf_counter() - t0)
                assert s["n_ok"] == n, s
                q = n // 4
                steady.append((len(stamps) - 1 - q) / (stamps[-1] - stamps[q]))
            e2e[name] = n / float(np.median(ts))
            fps[name] = float(np.median(steady))
            outputs[name] = {
                p.relative_to(tmp / name): p.read_bytes()
                for p in sorted((tmp / name / "frames").glob("*/hulls.json"))
            }
        identical = len({repr(sorted(o.items())) for o in outputs.values()}) == 1
        fps_bag, fps_dir = _bag_fps(seq, tmp, n, args.repeats)
    if args.bag_only:
        ratio = round(fps_bag / fps_dir, 3)
        folder = round(fps_dir, 3)
        fb = round(fps_bag, 3)
        res = {"frames": n, "fps_folders": folder, "fps_bag": fb}
        print(json.dumps({**res, "bag_vs_folders": ratio}))
        return
    out = {
        "frames": n,
        "fps_1_worker": round(fps["1_worker"], 3),
        "fps_2_workers": round(fps["2_workers"], 3),
        "fps_dask_2_workers": round(fps["dask_2_workers"], 3),
        "speedup_2_workers": round(fps["2_workers"] / fps["1_worker"], 3),
        "dask_vs_local_2_workers": round(fps["dask_2_workers"] / fps["2_workers"], 3),
        "e2e_fps_1_worker": round(e2e["1_worker"], 3),
        "e2e_fps_2_workers": round(e2e["2_workers"], 3),
        "e2e_fps_dask_2_workers": round(e2e["dask_2_workers"], 3),
        "e2e_speedup_2_workers": round(e2e["2_workers"] / e2e["1_worker"], 3),
        "identical_results": identical,
        "fps_bag": round(fps_bag, 3),
        "bag_vs_folders": round(fps_bag / fps_dir, 3),
        "targets": {"speedup_2_workers": 1.7, "dask_within": 0.15, "bag_vs_folders": 0.9},
    }
    print(json.dumps(out, indent=None if args.json else 2))


def _bag_fps(seq: Path, tmp: Path, n: int, repeats: int) -> tuple[float, float]:
    """(fps of `batch BAG`, fps of `batch` on the frame folders), 1 worker, end-to-end,
    runs alternated so that both see the same machine load."""
    from kinect2hull.bag_stage import batch_bag
    from kinect2hull.batch import BatchConfig, run_batch
    from kinect2hull.config import FilterConfig, IngestConfig
    from kinect2hull.exchange.camera_json import read_camera
    from kinect2hull.exchange.images import read_depth_raw
    from kinect2hull.exchange.rosbag import BagSelection
    from kinect2hull.exchange.rosbag_write import DEPTH_TOPIC, write_bag
    from kinect2hull.segment import SegmentConfig

    frames = [
        (read_depth_raw(f / "depth.png"), read_camera(f / "camera.json"), None)
        for f in sorted(seq.iterdir())
    ]
    bag = write_bag(tmp / "rec_bag", frames, ros=2, storage="mcap")
    cfgs = (IngestConfig(), FilterConfig(), SegmentConfig(), 0)
    bcfg = BatchConfig(workers=1, force=True)
    t_bag, t_dir = [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        s = batch_bag(bag, BagSelection(DEPTH_TOPIC), tmp / "bag_out", *cfgs, bcfg)
        t_bag.append(time.perf_counter() - t0)
        assert s["n_ok"] == n, s
        t0 = time.perf_counter()
        s = run_batch(seq, tmp / "dir_out", *cfgs, bcfg)
        t_dir.append(time.perf_counter() - t0)
        assert s["n_ok"] == n, s
    return n / float(np.median(t_bag)), n / float(np.median(t_dir))


if __name__ == "__main__":
    main()
