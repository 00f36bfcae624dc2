"""Ingest + filter speed per 640x480 frame, and peak memory of a scan-to-hulls run.

    OMP_NUM_THREADS=1 python bench/ingest_filter.py --json

Timed in-process with imports excluded: reading the depth PNG (+ colour), back-
projection to the world frame and the whole filter chain (range, flying pixels,
outliers, support plane, clustering, voxel downsampling). Peer: Open3D's own chain
(voxel_down_sample + remove_statistical_outlier + segment_plane + cluster_dbscan) on the
same points, measured in the same run. Peak RSS is that of a separate
`kinect2hull scan-to-hulls` process on the sample scan (ru_maxrss of the child).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
# the preview picture is part of a normal run; measure with it when its module exists
PREVIEW = [] if (ROOT / "kinect2hull/exchange/preview.py").is_file() else ["--no-preview"]
FRAMES = (
    [ROOT / "data/sample_scans/box_bottle"]
    + sorted((ROOT / "data/sample_scans/box_bottle_seq").glob("frame_*"))
    + [
        ROOT / "data/sample_scans/tum_fr2_desk",
        ROOT / "data/sample_scans/pcl_milk_bottles",
    ]
)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print JSON only")
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args()

    from kinect2hull.config import FilterConfig, IngestConfig
    from kinect2hull.filters import filter_cloud
    from kinect2hull.pipeline import load_frame, resolve_frame

    cfg, icfg = FilterConfig(), IngestConfig()
    per_frame = {}
    for f in FRAMES:
        inp = resolve_frame(f)
        load_frame(inp, icfg)  # warm caches (file system, ray table)
        ts, cpu = [], []
        for _ in range(args.repeats):
            t0, c0 = time.perf_counter(), time.process_time()
            cloud = load_frame(inp, icfg)
            res = filter_cloud(cloud, cfg, np.random.default_rng(0))
            ts.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
        per_frame[f.name] = {
            "median_ms": round(1e3 * float(np.median(ts)), 2),
            "cpu_median_ms": round(1e3 * float(np.median(cpu)), 2),
            "objects": len(res.objects),
        }
    all_ms = [v["median_ms"] for v in per_frame.values()]

    # peer: Open3D's C++ filters on the same sample frame (points only, no image tests)
    import open3d as o3d

    o3d.utility.random.seed(0)
    cloud = load_frame(resolve_frame(FRAMES[0]), icfg)
    ts = []
    for _ in range(3):
        t0 = time.perf_counter()
        pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(cloud.points_world))
        pc = pc.voxel_down_sample(cfg.voxel_size_m)
        pc, _ = pc.remove_statistical_outlier(
            cfg.statistical_k, cfg.statistical_std_ratio
        )
        _, inl = pc.segment_plane(cfg.plane_threshold_m, 3, 256)
        rest = pc.select_by_index(inl, invert=True)
        np.asarray(rest.cluster_dbscan(cfg.cluster_tolerance_m, 10))
        ts.append(time.perf_counter() - t0)
    o3d_ms = 1e3 * float(np.median(ts))

    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, OMP_NUM_THREADS="1")
        t0 = time.perf_counter()
        subprocess.run(
            [
                sys.executable,
                "-m",
                "kinect2hull",
                "scan-to-hulls",
                str(FRAMES[0]),
                "-o",
                tmp,
                *PREVIEW,
            ],
            check=True,
            env=env,
            capture_output=True,
        )
        wall = time.perf_counter() - t0
        rss_kb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    out = {
        "median_ms_per_frame": round(float(np.median(all_ms)), 2),
        "cpu_median_ms_per_frame": round(
            float(np.median([v["cpu_median_ms"] for v in per_frame.values()])), 2
        ),
        "load_average_1min": round(os.getloadavg()[0], 2),
        "median_ms_synthetic": per_frame[FRAMES[0].name]["median_ms"],
        "per_frame": per_frame,
        "open3d_chain_median_ms": round(o3d_ms, 2),
        "ratio_vs_open3d_chain": round(
            o3d_ms / per_frame[FRAMES[0].name]["median_ms"], 2
        ),
        "peak_rss_mb": round(rss_kb / 1024.0, 1),
        "scan_to_hulls_wall_s": round(wall, 2),
        "target_ms": 40.0,
        "target_rss_mb": 600.0,
    }
    print(json.dumps(out, indent=None if args.json else 2))


if __name__ == "__main__":
    main()
