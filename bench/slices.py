"""Top-down slices of one object's hulls on a generated layout: where they cover the
true object, where they reach into space the camera sees to be empty, and where the
true object is left uncovered.

    OMP_NUM_THREADS=1 .venv/bin/python bench/slices.py --layout random --seed 5 \\
        --object bottle_2 --out slices.png [--set corner_sweep=False ...] \\
        [--filter-set radius_min_neighbors=0 ...] [--slices 4] [--z-range LO HI]

--slices horizontal slices (4) from the table to the object's top (or over --z-range),
each a 160 x 160 grid over the object's and its hulls' footprint. Colours: green =
hull, not seen free; red = hull in seen-free space (the noise-free depth of scene.json
shows it empty, with the evaluation's band); black = true object outside every hull;
tan = other objects' hulls; grey = hidden; light blue = seen free; blue outline = the
true object; the magenta arrow points toward the camera. The title gives the object's
coverage, seen-free volume and excess volume (`kinect2hull evaluate`).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

import numpy as np  # noqa: E402
from segment import config_from_pairs, evaluate_layout, load  # noqa: E402

from kinect2hull import pipeline  # noqa: E402
from kinect2hull.config import FilterConfig  # noqa: E402
from kinect2hull.evaluate import (  # noqa: E402
    inside_any,
    occupancy,
    seen_free,
)
from kinect2hull.exchange.scene_json import read_ground_truth  # noqa: E402
from kinect2hull.segment import SegmentConfig, decompose_objects  # noqa: E402
from kinect2hull.synth import SynthConfig  # noqa: E402

N = 160
COLOURS = {
    "free": (0.85, 0.95, 1.0),
    "hidden": (0.6, 0.6, 0.6),
    "hull": (0.3, 0.8, 0.3),
    "hull_free": (1.0, 0.3, 0.3),
    "other": (0.8, 0.7, 0.3),
    "uncovered": (0.0, 0.0, 0.0),
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--layout", default="random")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--object", required=True, help="object name in scene.json")
    ap.add_argument("--out", type=Path, required=True, help="PNG to write")
    ap.add_argument("--set", nargs="*", default=[], metavar="KEY=VAL",
                    help="SegmentConfig fields")  # fmt: skip
    ap.add_argument("--filter-set", nargs="*", default=[], metavar="KEY=VAL",
                    help="FilterConfig fields")  # fmt: skip
    ap.add_argument("--slices", type=int, default=4, help="how many heights")
    ap.add_argument("--z-range", nargs=2, type=float, metavar=("LO", "HI"),
                    help="lowest and highest slice, world z")  # fmt: skip
    args = ap.parse_args()
    if args.slices < 1:
        ap.error("--slices: expected at least 1")
    cfg = config_from_pairs(SegmentConfig, args.set, "--set")
    fcfg = config_from_pairs(FilterConfig, args.filter_set, "--filter-set")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    with tempfile.TemporaryDirectory() as td:
        folder = Path(td) / "scan"
        try:
            pipeline.run_synth(folder, SynthConfig(), args.seed, 1, layout=args.layout)
        except ValueError as exc:  # an unknown layout
            raise SystemExit(f"--layout {args.layout}: {exc}") from None
        truth, view, plane = read_ground_truth(folder / "scene.json")
        objs, cam, depth, support = load(folder, fcfg)
    hulls = decompose_objects(objs, cam, depth, support, cfg, np.random.default_rng(0))
    rep = evaluate_layout(hulls, truth, view, plane)
    rows = {r["name"]: r for r in rep["objects"]}
    if args.object not in rows:
        raise SystemExit(f"--object {args.object}: not in the scene ({sorted(rows)})")
    row = rows[args.object]
    obj = next(t for t in truth if t.name == args.object)
    mine = [h for h in hulls if h.id in row["hull_ids"]]
    others = [h for h in hulls if h.id not in row["hull_ids"]]
    allv = np.vstack([h.vertices for h in mine] + [obj.vertices])
    lo, hi = allv.min(axis=0) - 0.02, allv.max(axis=0) + 0.02
    xs, ys = np.meshgrid(np.linspace(lo[0], hi[0], N), np.linspace(lo[1], hi[1], N))
    eye = np.asarray(view.eye, np.float64)
    toward = eye[:2] - (lo[:2] + hi[:2]) / 2
    toward /= max(float(np.linalg.norm(toward)), 1e-9)
    z0, z1 = args.z_range if args.z_range else (max(lo[2], 0.005), hi[2] - 0.01)
    fig, axes = plt.subplots(1, args.slices, figsize=(5 * args.slices, 5.2))
    axes = np.atleast_1d(axes)
    for ax, z in zip(axes, np.linspace(z0, z1, args.slices), strict=True):
        p = np.stack([xs.ravel(), ys.ravel(), np.full(xs.size, z)], axis=1)
        true = occupancy(obj, p)
        hin = inside_any(mine, p, tol_m=0.0)
        oth = inside_any(others, p, tol_m=0.0) if others else np.zeros(len(p), bool)
        free = seen_free(view, p, 3.0, 0.006)
        img = np.empty((len(p), 3))
        img[:] = COLOURS["hidden"]
        img[free] = COLOURS["free"]
        img[hin & ~free] = COLOURS["hull"]
        img[hin & free] = COLOURS["hull_free"]
        img[oth & ~hin] = COLOURS["other"]
        img[true & ~hin] = COLOURS["uncovered"]
        ext = (lo[0], hi[0], lo[1], hi[1])
        ax.imshow(img.reshape(N, N, 3), origin="lower", extent=ext)
        ax.contour(xs, ys, true.reshape(N, N).astype(float), [0.5], colors="b")
        c = (lo[:2] + hi[:2]) / 2
        ax.arrow(c[0], c[1], 0.05 * toward[0], 0.05 * toward[1], color="m", width=0.002)
        ax.set_title(f"z = {z:.3f} m")
        ax.set_xlabel("x (m)")
    axes[0].set_ylabel("y (m)")
    fig.suptitle(
        f"{args.layout} {args.seed} {args.object}: coverage {row['coverage']:.3f}, "
        f"seen-free {row.get('seen_free_volume', 0.0):.2f}, excess "
        f"{row['excess_volume']:.2f}  (green hull, red hull in seen-free space, black "
        "uncovered, tan other hulls, grey hidden, light free, magenta to the camera)"
    )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=70, bbox_inches="tight")
    print(args.out)


if __name__ == "__main__":
    main()
