"""`kinect2hull evaluate HULLS... --scene scene.json [--points objects.ply]`."""

from __future__ import annotations

import json
import time
from pathlib import Path

import click
import numpy as np

from ..errors import ConfigError
from ..evaluate import EvalConfig, evaluate_hulls, evaluate_points
from ..exchange.hulls_json import read_hulls
from . import emit, main, opts_of

_DEF = EvalConfig()


def _runtime_s(hulls_path: Path) -> dict:
    """Stage timings from the manifest.json next to HULLS, when there is one."""
    man = hulls_path.parent / "manifest.json"
    try:
        doc = json.loads(man.read_text(encoding="utf-8"))
        return {s["name"]: round(float(s["seconds"]), 4) for s in doc.get("stages", [])}
    except (OSError, ValueError, KeyError, TypeError):
        return {}


@main.command("evaluate")
@click.argument(
    "hulls", nargs=-1, required=True, type=click.Path(dir_okay=False, path_type=Path)
)
@click.option(
    "--scene",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="Ground truth scene.json (synthetic scenes).",
)
@click.option(
    "--points",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="Observed object points (objects.ply, world frame) for real frames.",
)
@click.option(
    "--margin-m",
    type=float,
    default=_DEF.margin_m,
    show_default=True,
    help="Plane tolerance of the 'with margin' coverage.",
)
@click.option(
    "--surface-samples",
    type=int,
    default=_DEF.n_surface_samples,
    show_default=True,
    help="True-surface samples per object.",
)
@click.option(
    "--volume-samples",
    type=int,
    default=_DEF.n_volume_samples,
    show_default=True,
    help="Monte-Carlo samples per object for union volume.",
)
@click.pass_context
def evaluate_cmd(ctx, hulls, scene, points, margin_m, surface_samples, volume_samples):
    """Coverage, excess volume, phantom hulls and parts of hull sets HULLS (hulls.json).

    With --scene: against the exact ground-truth meshes. With --points: the fraction of
    observed object points inside the hulls (real frames without ground truth).
    """
    if scene is None and points is None:
        raise ConfigError("evaluate: give --scene scene.json and/or --points objects.ply")
    cfg = EvalConfig(
        n_surface_samples=surface_samples,
        n_volume_samples=volume_samples,
        margin_m=margin_m,
    )
    truth = None
    if scene is not None:
        from ..exchange.scene_json import read_ground_truth

        truth, view, plane = read_ground_truth(scene)
    pts = None
    if points is not None:
        from ..exchange.clouds import read_cloud

        raw = read_cloud(points).points
        pts = raw[np.all(np.isfinite(raw), axis=1)]
    seed = opts_of(ctx).seed
    results, lines = [], []
    for hp in hulls:
        hs, doc = read_hulls(hp)
        t0 = time.perf_counter()
        res: dict = {
            "hulls": str(hp),
            "method": doc.get("method"),
            "n_hulls": len(hs),
            "runtime_s": _runtime_s(hp),
        }
        if truth is not None:
            res.update(
                evaluate_hulls(
                    hs,
                    truth,
                    np.random.default_rng(seed),
                    cfg,
                    view=view,
                    support_plane=plane,
                )
            )
        if pts is not None:
            res["observed"] = evaluate_points(hs, pts, margin_m)
        res["evaluate_s"] = round(time.perf_counter() - t0, 3)
        results.append(res)
        lines.append(_table(res))
    emit(ctx, results if len(results) > 1 else results[0], "\n".join(lines))


def _table(r: dict) -> str:
    out = [
        f"{r['hulls']}  ({r.get('method') or '?'}, {r['n_hulls']} hulls"
        + (
            f", segment {r['runtime_s']['segment']:.3f} s"
            if "segment" in r["runtime_s"]
            else ""
        )
        + ")"
    ]
    if "objects" in r:
        out.append(
            f"  {'object':<16}{'parts':>6}{'coverage':>10}{'+margin':>9}"
            f"{'recall':>9}{'excess vol':>14}{'seen-free':>10}{'cut mm':>8}"
        )
        for o in r["objects"]:
            cut = o.get("cut_error_m")
            out.append(
                f"  {o['name']:<16}{o['parts']:>6}{o['coverage'] * 100:>9.2f}%"
                f"{o['coverage_margin'] * 100:>8.2f}%"
                f"{o.get('volume_recall', 0.0) * 100:>8.2f}%{o['excess_volume']:>8.3f}"
                f" ±{o['excess_volume_se']:.3f}"
                f"{o.get('seen_free_volume', 0.0):>10.3f}"
                + (f"{cut * 1000:>8.1f}" if cut is not None else f"{'-':>8}")
            )
        out.append(
            f"  phantom hulls: {r['phantom_hulls']}"
            + (f" ({', '.join(r['phantom_ids'])})" if r["phantom_ids"] else "")
            + (
                f"; deepest hull vertex under the support: "
                f"{r['support_penetration_m'] * 1000:.1f} mm"
                if "support_penetration_m" in r
                else ""
            )
        )
    if "observed" in r:
        o = r["observed"]
        out.append(
            f"  observed points inside hulls: {o['points_inside'] * 100:.2f}% "
            f"(within {o['margin_m']} m: {o['points_inside_margin'] * 100:.2f}%) "
            f"of {o['points']}"
        )
    return "\n".join(out)
