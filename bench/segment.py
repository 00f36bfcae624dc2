"""Benchmark of the convex-piece stage: wcseg vs coacd, time and fidelity.

Times "filter output -> hulls" (decompose_objects on the filtered object clouds, all
objects of a frame) on one core, median over repeats, and scores the hulls against the
ground truth of the synthetic box-bottle scene and its 8-frame sequence; on the real
frames (TUM fr2 desk, PCL milk/bottles) it reports time, hull count and the fraction
of observed object points inside the hulls.

    OMP_NUM_THREADS=1 .venv/bin/python bench/segment.py --json
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from kinect2hull import pipeline  # noqa: E402
from kinect2hull.config import FilterConfig, IngestConfig  # noqa: E402
from kinect2hull.evaluate import (  # noqa: E402
    EvalConfig,
    TrueObject,
    evaluate_hulls,
    evaluate_points,
)
from kinect2hull.exchange.scene_json import read_scene  # noqa: E402
from kinect2hull.filters import filter_cloud  # noqa: E402
from kinect2hull.segment import ObjectCloud, SegmentConfig, decompose_objects  # noqa: E402

SCANS = ROOT / "data" / "sample_scans"


def load(folder: Path):
    inp = pipeline.resolve_frame(folder)
    cloud = pipeline.load_frame(inp, IngestConfig())
    res = filter_cloud(cloud, FilterConfig(), np.random.default_rng(0))
    objs = [
        ObjectCloud(cloud.points_world[o], cloud.pixel_index[o], k)
        for k, o in enumerate(res.objects)
    ]
    return objs, cloud.camera, cloud.depth_m, res.support_plane


CPU_MS: dict[int, float] = {}  # id(hulls) -> median CPU ms of the run that made them


def timed(frame, cfg: SegmentConfig, repeats: int):
    """Median wall-clock ms (and, in CPU_MS, median process CPU ms: on a shared machine
    the CPU time is the one-core cost; coacd's child process is not in it)."""
    objs, cam, depth, plane = frame
    ts, cs, hulls = [], [], None
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        hulls = decompose_objects(objs, cam, depth, plane, cfg, np.random.default_rng(0))
        ts.append(time.perf_counter() - t0)
        cs.append(time.process_time() - c0)
    CPU_MS[id(hulls)] = float(np.median(cs)) * 1e3
    return float(np.median(ts)) * 1e3, hulls


def score(hulls, truth, frame) -> dict:
    r = evaluate_hulls(hulls, truth, np.random.default_rng(0), EvalConfig())
    pts = np.vstack([o.points_world for o in frame[0]])
    obs = evaluate_points(hulls, pts, margin_m=0.005)
    return {
        "hulls": len(hulls),
        "phantom_hulls": r["phantom_hulls"],
        "observed_points_inside": obs["points_inside"],
        "observed_points_within_5mm": obs["points_inside_margin"],
        "objects": {
            o["name"]: {
                k: o[k]
                for k in (
                    "parts",
                    "coverage",
                    "coverage_margin",
                    "excess_volume",
                    "excess_volume_se",
                )
            }
            for o in r["objects"]
        },
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print JSON only")
    ap.add_argument("--repeats", type=int, default=7, help="wcseg repeats per frame")
    ap.add_argument("--coacd-repeats", type=int, default=1, help="coacd repeats")
    ap.add_argument(
        "--coacd-real", action="store_true", help="also run coacd on real frames"
    )
    args = ap.parse_args()

    wcfg, ccfg = SegmentConfig(), SegmentConfig(method="coacd")
    gt, _ = read_scene(SCANS / "box_bottle" / "scene.json")
    truth = [TrueObject(o.name, o.vertices, o.faces) for o in gt]

    main_frame = load(SCANS / "box_bottle")
    w_ms, w_hulls = timed(main_frame, wcfg, args.repeats)
    c_ms, c_hulls = timed(main_frame, ccfg, args.coacd_repeats)
    out: dict = {
        "frame": "data/sample_scans/box_bottle",
        "objects_points": [len(o.points_world) for o in main_frame[0]],
        "wcseg_median_ms": round(w_ms, 2),
        "wcseg_median_cpu_ms": round(CPU_MS[id(w_hulls)], 2),
        "coacd_median_ms": round(c_ms, 1),
        "speedup_vs_coacd": round(c_ms / w_ms, 1),
        "wcseg": score(w_hulls, truth, main_frame),
        "coacd": score(c_hulls, truth, main_frame),
        "repeats": {"wcseg": args.repeats, "coacd": args.coacd_repeats},
    }

    seq, seq_cpu = [], []
    for f in sorted((SCANS / "box_bottle_seq").glob("frame_*")):
        fr = load(f)
        ms, hs = timed(fr, wcfg, 3)
        seq_cpu.append(CPU_MS[id(hs)])
        g, _ = (
            read_scene(f / "scene.json") if (f / "scene.json").is_file() else (gt, None)
        )
        s = score(hs, [TrueObject(o.name, o.vertices, o.faces) for o in g], fr)
        seq.append((ms, s))
    if seq:
        objs = seq[0][1]["objects"].keys()
        out["wcseg_sequence"] = {
            "frames": len(seq),
            "median_ms": round(float(np.median([m for m, _ in seq])), 2),
            "median_cpu_ms": round(float(np.median([c for c in seq_cpu])), 2),
            "max_ms": round(float(max(m for m, _ in seq)), 2),
            "phantom_hulls_total": int(sum(s["phantom_hulls"] for _, s in seq)),
            "objects": {
                n: {
                    "parts": sorted({s["objects"][n]["parts"] for _, s in seq}),
                    "coverage_min": min(s["objects"][n]["coverage"] for _, s in seq),
                    "excess_volume_max": max(
                        s["objects"][n]["excess_volume"] for _, s in seq
                    ),
                }
                for n in objs
            },
        }

    real = {}
    for name in ("tum_fr2_desk", "pcl_milk_bottles"):
        fr = load(SCANS / name)
        ms, hs = timed(fr, wcfg, max(args.repeats // 2, 1))
        pts = np.vstack([o.points_world for o in fr[0]])
        obs = evaluate_points(hs, pts, margin_m=0.005)
        row = {
            "objects": len(fr[0]),
            "points": int(len(pts)),
            "wcseg_median_ms": round(ms, 2),
            "wcseg_median_cpu_ms": round(CPU_MS[id(hs)], 2),
            "wcseg_hulls": len(hs),
            "wcseg_points_inside": obs["points_inside"],
            "wcseg_points_within_5mm": obs["points_inside_margin"],
            "wcseg_parts_top5_objects": [
                sum(h.object == k for h in hs) for k in range(5)
            ],
        }
        if args.coacd_real:
            cms, chs = timed(fr, ccfg, 1)
            cobs = evaluate_points(chs, pts, margin_m=0.005)
            row.update(
                {
                    "coacd_median_ms": round(cms, 1),
                    "coacd_hulls": len(chs),
                    "coacd_points_inside": cobs["points_inside"],
                    "speedup_vs_coacd": round(cms / ms, 1),
                }
            )
        real[name] = row
    out["real"] = real
    out["load_average"] = [round(x, 2) for x in os.getloadavg()]
    out["targets"] = {
        "wcseg_median_ms_max": 150,
        "speedup_min": 20,
        "coverage_min": 0.995,
        "excess_volume_max": 1.6,
        "phantom_hulls": 0,
    }
    print(json.dumps(out, indent=2, sort_keys=True))


if __name__ == "__main__":
    main()
