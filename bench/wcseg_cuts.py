"""Benchmark of wcseg's multi-part cuts: where the cut lies, with and without the
refinements of the cut, on generated tabletops. Settings: "off" (every point the label
of its nearest sample), "los" (the line-of-sight refinement `wcseg_refine.refine_cut`),
"on" (that plus the crease snap `wcseg_refine.snap_to_creases`,
SegmentConfig.snap_creases, off by default).

For every two-part object (L, touching boxes, standing and leaning pairs) of the
random layouts (seeds as bench/segment.py) and the named ones, two figures per setting:

- visible_cut_m: the segmentation alone. Each visible point of a filtered object
  cloud gets its true part (nearest surface sample of the scene's part meshes); each
  wcseg part maps to the true part holding most of its points; the 95th percentile
  distance of the mislabelled points from the other part's surface (evaluate.cut_error's
  definition on the visible points). Objects the filter split so that a cloud holds
  one true part, and clouds wcseg leaves in one part, are counted apart ("no_cut";
  "missed" counts the clouds left in one part though both true parts hold >= 10 % of
  their points).
- hull_cut_m: `evaluate_hulls`' cut_error_m after completion (the whole true surface,
  hidden side included, each sample to the hull it lies deepest in), as in
  bench/segment.py --layouts-only.

    OMP_NUM_THREADS=1 .venv/bin/python bench/wcseg_cuts.py --json
"""

from __future__ import annotations

import argparse
import functools
import json
import os
import sys
import tempfile
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402
from scipy.spatial import cKDTree  # noqa: E402

import kinect2hull.segment as seg  # noqa: E402
from kinect2hull import pipeline, wcseg  # noqa: E402
from kinect2hull.evaluate import (  # noqa: E402
    EvalConfig,
    evaluate_hulls,
    surface_samples,
)
from kinect2hull.exchange.scene_json import read_ground_truth  # noqa: E402
from kinect2hull.synth import SynthConfig  # noqa: E402


def _bench_segment():
    """bench/segment.py as a module (its layout loader, ground truth and seeds)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        "bench_segment", ROOT / "bench" / "segment.py"
    )
    mod = importlib.util.module_from_spec(spec)
    sys.modules["bench_segment"] = mod
    spec.loader.exec_module(mod)
    return mod


bench_segment = _bench_segment()
SETTINGS = ("off", "los", "on")


MISSED = -1.0
"""`visible_cut` of a cloud left in one part though both true parts are in it."""


def visible_cut(points, truth_pts, truth_part, labels) -> float | None:
    """p95 distance (m) of mislabelled visible points from the other true part; None
    when the cloud holds (nearly) one true part, or is left in one part (`MISSED`
    when both true parts hold >= 10 % of its points)."""
    _, nn = cKDTree(truth_pts).query(points, workers=1)
    part = truth_part[nn]
    counts = np.bincount(part, minlength=2)
    if labels.max() == 0 and counts.min() >= 0.1 * len(points):
        return MISSED
    if labels.max() == 0 or counts.min() < 10:
        return None
    to_part = {c: np.bincount(part[labels == c], minlength=2).argmax()
               for c in np.unique(labels)}  # fmt: skip
    wrong = np.array([to_part[c] for c in labels]) != part
    if not wrong.any():
        return 0.0
    dist = np.zeros(len(points))
    for k in (0, 1):
        sel = wrong & (part == k)
        if sel.any():
            dist[sel] = cKDTree(truth_pts[truth_part != k]).query(points[sel])[0]
    return float(np.percentile(dist[wrong], 95))


def layout_rows(layout: str, seed: int, tmp: Path) -> list[dict]:
    folder = tmp / f"{layout}-{seed}"
    pipeline.run_synth(folder, SynthConfig(), seed, 1, layout=layout)
    truth, view, support = read_ground_truth(folder / "scene.json")
    objs, cam, depth, plane = bench_segment.load(folder)
    cfg = seg.SegmentConfig()
    free = wcseg.free_space_image(depth, cfg.free_space_erode_px)
    samp = [surface_samples(t, 30000, np.random.default_rng(7)) for t in truth]
    owner = np.concatenate([np.full(len(s), i) for i, (s, _) in enumerate(samp)])
    tree = cKDTree(np.vstack([s for s, _ in samp]))
    rows = {t.name: {"layout": layout, "seed": seed, "name": t.name, "kind": t.kind}
            for t in truth if t.parts}  # fmt: skip
    for key in SETTINGS:
        kw = {"refine": key != "off"}
        cfg = seg.SegmentConfig(snap_creases=key == "on")
        for o in objs:
            if len(o.points_world) < cfg.min_segment_points:
                continue
            ti = int(np.bincount(owner[tree.query(o.points_world)[1]]).argmax())
            if truth[ti].name not in rows:
                continue
            res = wcseg.wcseg(o.points_world, cam, free, cfg.los_params(),
                              np.random.default_rng(0), **kw)  # fmt: skip
            e = visible_cut(o.points_world, *samp[ti], res.labels)
            rows[truth[ti].name].setdefault(f"visible_cut_{key}", []).append(e)
        orig = seg.wcseg
        seg.wcseg = functools.partial(wcseg.wcseg, **kw)
        try:
            hulls = seg.decompose_objects(objs, cam, depth, plane, cfg,
                                          np.random.default_rng(0))  # fmt: skip
        finally:
            seg.wcseg = orig
        r = evaluate_hulls(hulls, truth, np.random.default_rng(0),
                           EvalConfig(n_volume_samples=20000, n_recall_samples=2000),
                           view=view, support_plane=support)  # fmt: skip
        for row in r["objects"]:
            if row["name"] in rows:
                rows[row["name"]][f"hull_cut_{key}"] = row.get("cut_error_m")
    out = []
    for row in rows.values():
        for key in SETTINGS:  # the worst cloud's figure when the filter split it
            v = [x for x in row.pop(f"visible_cut_{key}", []) if x is not None]
            row[f"visible_cut_{key}"] = (
                MISSED if MISSED in v else round(max(v), 4) if v else None
            )
        out.append(row)
    return out


def summary(rows: list[dict]) -> dict:
    def stats(vals):
        missed = sum(x == MISSED for x in vals)
        v = [x for x in vals if x is not None and x != MISSED]
        if not v:
            return {"n": 0, "no_cut": len(vals), "missed": missed}
        return {"n": len(v), "median_m": round(float(np.median(v)), 4),
                "p90_m": round(float(np.percentile(v, 90)), 4),
                "within_1cm": int(sum(x <= 0.01 for x in v)),
                "no_cut": len(vals) - len(v), "missed": missed}  # fmt: skip

    out = {}
    for kind in sorted({r["kind"] for r in rows}) + ["all"]:
        sel = [r for r in rows if kind in ("all", r["kind"])]
        keys = [f"{m}_{k}" for m in ("visible_cut", "hull_cut") for k in SETTINGS]
        out[kind] = {key: stats([r[key] for r in sel]) for key in keys}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print JSON only")
    ap.add_argument("--rows", action="store_true", help="also every object's figures")
    ap.add_argument(
        "--seeds", default=None, help="random seeds, e.g. 1,2 (default: 1-24)"
    )
    args = ap.parse_args()
    seeds = (
        [int(x) for x in args.seeds.split(",")] if args.seeds else bench_segment.DEV_SEEDS
    )
    jobs = [("random", s) for s in seeds]
    jobs += [(n, 0) for n in ("l-endon", "touching-boxes")]
    with tempfile.TemporaryDirectory() as td:
        rows = [r for lay, s in jobs for r in layout_rows(lay, s, Path(td))]
    rep = {"seeds": list(seeds), "named": ["l-endon", "touching-boxes"],
           "per_kind": summary(rows)}  # fmt: skip
    if args.rows:
        rep["rows"] = rows
    print(json.dumps(rep, indent=2, sort_keys=True))


if __name__ == "__main__":
    main()
