"""Benchmark of the convex-piece stage: wcseg vs coacd, time and fidelity.

Times "filter output -> hulls" (decompose_objects on the filtered object clouds, all
objects of a frame) on one core, median over repeats, and scores the hulls against the
ground truth of the synthetic box-bottle scene and its 8-frame sequence; on the real
frames (TUM fr2 desk, PCL milk/bottles) it reports time, hull count and the fraction
of observed object points inside the hulls.

It also scores the hulls of generated tabletops (`synth --layout random`, seeds fixed,
plus the named occlusion layouts) against their exact meshes: full-surface coverage,
volume recall, seen-free volume (hull volume the noise-free depth shows empty / true
volume), excess volume, phantoms, cut error of two-part objects; `--holdout` adds the
seeds kept aside while tuning (run them only at the end). `seen_free_total` weighs the
objects by volume; `seen_free_floor_*` is the same figure for ideal hulls (each true
part's exact convex hull grown by the completion's silhouette growth), what covering
the outline costs at best.

    OMP_NUM_THREADS=1 .venv/bin/python bench/segment.py --json
    OMP_NUM_THREADS=1 .venv/bin/python bench/segment.py --json --layouts-only --holdout
    OMP_NUM_THREADS=1 .venv/bin/python bench/segment.py --json --layouts-only \
        --seeds 301-340
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from kinect2hull import pipeline  # noqa: E402
from kinect2hull.config import FilterConfig, IngestConfig  # noqa: E402
from kinect2hull.errors import DataError  # noqa: E402
from kinect2hull.evaluate import (  # noqa: E402
    EvalConfig,
    TrueObject,
    evaluate_hulls,
    evaluate_points,
)
from kinect2hull.exchange.scene_json import read_ground_truth, read_scene  # noqa: E402
from kinect2hull.filters import filter_cloud  # noqa: E402
from kinect2hull.segment import ObjectCloud, SegmentConfig, decompose_objects  # noqa: E402

SCANS = ROOT / "data" / "sample_scans"


def load(folder: Path, fcfg: FilterConfig | None = None):
    inp = pipeline.resolve_frame(folder)
    cloud = pipeline.load_frame(inp, IngestConfig())
    res = filter_cloud(cloud, fcfg or FilterConfig(), np.random.default_rng(0))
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


DEV_SEEDS = tuple(range(1, 25))
"""Random layouts looked at while developing."""
HOLDOUT_SEEDS = (201, 202, 203, 204, 205, 206)
"""Random layouts kept aside: run only with --holdout, at the end (101-106, the first
held-out set, were looked at once and led to one change; they are no longer held out)."""
NAMED = ("occluder", "l-endon", "touching-boxes", "box-wall", "laptop")


LAYOUT_EVAL = EvalConfig(n_volume_samples=60000, n_recall_samples=10000)
"""Sample counts for scoring a generated layout (bench/segment, slices, layout_misses)."""


def evaluate_layout(hulls, truth, view, plane) -> dict:
    """`evaluate_hulls` of a generated layout's hulls, seeded, with its view and
    support plane (seen-free volume and support penetration)."""
    return evaluate_hulls(hulls, truth, np.random.default_rng(0), LAYOUT_EVAL,
                          view=view, support_plane=plane)  # fmt: skip


def config_from_pairs(cls, pairs: list[str], flag: str):
    """cls() with the KEY=VAL fields of a command line flag (bool: True or False);
    a bad key, value or range is one line naming the flag and exit 1."""
    import dataclasses

    base = cls()
    kinds = {f.name: type(getattr(base, f.name)) for f in dataclasses.fields(base)}
    kw = {}
    for item in pairs:
        key, _, val = item.partition("=")
        kind = kinds.get(key)
        if kind is None or kind is type(None):
            raise SystemExit(f"{flag} {item}: no settable {cls.__name__} field {key!r}")
        if kind is bool and val not in ("True", "False"):
            raise SystemExit(f"{flag} {item}: {key} takes True or False")
        try:
            kw[key] = (val == "True") if kind is bool else kind(val)
        except ValueError:
            raise SystemExit(f"{flag} {item}: not a {kind.__name__}") from None
    try:
        return dataclasses.replace(base, **kw)
    except Exception as exc:  # the config's own range checks
        raise SystemExit(f"{flag}: {exc}") from None


def layout_frame(layout: str, seed: int, cfg: SegmentConfig, tmp: Path) -> dict:
    """synth -> filter -> segment -> evaluate for one layout; per-object rows."""
    from kinect2hull.synth import SynthConfig

    folder = tmp / f"{layout}-{seed}"
    pipeline.run_synth(folder, SynthConfig(), seed, 1, layout=layout)
    truth, view, plane = read_ground_truth(folder / "scene.json")
    try:
        frame = load(folder)
    except DataError as exc:  # nothing left after filtering: every object missed
        missed = {"coverage": 0.0, "volume_recall": 0.0, "seen_free_volume": 0.0,
                  "excess_volume": 0.0, "parts": 0}  # fmt: skip
        return {"ms": None, "error": str(exc), "phantoms": 0, "penetration_m": 0.0,
                "objects": [{"name": t.name, "kind": t.kind, **missed}
                            for t in truth]}  # fmt: skip
    ms, hulls = timed(frame, cfg, 1)
    r = evaluate_layout(hulls, truth, view, plane)
    floor = seen_free_floor(truth, view, cfg.silhouette_px, frame[1].fx)
    for o in r["objects"]:
        o["seen_free_floor"] = floor[o["name"]]
    return {
        "ms": round(ms, 1),
        "phantoms": r["phantom_hulls"],
        "penetration_m": r["support_penetration_m"],
        "objects": r["objects"],
    }


def seen_free_floor(truth, view, growth_px: float, fx: float) -> dict:
    """Per object: the seen-free share of an ideal hull set, each true part's exact
    convex hull grown by `growth_px` pixels at its distance (the silhouette growth the
    completion applies, `SegmentConfig.silhouette_px`). Beside a silhouette every
    grown millimetre is seen free, so this is what the growth alone costs: the floor
    under `seen_free_volume` for hulls that cover the object's outline."""
    from kinect2hull.evaluate import seen_free_volume, true_volume
    from kinect2hull.hullops import bounded_hull

    out = {}
    for t in truth:
        parts = t.parts if t.parts else [(t.vertices, t.faces)]
        d = growth_px * float(np.linalg.norm(t.vertices.mean(axis=0) - view.eye)) / fx
        hulls = [
            bounded_hull(np.asarray(v, np.float64), f"{t.name}-{i}", 0, margin_m=d,
                         max_vertices=100000)
            for i, (v, _) in enumerate(parts)
        ]  # fmt: skip
        v = seen_free_volume(hulls, view, np.random.default_rng(0),
                             EvalConfig(n_volume_samples=60000))  # fmt: skip
        out[t.name] = round(v / true_volume(t), 4)
    return out


def summarise(frames: list[dict]) -> dict:
    """The issue's keys over a family of layouts (and per object kind)."""
    objs = [o for f in frames for o in f["objects"]]
    if not objs:
        return {"n": 0}

    def col(key, rows=objs):
        return np.array([float(o.get(key) or 0.0) for o in rows])

    cov, rec, free, exc = (col(k) for k in
                           ("coverage", "volume_recall", "seen_free_volume",
                            "excess_volume"))  # fmt: skip
    vol = np.array([float(o.get("true_volume_m3") or 0.0) for o in objs])
    vol = vol if vol.sum() > 0 else np.ones(len(objs))
    cuts = [o["cut_error_m"] for o in objs if "cut_error_m" in o]
    kinds = {}
    for k in sorted({o["kind"] for o in objs}):
        rows = [o for o in objs if o["kind"] == k]
        kinds[k] = {
            "n": len(rows),
            "full_cov_min": round(float(col("coverage", rows).min()), 4),
            "full_cov_median": round(float(np.median(col("coverage", rows))), 4),
            "recall_min": round(float(col("volume_recall", rows).min()), 4),
            "recall_median": round(float(np.median(col("volume_recall", rows))), 4),
        }
    ms = [f["ms"] for f in frames if f.get("ms") is not None]
    return {
        "n": len(frames),
        "objects": len(objs),
        "full_cov_min": round(float(cov.min()), 4),
        "full_cov_median": round(float(np.median(cov)), 4),
        "objects_cov_below_99": int(np.count_nonzero(cov < 0.99)),
        # the same coverage with the true surface allowed 1 cm outside a hull
        # (EvalConfig.margin_m): how far the misses are, not only how many
        "full_cov_1cm_min": round(float(col("coverage_margin").min()), 4),
        "objects_cov_1cm_below_99": int(np.count_nonzero(col("coverage_margin") < 0.99)),
        "recall_min": round(float(rec.min()), 4),
        "seen_free_max": round(float(free.max()), 4),
        "seen_free_median": round(float(np.median(free)), 4),
        # volume-weighted over all objects: hull volume seen free / true volume (a
        # neighbour's completion assigned to another object moves the per-object
        # figures, not this one)
        "seen_free_total": round(float((free * vol).sum() / vol.sum()), 4),
        # the same for ideal hulls grown by the silhouette growth (seen_free_floor)
        "seen_free_floor_median": round(float(np.median(col("seen_free_floor"))), 4),
        "seen_free_floor_total": round(
            float((col("seen_free_floor") * vol).sum() / vol.sum()), 4
        ),
        "excess_median": round(float(np.median(exc)), 3),
        "excess_max": round(float(exc.max()), 3),
        "phantoms": int(sum(f["phantoms"] for f in frames)),
        "support_penetration_max_m": round(
            float(max(f["penetration_m"] for f in frames)), 4
        ),
        "cut_error_median_m": (
            round(float(np.median([c for c in cuts if c is not None])), 4)
            if any(c is not None for c in cuts) else None),
        "cuts_missing": int(sum(c is None for c in cuts)),
        "ms_median": round(float(np.median(ms)), 1) if ms else None,
        "filter_failures": int(sum("error" in f for f in frames)),
        "per_kind": kinds,
    }  # fmt: skip


def parse_seeds(text: str) -> list[int]:
    """'301-340' or '5,9,12-14' -> sorted unique seeds; ValueError on anything else."""
    seeds: set[int] = set()
    for part in text.split(","):
        a, sep, b = part.strip().partition("-")
        lo, hi = int(a), int(b) if sep else int(a)
        if lo < 0 or hi < lo:
            raise ValueError(part)
        seeds.update(range(lo, hi + 1))
    return sorted(seeds)


def layouts_report(cfg: SegmentConfig, holdout: bool, extra: list[int] = ()) -> dict:
    out: dict = {}
    with tempfile.TemporaryDirectory() as td:
        tmp = Path(td)
        if extra:  # any other seeds: a family of their own
            fresh = [layout_frame("random", s, cfg, tmp) for s in extra]
            out["extra_layouts"] = {"seeds": list(extra), **summarise(fresh)}
        rand = [layout_frame("random", s, cfg, tmp) for s in DEV_SEEDS]
        out["random_layouts"] = {"seeds": list(DEV_SEEDS), **summarise(rand)}
        out["named_layouts"] = {
            n: summarise([layout_frame(n, 0, cfg, tmp)]) for n in NAMED
        }
        if holdout:
            held = [layout_frame("random", s, cfg, tmp) for s in HOLDOUT_SEEDS]
            out["holdout_layouts"] = {"seeds": list(HOLDOUT_SEEDS), **summarise(held)}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print JSON only")
    ap.add_argument("--repeats", type=int, default=7, help="wcseg repeats per frame")
    ap.add_argument("--coacd-repeats", type=int, default=1, help="coacd repeats")
    ap.add_argument(
        "--coacd-real", action="store_true", help="also run coacd on real frames"
    )
    ap.add_argument(
        "--layouts-only", action="store_true", help="only the generated layouts"
    )
    ap.add_argument(
        "--holdout", action="store_true", help="also the held-out layout seeds"
    )
    ap.add_argument(
        "--no-carving",
        action="store_true",
        help="layouts with free_space_carving=False (the fixed completion rules)",
    )
    ap.add_argument(
        "--seeds",
        default="",
        help="also these random layout seeds, as 'extra_layouts' (e.g. 301-340)",
    )
    args = ap.parse_args()
    try:
        extra = parse_seeds(args.seeds) if args.seeds else []
    except ValueError:
        print(f"segment.py: --seeds: expected seeds like 301-340 or 5,9,12, "
              f"got {args.seeds!r}", file=sys.stderr)  # fmt: skip
        raise SystemExit(2) from None

    wcfg, ccfg = SegmentConfig(), SegmentConfig(method="coacd")
    lcfg = SegmentConfig(free_space_carving=not args.no_carving)
    if args.layouts_only:
        rep = layouts_report(lcfg, args.holdout, extra)
        rep["load_average"] = [round(x, 2) for x in os.getloadavg()]
        print(json.dumps(rep, indent=2, sort_keys=True))
        return
    gt, _ = read_scene(SCANS / "box_bottle" / "scene.json")
    truth = [TrueObject(o.name, o.vertices, o.faces) for o in gt]

    main_frame = load(SCANS / "box_bottle")
    w_ms, w_hulls = timed(main_frame, wcfg, args.repeats)
    fixed = SegmentConfig(free_space_carving=False)  # the peer: completion uncarved
    _, f_hulls = timed(main_frame, fixed, args.repeats)
    c_ms, c_hulls = timed(main_frame, ccfg, args.coacd_repeats)
    out: dict = {
        "frame": "data/sample_scans/box_bottle",
        "objects_points": [len(o.points_world) for o in main_frame[0]],
        "wcseg_median_ms": round(w_ms, 2),
        "wcseg_median_cpu_ms": round(CPU_MS[id(w_hulls)], 2),
        "wcseg_fixed_rules_median_cpu_ms": round(CPU_MS[id(f_hulls)], 2),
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
        _, fhs = timed(fr, fixed, max(args.repeats // 2, 1))
        pts = np.vstack([o.points_world for o in fr[0]])
        obs = evaluate_points(hs, pts, margin_m=0.005)
        row = {
            "objects": len(fr[0]),
            "points": int(len(pts)),
            "wcseg_median_ms": round(ms, 2),
            "wcseg_median_cpu_ms": round(CPU_MS[id(hs)], 2),
            "wcseg_fixed_rules_median_cpu_ms": round(CPU_MS[id(fhs)], 2),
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
    out.update(layouts_report(lcfg, args.holdout, extra))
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
