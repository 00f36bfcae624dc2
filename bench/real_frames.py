"""Real and synthetic room frames: support choice, planes, objects, seen-free hull volume.

    OMP_NUM_THREADS=1 python bench/real_frames.py --json [--repeats 3] [--preview DIR]
        [--dining-seeds 14-20]

Frames: every real frame shipped (data/sample_scans: TUM desk, PCL milk/bottles;
data/real_frames: two pose-less NYU dining-room frames, two more TUM desk frames) and
the synthetic pose-less rooms of `kinect2hull.rooms` (corridor, corridor with a ceiling,
dining room with a table and chairs, a 3 m wall), plus a static 3-frame sequence of the
dining room (same camera, independent noise).

Per frame (in-process, imports excluded, default configuration, seed 0):
- support_kind / support_normal: the plane chosen as support (normal in the camera's
  optical frame) and `support_ok`: its normal within 20 deg of the true up (the pose
  where one exists, else the hand label `expect.json` / the renderer's truth), its
  offset within 10 cm of the labelled one (`support_offset_err_m`) and its kind the
  expected one where a label says so;
- planes: planar obstacles written to hulls.json; objects, hulls: counts;
  small_far_objects: objects under 300 points farther than 2 m that are not isolated
  (another object within 10 cm);
- seen_free_fraction: hull volume in front of the measured depth by more than the
  noise band (3 sigma_z(z) + q(z)) over the total hull volume (Monte-Carlo, 3000
  samples per hull, seeded); hull_volume_m3 and seen_free_volume_m3 (their
  product) beside it: a change that removes hidden-space volume raises the share
  with the same seen-free volume;
- points_inside: own object points inside the hulls (plane tolerance 1e-9 m), and
  points_inside_margin (1 cm);
- ms, cpu_ms: median wall and process (CPU) time of filter + segment over --repeats
  runs (after one untimed run of the first frame, which compiles the numba kernels;
  on a shared machine cpu_ms is the steadier figure);
- ms_fixed_rules, cpu_ms_fixed_rules: the same frame, same run, segmented with the
  rules before this issue's seen-free work (`free_space_carving=False`, so neither
  carved completion nor `thin_split`): the "today's figure" the time target compares
  against (`--no-peer` skips it). `--no-thin-split` measures the carved completion
  without `thin_split` (and so without trimming): the other end of the trade-off
  between the time target and the seen-free one.

`--dining-seeds A-B` adds the dining room rendered with those noise seeds
(`synth_dining_seed_<s>`, outside the static sequence) and summarises their
seen-free shares (`dining_seeds_seen_free`: mean, max, frames above 0.05): the
seen-free share of one rendering moves by +-0.01 with the noise alone, so a change
judged on the three static frames alone can be luck. `--thin-split sample_seed=K`
draws another realisation of the thin split's Monte-Carlo samples: the per-frame
figures move with it too (PCL milk/bottles 0.043-0.055 over seeds 0-4).

`--perturb` runs every frame a second time with its camera and points moved by
`PERTURB_M` (1e-12 m) and reports per frame `perturbed` (hulls, volume_rel_change,
seen_free_fraction) and over the frames `perturbation` (frames_changed: hull count
or volume moved by more than 1e-4; the median and max relative volume change; the
largest seen-free change): how far the pipeline moves for a change nothing could
measure (a live stream, a pose through a quaternion round trip).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

REAL = [
    ROOT / "data/sample_scans/tum_fr2_desk",
    *sorted((ROOT / "data/real_frames").glob("tum_fr2_desk_*")),
    ROOT / "data/sample_scans/pcl_milk_bottles",
    ROOT / "data/real_frames/nyu_dining_2",
    ROOT / "data/real_frames/nyu_dining_4",
]
ROOM_FRAMES = ["nyu_dining_2", "nyu_dining_4"]  # real room frames (max_objects_room)
SYNTH = ["synth_corridor", "synth_corridor_ceiling", "synth_dining", "synth_wall"]
STATIC_SEQ = [("synth_dining_static", s) for s in (11, 12, 13)]


def _frame_from_room(name: str, seed: int):
    """An in-memory pose-less Cloud of a rendered room, and its true up (camera)."""
    from kinect2hull.ingest import cloud_from_depth
    from kinect2hull.rooms import render_room

    r = render_room(name, seed=seed)
    cloud = cloud_from_depth(r.depth_raw, r.pose_less_camera, r.color)
    return cloud, r.up_camera, r.support_kind, r.camera2world[2, 3] - r.support_height_m


def _load_real(folder: Path):
    from kinect2hull.config import IngestConfig
    from kinect2hull.pipeline import load_frame, resolve_frame

    cloud = load_frame(resolve_frame(folder), IngestConfig())
    c2w = cloud.camera.camera2world
    exp = folder / "expect.json"
    if not np.allclose(c2w, np.eye(4)):
        return cloud, c2w[:3, :3].T @ np.array([0.0, 0.0, 1.0]), None, None
    if exp.is_file():
        e = json.loads(exp.read_text())
        n = np.asarray(e["support_normal_camera"], dtype=np.float64)
        return cloud, n / np.linalg.norm(n), e.get("support_kind"), e["support_offset_m"]
    return cloud, None, None, None


def seen_free_fraction(hulls, cloud, rng, n_per_hull: int = 3000) -> float:
    """Share of the hull volume lying in space the camera saw empty (see docstring)."""
    from kinect2hull.constants import KINECT_V1_BASELINE_M, KINECT_V1_DISPARITY_SUBPIXEL
    from kinect2hull.evaluate import sample_in_hull
    from kinect2hull.noise import axial_sigma_m
    from kinect2hull.transforms import invert_transform, transform_points

    cam, depth = cloud.camera, cloud.depth_m
    if depth is None or not hulls:
        return 0.0
    w2c = invert_transform(cam.camera2world)
    q_k = 1.0 / (KINECT_V1_DISPARITY_SUBPIXEL * KINECT_V1_BASELINE_M * cam.fx)
    tot = free = 0.0
    for h in hulls:
        x = sample_in_hull(h, n_per_hull, rng)
        if len(x) == 0:
            continue
        pc = transform_points(w2c, x)
        z = pc[:, 2]
        ok = z > 1e-3
        u = np.round(pc[:, 0] / np.where(ok, z, 1) * cam.fx + cam.cx).astype(np.int64)
        v = np.round(pc[:, 1] / np.where(ok, z, 1) * cam.fy + cam.cy).astype(np.int64)
        ok &= (u >= 0) & (u < cam.width) & (v >= 0) & (v < cam.height)
        dm = np.zeros(len(x))
        dm[ok] = depth[v[ok], u[ok]]
        band = 3.0 * axial_sigma_m(z) + z * z * q_k
        is_free = ok & (dm > 0) & (dm > z + band)
        tot += h.volume_m3
        free += h.volume_m3 * float(is_free.mean())
    return free / tot if tot > 0 else 0.0


def _small_far(cloud, objects) -> int:
    from scipy.spatial import cKDTree

    centre = cloud.camera.center_world
    trees = [cKDTree(cloud.points_world[o]) for o in objects]
    n = 0
    for i, o in enumerate(objects):
        p = cloud.points_world[o]
        if len(o) >= 300 or np.median(np.linalg.norm(p - centre, axis=1)) <= 2.0:
            continue
        near = any(
            j != i and np.isfinite(t.query(p, k=1, distance_upper_bound=0.1)[0]).any()
            for j, t in enumerate(trees)
        )
        n += bool(near)
    return n


FIXED_RULES = {"free_space_carving": False, "thin_split": False}
"""The segmentation before the seen-free work: the peer timed beside each frame."""
MEASURED: dict = {}
"""SegmentConfig fields of the measured pipeline (`--no-thin-split`: carving alone)."""


def _time(cloud, fcfg, scfg, repeats: int):
    """(wall s list, cpu s list, filter result, objects, decomposition) of filter +
    segment over `repeats` runs."""
    from kinect2hull.filters import filter_cloud
    from kinect2hull.pipeline import _segment

    ts, cpu = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        res = filter_cloud(cloud, fcfg, np.random.default_rng(0))
        objs, dec = _segment(cloud, res.objects, res.support_plane, scfg, 0)
        ts.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return ts, cpu, res, objs, dec


PERTURB_M = 1e-12
"""`--perturb`: how far (m) the camera and every point are moved along world x: a
change no sensor or pose estimate resolves (a pose through a quaternion round trip
moves by 1e-13 - 1e-10)."""


def perturbed(cloud, shift_m: float = PERTURB_M):
    """The same frame with its camera pose and points moved by `shift_m` along x."""
    import dataclasses

    c2w = cloud.camera.camera2world.copy()
    c2w[0, 3] += shift_m
    cam = dataclasses.replace(cloud.camera, camera2world=c2w)
    pts = cloud.points_world + np.array([shift_m, 0.0, 0.0])
    return dataclasses.replace(cloud, camera=cam, points_world=pts)


def _perturbation(cloud, fcfg, scfg, hulls) -> dict:
    """How far the hulls move when the frame is `perturbed`: hull count, total
    volume (relative change), seen-free share."""
    moved = perturbed(cloud)
    *_, dec = _time(moved, fcfg, scfg, 1)
    v0 = float(sum(h.volume_m3 for h in hulls))
    v1 = float(sum(h.volume_m3 for h in dec.hulls))
    sf = seen_free_fraction(dec.hulls, moved, np.random.default_rng(0))
    return {
        "hulls": len(dec.hulls),
        "volume_rel_change": float(f"{abs(v1 / v0 - 1.0) if v0 > 0 else 0.0:.3g}"),
        "seen_free_fraction": round(sf, 4),
    }


def _perturb_summary(frames: dict) -> dict:
    """Over the frames run with `--perturb` (empty without it)."""
    rows = [(v, v["perturbed"]) for v in frames.values() if "perturbed" in v]
    if not rows:
        return {}
    rel = [p["volume_rel_change"] for _, p in rows]
    return {
        "perturbation": {
            "shift_m": PERTURB_M,
            "n": len(rows),
            "frames_changed": int(
                sum(p["hulls"] != v["hulls"] or p["volume_rel_change"] > 1e-4
                    for v, p in rows)
            ),  # fmt: skip
            "volume_rel_change_median": float(f"{np.median(rel):.3g}"),
            "volume_rel_change_max": float(f"{np.max(rel):.3g}"),
            "seen_free_abs_change_max": round(
                max(abs(p["seen_free_fraction"] - v["seen_free_fraction"])
                    for v, p in rows), 4,
            ),  # fmt: skip
        }
    }


def run_frame(
    cloud,
    up_cam,
    expect_kind,
    expect_d,
    repeats: int,
    preview: Path | None,
    peer: bool = True,
    perturb: bool = False,
):
    from kinect2hull.config import FilterConfig
    from kinect2hull.evaluate import evaluate_points
    from kinect2hull.segment import SegmentConfig

    fcfg = FilterConfig()
    ts, cpu, res, objs, dec = _time(cloud, fcfg, SegmentConfig(**MEASURED), repeats)
    ts0 = cpu0 = None
    if peer:
        ts0, cpu0, *_ = _time(cloud, fcfg, SegmentConfig(**FIXED_RULES), repeats)
    rot = cloud.camera.camera2world[:3, :3]
    planes = list(getattr(res, "planes", ()) or ())
    sup = res.support_plane
    normal_cam = None if sup is None else rot.T @ np.asarray(sup[:3])
    kind = getattr(res, "support_kind", None) or ("support" if sup is not None else None)
    ok = None
    if up_cam is not None:
        ok = normal_cam is not None and bool(
            float(normal_cam @ up_cam) >= np.cos(np.deg2rad(20.0))
        )
        if ok and expect_kind and kind not in ("support", expect_kind):
            ok = False
    d_err = None
    if expect_d is not None and sup is not None:
        d_cam = float(sup[3] + np.asarray(sup[:3]) @ cloud.camera.camera2world[:3, 3])
        d_err = round(abs(d_cam - expect_d), 3)
        ok = bool(ok and d_err <= 0.1)
    pts = np.concatenate([o.points_world for o in objs])
    ev = evaluate_points(dec.hulls, pts)
    sf = seen_free_fraction(dec.hulls, cloud, np.random.default_rng(0))
    vol = float(sum(h.volume_m3 for h in dec.hulls))
    out = {
        "support_kind": kind,
        "support_normal": None
        if normal_cam is None
        else np.round(normal_cam, 3).tolist(),
        "support_ok": ok,
        "support_offset_err_m": d_err,
        "expected_kind": expect_kind,
        "planes": len(planes),
        "plane_kinds": sorted(p.kind for p in planes),
        "objects": len(res.objects),
        "hulls": len(dec.hulls),
        "small_far_objects": _small_far(cloud, res.objects),
        "seen_free_fraction": round(sf, 4),
        "hull_volume_m3": round(vol, 5),
        "seen_free_volume_m3": round(sf * vol, 5),
        "points_inside": ev["points_inside"],
        "points_inside_margin": ev["points_inside_margin"],
        "warnings": list(getattr(res, "warnings", ()) or ()),
        "ms": round(1e3 * float(np.median(ts)), 1),
        "cpu_ms": round(1e3 * float(np.median(cpu)), 1),
        "ms_fixed_rules": None if ts0 is None else round(1e3 * float(np.median(ts0)), 1),
        "cpu_ms_fixed_rules": (
            None if cpu0 is None else round(1e3 * float(np.median(cpu0)), 1)
        ),
    }
    if perturb:
        out["perturbed"] = _perturbation(
            cloud, fcfg, SegmentConfig(**MEASURED), dec.hulls
        )
    if preview is not None:
        from kinect2hull.exchange.preview import write_preview

        labels = None
        if cloud.depth_m is not None:
            labels = dec.label_image(objs, cloud.camera.width, cloud.camera.height)
        kw = {"planes": planes} if planes else {}
        write_preview(preview, cloud.depth_m, labels, pts, dec.hulls, **kw)
    return out


def _set_thin_split(spec: str) -> None:
    """Make `spec` ("key=val,...", ThinSplitParams fields) the parameters the segment
    stage's thin split uses in this process (it takes the defaults of
    `thin_split.split_object`; SegmentConfig has no field for them)."""
    import dataclasses

    from kinect2hull import thin_split
    from kinect2hull.errors import ConfigError

    fields = {f.name: f for f in dataclasses.fields(thin_split.ThinSplitParams)}
    kw: dict = {}
    for item in spec.split(","):
        key, _, val = item.partition("=")
        if key not in fields:
            raise SystemExit(f"--thin-split: unknown field {key!r}")
        cur = getattr(thin_split.ThinSplitParams(), key)
        try:
            kw[key] = val == "True" if isinstance(cur, bool) else type(cur)(val)
        except ValueError:
            raise SystemExit(
                f"--thin-split: {key}: expected {type(cur).__name__}, got {val!r}"
            ) from None
    try:
        params = thin_split.ThinSplitParams(**kw)
    except ConfigError as exc:
        raise SystemExit(f"--thin-split: {exc}") from None
    d = list(thin_split.split_object.__defaults__)
    d[0] = params
    thin_split.split_object.__defaults__ = tuple(d)


def _peer_summary(ok: list[dict]) -> dict:
    """Medians of the fixed-rules peer and the ratio of the medians (the time
    target: median_cpu_ratio <= 1)."""
    peer = [v for v in ok if v.get("cpu_ms_fixed_rules") is not None]
    if not peer:
        return {}
    cpu = float(np.median([v["cpu_ms"] for v in peer]))
    cpu0 = float(np.median([v["cpu_ms_fixed_rules"] for v in peer]))
    return {
        "median_ms_fixed_rules": round(
            float(np.median([v["ms_fixed_rules"] for v in peer])), 1
        ),
        "median_cpu_ms_fixed_rules": round(cpu0, 1),
        "median_cpu_ratio": round(cpu / cpu0, 3) if cpu0 > 0 else None,
    }


def _seed_range(spec: str) -> list[int]:
    """Seeds of "A-B" (inclusive) or "A" (bench/segment's grammar); [] for "";
    ValueError naming the value."""
    if not spec:
        return []
    sys.path.insert(0, str(ROOT / "bench"))
    from segment import parse_seeds

    try:
        return parse_seeds(spec)
    except ValueError:
        raise ValueError(f"expected A-B (integers, 0 <= A <= B), got {spec!r}") from None


def _seed_summary(frames: dict) -> dict:
    """Seen-free share over the extra dining renderings (empty without them)."""
    sf = [
        v["seen_free_fraction"]
        for k, v in frames.items()
        if k.startswith("synth_dining_seed_") and "error" not in v
    ]
    if not sf:
        return {}
    return {
        "dining_seeds_seen_free": {
            "mean": round(float(np.mean(sf)), 4),
            "max": round(float(np.max(sf)), 4),
            "above_0.05": int(sum(x > 0.05 for x in sf)),
            "n": len(sf),
        }
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print JSON only")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--only", default=None, help="comma-separated frame names")
    ap.add_argument("--preview", type=Path, default=None, help="write DIR/<frame>.png")
    ap.add_argument(
        "--no-peer", action="store_true", help="skip the fixed-rules timing peer"
    )
    ap.add_argument(
        "--thin-split",
        default="",
        metavar="KEY=VAL,...",
        help="ThinSplitParams fields for this run (e.g. hull_cut=False,trim=False: "
        "the plane cuts alone, as before thin_trim)",
    )
    ap.add_argument(
        "--no-thin-split",
        action="store_true",
        help="measure carving without thin_split (the time / seen-free trade-off)",
    )
    ap.add_argument(
        "--dining-seeds",
        default="",
        metavar="A-B",
        help="also run the dining room with noise seeds A..B (synth_dining_seed_<s>)",
    )
    ap.add_argument(
        "--perturb",
        action="store_true",
        help=f"also run each frame moved by {PERTURB_M:g} m (camera and points) and "
        "report how far its hulls move (perturbed, perturbation)",
    )
    args = ap.parse_args()
    try:
        seeds = _seed_range(args.dining_seeds)
    except ValueError as exc:
        ap.error(f"--dining-seeds: {exc}")
    only = set(args.only.split(",")) if args.only else None
    if args.thin_split:
        _set_thin_split(args.thin_split)
    if args.no_thin_split:
        MEASURED["thin_split"] = False

    jobs = [(f.name, lambda f=f: _load_real(f)) for f in REAL]
    jobs += [(n, lambda n=n: _frame_from_room(n, 0)) for n in SYNTH]
    jobs += [
        (f"{n}_{s}", lambda s=s: _frame_from_room("synth_dining", s))
        for n, s in STATIC_SEQ
    ]
    jobs += [
        (f"synth_dining_seed_{s}", lambda s=s: _frame_from_room("synth_dining", s))
        for s in seeds
    ]
    frames = {}
    warm = False  # the first frame run compiles numba kernels: not part of its time
    for name, load in jobs:
        if only and name not in only:
            continue
        cloud, up, kind, d_exp = load()
        pv = None if args.preview is None else args.preview / f"{name}.png"
        if pv is not None:
            pv.parent.mkdir(parents=True, exist_ok=True)
        try:
            if not warm:
                run_frame(cloud, up, kind, d_exp, 1, None, not args.no_peer)
                warm = True
            frames[name] = run_frame(
                cloud, up, kind, d_exp, args.repeats, pv, not args.no_peer, args.perturb
            )
        except Exception as exc:  # a failed frame is a result too
            frames[name] = {"error": f"{type(exc).__name__}: {exc}"}
        if not args.json:
            print(name, json.dumps(frames[name]), file=sys.stderr)
    ok = [v for v in frames.values() if "error" not in v]
    seq = [
        v
        for k, v in frames.items()
        if k.startswith("synth_dining_static") and "error" not in v
    ]
    doc = {
        "frames": frames,
        "worst_seen_free_fraction": max(
            (v["seen_free_fraction"] for v in ok), default=None
        ),
        "max_objects_room": max(
            (
                frames[k]["objects"]
                for k in ROOM_FRAMES
                if k in frames and "error" not in frames[k]
            ),
            default=None,
        ),
        "support_ok_all": all(v["support_ok"] is not False for v in ok),
        "static_sequence_consistent": len({(v["planes"], v["objects"]) for v in seq})
        <= 1,
        "median_ms": round(float(np.median([v["ms"] for v in ok])), 1) if ok else None,
        "median_cpu_ms": (
            round(float(np.median([v["cpu_ms"] for v in ok])), 1) if ok else None
        ),
        **_peer_summary(ok),
        **_seed_summary(frames),
        **_perturb_summary(frames),
        "thin_split": "off" if args.no_thin_split else (args.thin_split or "default"),
    }
    print(json.dumps(doc, indent=1))


if __name__ == "__main__":
    main()
