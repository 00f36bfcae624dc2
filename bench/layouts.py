"""What the synth layouts look like in numbers: object kinds, counts, distances,
camera ring/elevation, and how much of each object other objects (or other parts of
itself) hide from the camera; plus the time to draw and to render a layout.

Occlusion of an object = fraction of the pixels it would cover if it stood alone
that another object covers in the full scene (exact depth, 160x120 at Kinect FOV).

    OMP_NUM_THREADS=1 .venv/bin/python bench/layouts.py --json [--n 50]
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

from kinect2hull.layouts import (  # noqa: E402
    NAMED_LAYOUTS,
    LayoutConfig,
    check_camera,
    named_layout,
    random_layout,
)
from kinect2hull.synth import (  # noqa: E402
    Scene,
    SynthConfig,
    render,
    scene_surfaces,
    true_hits,
)


def _ids(scene: Scene, cam) -> np.ndarray:
    meshes, obj_idx, _ = scene_surfaces(scene)
    _, ids = true_hits(meshes, cam)
    return np.append(obj_idx, -1)[ids]


def occlusion(layout) -> list[float]:
    """Per object: fraction of its stand-alone pixels hidden by the other objects."""
    cam = check_camera(layout.eye_m, layout.target_m, LayoutConfig())
    sc = layout.scene
    full = _ids(sc, cam)
    out = []
    for i, o in enumerate(sc.objects):
        alone = _ids(Scene([o], sc.table, sc.floor, structures=sc.structures), cam) == 0
        out.append(float(np.sum(alone & (full != i)) / max(np.sum(alone), 1)))
    return out


def self_occlusion(layout) -> list[float]:
    """Per multi-part object: fraction of each part's stand-alone pixels that the
    other part hides (the larger of the two)."""
    cam = check_camera(layout.eye_m, layout.target_m, LayoutConfig())
    out = []
    for o in layout.scene.objects:
        if not o.parts:
            continue
        _, ids = true_hits([p.mesh for p in o.parts], cam)
        fr = []
        for k, p in enumerate(o.parts):
            _, alone = true_hits([p.mesh], cam)
            seen = alone == 0
            fr.append(float(np.sum(seen & (ids != k)) / max(np.sum(seen), 1)))
        out.append(max(fr))
    return out


def _stats(v) -> dict:
    v = np.asarray(v, float)
    if v.size == 0:
        return {"n": 0}
    return {
        "n": int(v.size),
        "min": round(float(v.min()), 4),
        "median": round(float(np.median(v)), 4),
        "max": round(float(v.max()), 4),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--n", type=int, default=50, help="random layouts (seeds 0..n-1)")
    ap.add_argument("--json", action="store_true", help="print JSON only")
    args = ap.parse_args()
    t_draw, n_obj, kinds, occ, self_occ, rho, ring, elev, rng_m = ([] for _ in range(9))
    for seed in range(args.n):
        t0 = time.perf_counter()
        lay = random_layout(np.random.default_rng(seed))
        t_draw.append(time.perf_counter() - t0)
        objs = lay.scene.objects
        n_obj.append(len(objs))
        kinds += [o.kind for o in objs]
        occ += occlusion(lay)
        self_occ += self_occlusion(lay)
        eye, tgt = np.array(lay.eye_m), np.array(lay.target_m)
        ring.append(float(np.hypot(*(eye[:2] - tgt[:2]))))
        elev.append(float(np.degrees(np.arctan2(eye[2] - tgt[2], ring[-1]))))
        for o in objs:
            v = o.mesh.vertices
            rho.append(float(np.hypot(v[:, 0], v[:, 1]).mean()))
            rng_m.append(float(np.linalg.norm(v - eye, axis=1).max()))
    lay = random_layout(np.random.default_rng(0))
    cfg = SynthConfig(eye_m=lay.eye_m, target_m=lay.target_m)
    t0 = time.perf_counter()
    render(lay.scene, cfg, np.random.default_rng(0))
    t_render = time.perf_counter() - t0
    occ_a = np.asarray(occ)
    named = {}
    for name in NAMED_LAYOUTS:
        nl = named_layout(name)
        named[name] = {
            "objects": [o.name for o in nl.scene.objects],
            "occlusion": [round(x, 3) for x in occlusion(nl)],
            "self_occlusion": [round(x, 3) for x in self_occlusion(nl)],
        }
    out = {
        "random_layouts": args.n,
        "objects_per_layout": _stats(n_obj),
        "kinds": {k: kinds.count(k) for k in sorted(set(kinds))},
        "object_mean_distance_from_base_m": _stats(rho),
        "camera_ring_m": _stats(ring),
        "camera_elevation_deg": _stats(elev),
        "object_max_range_m": _stats(rng_m),
        "occlusion_by_other_objects": _stats(occ),
        "objects_occluded_over_10pct": round(float(np.mean(occ_a > 0.1)), 3),
        "objects_occluded_over_40pct": round(float(np.mean(occ_a > 0.4)), 3),
        "self_occlusion_multipart": _stats(self_occ),
        "draw_s_median": round(float(np.median(t_draw)), 4),
        "render_640x480_s": round(t_render, 3),
        "named": named,
    }
    if not args.json:
        sys.stderr.write("synth layouts benchmark\n")
    sys.stdout.write(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
