"""Figures of one contour-demo replay (`sim.replay.Run`): safety, contour, completion.

Keys (metrics.json per controller, see also `kinect2hull.replay_stage`):
- penetrations / penetrations_hulls / penetrations_table: entries into d < 0 (robot
  capsules vs hulls and table / hulls only / table only); penetration_cycles.
- start_clearance_m: the arm's clearance at t = 0 (a start condition, not controller
  behaviour); min_clearance_m over the whole run (hulls and table),
  min_clearance_hulls_m, min_clearance_per_link_m.
- contour_error_median/rms/max_m: at the tool point, while in hull contact during
  contour phases with the tool point beside a face (`SIDE_NORMAL_Z`): (signed
  distance tool point ↔ nearest hull) − (clearance + tool radius); the median is of
  |error|.
- contours_attempted / contours_completed (a contour is completed when every arc of
  it that the script follows was completed); fraction_of_contour_followed: tool path
  followed / reachable contour length (Script.reachable_m, every contour, followed
  or not).
- status: "completed" | "stopped at contact" | "stalled" | "abandoned (...)" |
  "timed out" (first phase that was not completed); completion_time_s (None unless
  completed).
- tangential_speed_retention, oscillation_per_s, time_sliding_s, stall_time_s,
  joint_limit_margin_rad, min_singular_value, duration_s, path_length_m, phases.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..robots import RobotModel

#: The contour error counts cycles whose tool point is beside a face: the normal from
#: the nearest hull to the tool point within 30° of horizontal (|n_z| < sin 30°). Over a
#: top (lifting over an obstruction) the tool point is not following the contour.
SIDE_NORMAL_Z = 0.5


def _tangential(v: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """v (3,) minus its components in the span of `normals` (c, 3)."""
    if len(normals) == 0:
        return v
    u, s, _ = np.linalg.svd(normals.T, full_matrices=False)
    basis = u[:, s > 1e-6 * max(s.max(), 1e-12)]
    return v - basis @ (basis.T @ v)


def _entries(mask: np.ndarray) -> int:
    return int(np.sum(mask[1:] & ~mask[:-1]) + (1 if mask.size and mask[0] else 0))


def contour_summary(run_: Any, script: Any | None) -> dict[str, Any]:
    """contours_attempted/completed and fraction_of_contour_followed of a run."""
    cont = [p for p in run_.phases if p.kind == "contour"]
    names = list(dict.fromkeys(p.contour or p.name for p in cont))
    done = [
        n for n in names if all(p.completed for p in cont if (p.contour or p.name) == n)
    ]
    followed = sum(
        p.arc_m * min(1.0, p.travelled_m / p.length_m) if p.length_m > 0 else 0.0
        for p in cont
    )
    # every reachable contour counts, also one the script could not approach at all
    reachable = (
        sum(script.reachable_m.values())
        if script is not None and script.reachable_m
        else sum(p.arc_m for p in cont)
    )
    return {
        "contours_attempted": len(names),
        "contours_completed": len(done),
        "fraction_of_contour_followed": followed / reachable if reachable > 0 else None,
        "contour_followed_m": round(followed, 4),
        "contour_reachable_m": round(reachable, 4),
    }


def metrics(
    run_: Any,
    model: RobotModel,
    clearance_m: float,
    cfg: Any = None,
    script: Any | None = None,
) -> dict[str, Any]:
    """The replay's figures (module doc). cfg: the sim.replay.ReplayConfig used."""
    if cfg is None:
        from .replay import ReplayConfig

        cfg = ReplayConfig()
    dt = cfg.dt_s
    d = run_.min_all_m
    dh = run_.min_hull_m
    band = clearance_m + cfg.contact_band_m
    contact = d < band
    pen = d < 0
    t_cmd, t_exe = 0.0, 0.0
    for i in np.flatnonzero(contact):
        nrm = run_.contact_normals[i]
        t_cmd += float(np.linalg.norm(_tangential(run_.twist_cmd[i, :3], nrm)))
        t_exe += float(np.linalg.norm(_tangential(run_.twist_exec[i, :3], nrm)))
    retention = t_exe / t_cmd if t_cmd > 0 else None
    # oscillation: sign changes of ḋ (deadband 2 mm/s) per second in contact
    ddot = np.diff(d) / dt if d.size > 1 else np.zeros(0)
    in_c = contact[1:] & contact[:-1]
    sig = np.sign(np.where(np.abs(ddot) > 0.002, ddot, 0.0))[in_c]
    sig = sig[sig != 0]
    changes = int(np.sum(sig[1:] != sig[:-1])) if sig.size > 1 else 0
    t_contact = float(contact.sum() * dt)
    # contour error at the tool point: hull contact during contour phases
    kinds = np.array([p.kind for p in script.phases]) if script is not None else None
    in_contour = (
        kinds[run_.phase] == "contour"
        if kinds is not None and len(run_.phase)
        else np.zeros(len(d), dtype=bool)
    )
    touching = in_contour & (dh < band)
    if len(run_.tool_normal_z) == len(d):  # beside a face, not over a top
        touching &= np.abs(run_.tool_normal_z) < SIDE_NORMAL_Z
    if len(run_.tool_hull_m) == len(d):
        err = (run_.tool_hull_m - clearance_m - run_.tool_radius_m)[touching]
        err = err[np.isfinite(err)]
    else:
        err = np.zeros(0)
    lo, hi = model.lower_rad, model.upper_rad
    fin = np.isfinite(lo) | np.isfinite(hi)
    if fin.any() and len(run_.q):
        margin = np.minimum(run_.q[:, fin] - lo[fin], hi[fin] - run_.q[:, fin])
        jl_margin = float(margin.min())
    else:
        jl_margin = None
    all_done = all(p.completed for p in run_.phases)
    first_bad = next((p for p in run_.phases if not p.completed), None)
    link_names = model.link_names
    link_min = (
        run_.link_min_m.min(axis=0)
        if len(run_.link_min_m)
        else np.full(len(link_names), np.inf)
    )
    speed_cmd = np.linalg.norm(run_.twist_cmd[:, :3], axis=1)
    speed_exe = np.linalg.norm(run_.twist_exec[:, :3], axis=1)
    stalled = (speed_cmd > 0.01) & (speed_exe < 0.1 * speed_cmd)
    out = {
        "status": "completed" if all_done else first_bad.status,
        "penetrations": _entries(pen),
        "penetrations_hulls": _entries(dh < 0),
        "penetrations_table": _entries((d < 0) & (dh >= 0)),
        "penetration_cycles": int(pen.sum()),
        "start_clearance_m": float(d[0]) if d.size else None,
        "min_clearance_m": float(d.min()) if d.size else None,
        "min_clearance_hulls_m": float(dh.min()) if d.size else None,
        "min_clearance_per_link_m": {
            link_names[i]: (float(v) if np.isfinite(v) else None)
            for i, v in enumerate(link_min)
        },
        "tangential_speed_retention": retention,
        "completion_time_s": float(run_.t_s[-1] + dt)
        if all_done and len(run_.t_s)
        else None,
        "completed": all_done,
        **contour_summary(run_, script),
        "contours": sum(1 for p in run_.phases if p.kind == "contour"),
        "phases": [
            {
                "name": p.name,
                "completed": p.completed,
                "status": p.status,
                "duration_s": round(p.t_end_s - p.t_start_s, 3),
            }
            for p in run_.phases
        ],
        "oscillation_per_s": changes / t_contact if t_contact > 0 else 0.0,
        "time_sliding_s": t_contact,
        "tool_radius_m": run_.tool_radius_m,
        "contour_error_median_m": float(np.median(np.abs(err))) if err.size else None,
        "contour_error_rms_m": float(np.sqrt(np.mean(err**2))) if err.size else None,
        "contour_error_max_m": float(np.abs(err).max()) if err.size else None,
        "contour_contact_s": float(touching.sum() * dt),
        "joint_limit_margin_rad": jl_margin,
        "min_singular_value": float(run_.sigma_min.min()) if d.size else None,
        "stall_time_s": float(stalled.sum() * dt),
        "duration_s": float(len(run_.t_s) * dt),
        "path_length_m": float(np.linalg.norm(np.diff(run_.ee, axis=0), axis=1).sum()),
        "active_constraint_cycles": dict(sorted(run_.active_counts.items())),
    }
    return out
