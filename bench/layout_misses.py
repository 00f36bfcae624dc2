"""Where the hulls of generated layouts miss their objects.

    OMP_NUM_THREADS=1 .venv/bin/python bench/layout_misses.py --seeds 301-316 \
        [--named] [--set KEY=VAL ...] [--filter-set KEY=VAL ...] [--below 0.99] [--json]

Each layout goes synth -> filter -> segment -> evaluate as in bench/segment.py, with
SegmentConfig fields from --set and FilterConfig fields from --filter-set. For every
object under --below full-surface coverage it says where the uncovered true surface
lies: 20000 seeded surface samples, split by height (lowest fifth, middle, top fifth
of the object), by side (front: within 45 deg of the horizontal direction to the
camera, back: beyond 135 deg, side: between) and by how far outside the nearest hull
they are (median, max). Also the summary keys of bench/segment.py for the random
seeds (seen_free_total included; the floor is only measured by bench/segment.py).
A diagnosis tool: it is how the causes in the issue notes were found (a bottle's back
under its shoulder, surface the outlier filter dropped).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402
from segment import (  # noqa: E402
    NAMED,
    config_from_pairs,
    evaluate_layout,
    load,
    parse_seeds,
    summarise,
)

from kinect2hull import pipeline  # noqa: E402
from kinect2hull.config import FilterConfig  # noqa: E402
from kinect2hull.errors import DataError  # noqa: E402
from kinect2hull.evaluate import INSIDE_TOL_M  # noqa: E402
from kinect2hull.exchange.scene_json import read_ground_truth  # noqa: E402
from kinect2hull.hullops import inside_any  # noqa: E402
from kinect2hull.segment import SegmentConfig, decompose_objects  # noqa: E402
from kinect2hull.synth import SynthConfig  # noqa: E402


def where(t, hulls, eye: np.ndarray, up: np.ndarray, d0: float) -> dict:
    """The uncovered share of true object t's surface and where it lies."""
    import trimesh

    mesh = trimesh.Trimesh(t.vertices, t.faces, process=False)
    s, _ = trimesh.sample.sample_surface(mesh, 20000, seed=0)
    miss = s[~inside_any(hulls, s, tol_m=INSIDE_TOL_M)] if hulls else s
    out = {"uncovered": round(len(miss) / len(s), 4)}
    if len(miss) == 0:
        return out
    th = t.vertices @ up + d0
    h = (miss @ up + d0 - th.min()) / max(float(np.ptp(th)), 1e-9)
    flat = lambda v: v - np.outer(v @ up, up)  # noqa: E731  (horizontal part)
    to_cam = flat((eye - t.vertices.mean(axis=0))[None, :])[0]
    rel = flat(miss - t.vertices.mean(axis=0))
    cos = (
        rel
        @ to_cam
        / np.maximum(np.linalg.norm(rel, axis=1) * np.linalg.norm(to_cam), 1e-12)
    )
    out_m = np.full(len(miss), np.inf)
    for hh in hulls:
        out_m = np.minimum(
            out_m, (miss @ hh.planes[:, :3].T + hh.planes[:, 3]).max(axis=1)
        )
    c45 = float(np.cos(np.radians(45)))
    share = lambda m: round(float(np.mean(m)), 2)  # noqa: E731
    out.update(
        {
            "height_low_mid_top": [
                share(h < 0.2),
                share((h >= 0.2) & (h < 0.8)),
                share(h >= 0.8),
            ],
            "front_side_back": [
                share(cos > c45),
                share(np.abs(cos) <= c45),
                share(cos < -c45),
            ],
            "outside_median_mm": round(1e3 * float(np.median(out_m)), 1),
            "outside_max_mm": round(1e3 * float(out_m.max()), 1),
        }
    )
    return out


def frame(layout: str, seed: int, scfg, fcfg, tmp: Path, below: float) -> dict:
    folder = tmp / f"{layout}-{seed}"
    pipeline.run_synth(folder, SynthConfig(), seed, 1, layout=layout)
    truth, view, plane = read_ground_truth(folder / "scene.json")
    try:
        objs, cam, depth, support = load(folder, fcfg)
    except DataError as exc:  # nothing left after filtering: every object missed
        print(f"{layout} {seed}: {exc}", file=sys.stderr)
        objs = []
    hulls = (
        decompose_objects(objs, cam, depth, support, scfg, np.random.default_rng(0))
        if objs
        else []
    )
    rep = evaluate_layout(hulls, truth, view, plane)
    up = np.asarray(plane[:3], np.float64) if plane is not None else np.array([0, 0, 1.0])
    d0 = float(plane[3]) if plane is not None else 0.0
    for row in rep["objects"]:
        if row["coverage"] < below:
            t = next(o for o in truth if o.name == row["name"])
            row["misses"] = where(t, hulls, np.asarray(view.eye, np.float64), up, d0)
    return {
        "layout": layout,
        "seed": seed,
        "phantoms": rep["phantom_hulls"],
        "penetration_m": rep["support_penetration_m"],
        "ms": None,
        "objects": rep["objects"],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", required=True, help="random layout seeds, e.g. 301-316")
    ap.add_argument("--named", action="store_true", help="also the named layouts")
    ap.add_argument(
        "--set", nargs="*", default=[], metavar="KEY=VAL", help="SegmentConfig fields"
    )
    ap.add_argument(
        "--filter-set",
        nargs="*",
        default=[],
        metavar="KEY=VAL",
        help="FilterConfig fields",
    )
    ap.add_argument("--below", type=float, default=0.99, help="coverage to explain")
    ap.add_argument("--json", action="store_true", help="print JSON only")
    args = ap.parse_args()
    try:
        seeds = parse_seeds(args.seeds)
    except ValueError:
        raise SystemExit(
            f"--seeds: expected seeds like 301-316 or 5,9,12, got {args.seeds!r}"
        ) from None
    scfg = config_from_pairs(SegmentConfig, args.set, "--set")
    fcfg = config_from_pairs(FilterConfig, args.filter_set, "--filter-set")
    with tempfile.TemporaryDirectory() as td:
        jobs = [("random", s) for s in seeds] + (
            [(n, 0) for n in NAMED] if args.named else []
        )
        frames = [frame(lay, s, scfg, fcfg, Path(td), args.below) for lay, s in jobs]
    rand = [f for f in frames if f["layout"] == "random"]
    summary = summarise(rand)
    for key in (
        "per_kind",
        "ms_median",
        "seen_free_floor_median",
        "seen_free_floor_total",
    ):
        summary.pop(key, None)  # not measured here (bench/segment.py has them)
    below = [
        {
            "layout": f["layout"],
            "seed": f["seed"],
            "name": o["name"],
            "kind": o["kind"],
            "coverage": o["coverage"],
            "coverage_1cm": o["coverage_margin"],
            "hulls": len(o["hull_ids"]),
            **o["misses"],
        }
        for f in frames
        for o in f["objects"]
        if "misses" in o
    ]
    if args.json:
        print(json.dumps({"summary": summary, "below": below}, indent=2))
        return
    print(json.dumps(summary))
    for b in below:
        print(
            f"{b['layout']} {b['seed']} {b['name']} ({b['kind']}): coverage"
            f" {b['coverage']:.3f} (1 cm: {b['coverage_1cm']:.3f}), {b['hulls']} hulls;"
            f" misses by height low/mid/top {b.get('height_low_mid_top')},"
            f" front/side/back {b.get('front_side_back')}, outside by"
            f" {b.get('outside_median_mm')} mm median, {b.get('outside_max_mm')} max"
        )


if __name__ == "__main__":
    main()
