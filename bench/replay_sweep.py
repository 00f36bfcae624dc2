"""Contour-demo replay on many random tabletops: synth -> scan-to-hulls -> replay.

For each layout seed: `kinect2hull --seed S synth --layout random` (objects 0.35-0.75 m
from the JACO base), `scan-to-hulls` with the demo recipe's filter settings, then the
replay of every controller on the hulls (in process, `replay_stage.replay_runs`).
Penetrations are counted against the hulls and the table (the replay's own check) and
against the exact meshes of scene.json (`sim.mesh_check`), with the arm's capsules.

    OMP_NUM_THREADS=1 .venv/bin/python bench/replay_sweep.py --json [--layouts N]
        [--holdout] [--work DIR] [--png] [--workers N] [--collect] [--reuse]

Seeds 100..100+N-1 are the development set; `--holdout` runs seeds 900..904 instead
(kept aside: run only at the end). Prints one stderr line per layout and, with --json,
the summary: {"layouts", "sliding": {"followed_min", "followed_median",
"penetrations_hulls", "penetrations_exact", "penetrations_table",
"start_clearance_min_m", "contour_error_median_m", ...}, "spring-damper": {...},
"servo": {...}, "time_ratio_sliding_over_spring_median", "rows": [...]}.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from kinect2hull.errors import DataError  # noqa: E402
from kinect2hull.exchange.hulls_json import planes_from_doc, read_hulls  # noqa: E402
from kinect2hull.exchange.scene_json import read_scene  # noqa: E402
from kinect2hull.replay_stage import replay_runs  # noqa: E402
from kinect2hull.sim import replay as sim  # noqa: E402
from kinect2hull.sim.mesh_check import (  # noqa: E402
    capsule_mesh_clearance,
    penetration_events,
)
from kinect2hull.sim.replay_script import OperatorConfig  # noqa: E402

CONTROLLERS = ("sliding", "spring-damper", "servo")
DEV_SEED0 = 100
HOLDOUT_SEEDS = (900, 901, 902, 903, 904)
EXACT_EVERY = 4
SCAN_OPTS = [
    "--support-up",
    "0,0,1",
    "--workspace-min-m",
    "-0.9,-0.9,-0.05",
    "--workspace-max-m",
    "0.9,0.9,1.2",
    "--no-preview",
]


def _say(text: str) -> None:
    sys.stderr.write(text + "\n")
    sys.stderr.flush()


def _k2h(*args: str) -> None:
    cmd = [sys.executable, "-m", "kinect2hull", *args]
    env = dict(os.environ, OMP_NUM_THREADS="1")
    res = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=ROOT)
    if res.returncode != 0:
        raise RuntimeError(f"{' '.join(args[:3])}: {res.stderr.strip()[-300:]}")


def one_layout(seed: int, work: Path, png: bool, reuse: bool = False) -> dict:
    d = work / f"seed{seed}"
    t0 = time.perf_counter()
    row: dict = {"seed": seed}
    if reuse and (d / "hulls" / "hulls.json").is_file():
        row["hulls_reused"] = True  # the scan and hulls of an earlier sweep
    else:
        _k2h("--seed", str(seed), "synth", "-o", str(d / "scan"), "--layout", "random")
        _k2h("scan-to-hulls", str(d / "scan"), "-o", str(d / "hulls"), *SCAN_OPTS)
    try:
        hulls, meta = read_hulls(d / "hulls" / "hulls.json")
    except DataError as exc:  # an inconsistent hull from the scan: say so, repair
        row["hulls_repaired"] = str(exc)[-160:]
        hulls, meta = read_hulls(d / "hulls" / "hulls.json", repair=True)
    planes = planes_from_doc(meta, "hulls.json")
    truth, _ = read_scene(d / "scan" / "scene.json")
    meshes = [(o.vertices, o.faces) for o in truth]
    t_scan = time.perf_counter() - t0
    row.update(
        objects_true=len(truth),
        objects_seen=len({h.object for h in hulls}),
        scan_s=round(t_scan, 1),
    )
    try:
        script, runs, mets = replay_runs(hulls, CONTROLLERS, planes=planes)
    except Exception as exc:  # a layout the replay refuses: recorded, sweep goes on
        row["error"] = str(exc)
        return row
    model = sim.demo_model()
    row["skipped"] = list(script.skipped)
    row["skipped_arc_m"] = round(sum(s["arc_m"] for s in script.skipped), 3)
    row["contours_planned"] = len(script.contours)
    row["contours"] = list(script.contours)
    row["reachable_m"] = {k: round(v, 3) for k, v in script.reachable_m.items()}
    # objects IK can reach somewhere whose contour the script does not follow at all
    # (a reachable stretch shorter than the script's shortest followable arc, e.g. one
    # sample at a footprint corner, is not a contour to follow)
    min_arc = OperatorConfig().min_arc_m
    row["objects_skipped_though_reachable"] = sum(
        1
        for name, length in script.reachable_m.items()
        if name != "all" and length >= min_arc and name not in script.contours
    )
    row["objects_wholly_skipped"] = sum(
        1
        for s in script.skipped
        if s["reason"].startswith("whole contour") and s["contour"] != "all"
    )
    for name, run in runs.items():
        m = mets[name]
        # exact meshes every EXACT_EVERY-th cycle (the arm moves < 3 mm in between)
        exact = capsule_mesh_clearance(model, run.q[::EXACT_EVERY], meshes)
        row[name] = {
            "status": m["status"],
            "followed": m["fraction_of_contour_followed"],
            "followed_m": m["contour_followed_m"],
            "reachable_m": m["contour_reachable_m"],
            "contours": f"{m['contours_completed']}/{m['contours_attempted']}",
            "penetrations_hulls": m["penetrations_hulls"],
            "penetrations_table": m["penetrations_table"],
            "penetrations_exact": penetration_events(exact),
            "min_clearance_exact_m": float(exact.min()) if len(exact) else None,
            "start_clearance_m": m["start_clearance_m"],
            "min_clearance_m": m["min_clearance_m"],
            "contour_error_median_m": m["contour_error_median_m"],
            "contour_contact_s": m["contour_contact_s"],
            "completion_time_s": m["completion_time_s"],
            "duration_s": m["duration_s"],
            "wall_s": m["wall_time_s"],
        }
    ts, td = (row[c]["completion_time_s"] for c in ("sliding", "spring-damper"))
    row["time_ratio_sliding_over_spring"] = ts / td if ts and td else None
    if png:
        from kinect2hull.exchange.replay_plots import write_replay_png

        write_replay_png(d / "replay.png", hulls, runs, 0.02)
    row["wall_s"] = round(time.perf_counter() - t0, 1)
    return row


def _agg(rows: list[dict], name: str) -> dict:
    ok = [r[name] for r in rows if name in r]
    fol = [x["followed"] for x in ok if x["followed"] is not None]
    err = [
        x["contour_error_median_m"] for x in ok if x["contour_error_median_m"] is not None
    ]
    sc = [x["start_clearance_m"] for x in ok if x["start_clearance_m"] is not None]
    ex = [
        x["min_clearance_exact_m"] for x in ok if x["min_clearance_exact_m"] is not None
    ]
    return {
        "followed_min": min(fol) if fol else None,
        "followed_median": float(np.median(fol)) if fol else None,
        "penetrations_hulls": sum(x["penetrations_hulls"] for x in ok),
        "penetrations_exact": sum(x["penetrations_exact"] for x in ok),
        "penetrations_table": sum(x["penetrations_table"] for x in ok),
        "start_clearance_min_m": min(sc) if sc else None,
        "contour_error_median_m": float(np.median(err)) if err else None,
        "min_clearance_exact_m": min(ex) if ex else None,
        "completed_layouts": sum(1 for x in ok if x["status"] == "completed"),
        "status_counts": {
            s: sum(1 for x in ok if x["status"] == s)
            for s in sorted({x["status"] for x in ok})
        },
    }


def _layout_row(seed: int, work: Path, png: bool, reuse: bool = False) -> dict:
    """One layout's row (errors recorded, never raised); saved as seed<N>/row.json
    so an interrupted sweep keeps what it measured (`--collect`)."""
    try:
        row = one_layout(seed, work, png, reuse)
    except Exception as exc:  # one bad layout never ends the sweep
        row = {"seed": seed, "error": f"{type(exc).__name__}: {exc}"[:300]}
    (work / f"seed{seed}").mkdir(parents=True, exist_ok=True)
    (work / f"seed{seed}" / "row.json").write_text(json.dumps(row, default=str))
    return row


def _line(row: dict) -> str:
    if "sliding" not in row:
        return f"seed {row['seed']}: ERROR {row.get('error')}"
    s = row["sliding"]
    return (
        f"seed {row['seed']}: {row['objects_seen']}/{row['objects_true']} objects, "
        f"skipped {row['skipped_arc_m']:.2f} m; sliding {s['status']} "
        f"followed {s['followed']:.3f} pen h/x/t {s['penetrations_hulls']}/"
        f"{s['penetrations_exact']}/{s['penetrations_table']} start "
        f"{s['start_clearance_m']:.3f} err {s['contour_error_median_m']} "
        f"ratio {row['time_ratio_sliding_over_spring']} ({row.get('wall_s')} s)"
    )


def summarise(rows: list[dict]) -> dict:
    ratios = [
        r["time_ratio_sliding_over_spring"]
        for r in rows
        if r.get("time_ratio_sliding_over_spring")
    ]
    return {
        "layouts": len(rows),
        "layouts_failed": sum(1 for r in rows if "error" in r),
        "seeds": [r["seed"] for r in rows],
        **{name: _agg(rows, name) for name in CONTROLLERS},
        "time_ratio_sliding_over_spring_median": float(np.median(ratios))
        if ratios
        else None,
        "objects_wholly_skipped": sum(r.get("objects_wholly_skipped", 0) for r in rows),
        "objects_skipped_though_reachable": sum(
            r.get("objects_skipped_though_reachable", 0) for r in rows
        ),
        "rows": rows,
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print the JSON summary")
    ap.add_argument("--layouts", type=int, default=20, help="development layouts")
    ap.add_argument("--seed0", type=int, default=DEV_SEED0)
    ap.add_argument("--holdout", action="store_true", help="run the held-out seeds")
    ap.add_argument("--work", default=None, help="keep scans/hulls/pngs here")
    ap.add_argument("--png", action="store_true", help="write replay.png per layout")
    ap.add_argument("--workers", type=int, default=1, help="layouts run in parallel")
    ap.add_argument(
        "--collect", action="store_true", help="only summarise the rows saved in --work"
    )
    ap.add_argument(
        "--reuse",
        action="store_true",
        help="replay the hulls already in --work (no new synth/scan; compares the "
        "replay alone on fixed hulls)",
    )
    args = ap.parse_args()
    seeds = (
        list(HOLDOUT_SEEDS)
        if args.holdout
        else list(range(args.seed0, args.seed0 + args.layouts))
    )
    tmp = None
    if args.work:
        work = Path(args.work)
        work.mkdir(parents=True, exist_ok=True)
    else:
        tmp = tempfile.TemporaryDirectory()
        work = Path(tmp.name)
    if args.collect:
        rows = [
            json.loads((work / f"seed{s}" / "row.json").read_text())
            for s in seeds
            if (work / f"seed{s}" / "row.json").is_file()
        ]
    elif args.workers > 1:
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor

        ctx = mp.get_context("spawn")
        with ProcessPoolExecutor(args.workers, mp_context=ctx) as pool:
            futs = [
                pool.submit(_layout_row, s, work, args.png, args.reuse) for s in seeds
            ]
            rows = []
            for f in futs:
                rows.append(f.result())
                _say(_line(rows[-1]))
    else:
        rows = []
        for seed in seeds:
            rows.append(_layout_row(seed, work, args.png, args.reuse))
            _say(_line(rows[-1]))
    summary = summarise(rows)
    if args.json:
        sys.stdout.write(json.dumps(summary, indent=1, default=str) + "\n")
    if tmp is not None:
        tmp.cleanup()
    return 0


if __name__ == "__main__":
    sys.exit(main())
