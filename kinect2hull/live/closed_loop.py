"""The closed loop in simulation: camera -> live hulls -> sliding controller -> arm.

Simulated time runs in 10 ms controller cycles (JACO's 100 Hz). Every 1/fps s the
synthetic camera renders the scene at that time — the table, the objects (one pushed
along its path) and the arm itself at the *current* q — with the Kinect noise model;
the live stages (self-filter at that q, tracked plane, incremental hulls) turn it into
a hull set that becomes the controller's obstacle set `latency_s` later (the pipeline's
frame -> published latency, modelled as a constant so runs are deterministic). The
scripted operator of `sim.replay` follows the contours of the objects of the first hull
set; the controller (sliding by default) filters its twist against the latest hull set
and the table.

Safety is judged against the ground truth, not the hulls: at every cycle the arm's
capsules are tested against the convex hulls of the true object meshes at that time
(the box exactly; the bottle's hull holds it, so this errs toward more penetrations)
and against the table top. Published sets are also checked for hulls of the arm
itself (`arm_phantoms`).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import ConfigError, DataError
from .incremental import IncrementalState
from .pipeline import LiveConfig, PrepareState, prepare, segment
from .scene import LiveScene, LiveSceneConfig
from .sources import Frame

log = logging.getLogger("kinect2hull")

CLOSED_FINGERS_RAD = (1.51, 2.0)  # URDF upper limits: the closed hand of robots.jaco_hand
PENETRATION_TOL_M = 1e-4  # deeper than 0.1 mm counts (GJK/EPA noise is far below)


@dataclass(frozen=True)
class ClosedLoopConfig:
    """Closed-loop settings. Times in seconds."""

    controller: str = "sliding"
    """"sliding", "spring-damper" or "servo" (see kinect2hull.control)."""
    fps: float = 30.0
    """Camera frame rate (simulated time)."""
    latency_s: float = 0.1
    """Frame -> hulls usable by the controller (the p99 the pipeline must meet)."""
    max_time_s: float | None = None
    """Stop the run after this much simulated time (None: the script's budget)."""
    phases: str = "full"
    """Script phases: "full" or "first" (the first contour only)."""
    scene: LiveSceneConfig = field(
        default_factory=lambda: LiveSceneConfig(fingers_rad=CLOSED_FINGERS_RAD)
    )
    """The scene; the drawn hand is closed, as the controller's model."""


@dataclass
class ClosedLoopRun:
    """Per-cycle records and the run's figures (see `metrics`)."""

    rows: list[dict]
    metrics: dict
    hull_snapshots: list[tuple[float, list]]  # (t, hulls) at some published sets
    true_footprints: dict
    live_sets: list[tuple[float, float, list]] = field(default_factory=list)
    """Every published hull set: (time it became live, its frame's stamp, hulls); row
    key "hull_set" is the index of the set live at that cycle."""
    model: Any = None
    """The robot model the controller ran (the closed hand's capsules)."""


def _truth_hullset(scene: LiveScene, t: float):
    from ..collision import HullSet

    verts = [np.asarray(m.vertices) for m in scene.object_meshes(t)]
    return HullSet.from_vertices(verts, [o.name for o in scene.scene.objects])


def _truth_boxes(scene: LiveScene, t: float) -> np.ndarray:
    """(m, 2, 3) [min; max] of the true objects at time t (world, metres)."""
    return np.array([m.bounds for m in scene.object_meshes(t)])


def run_closed_loop(
    cfg: ClosedLoopConfig, live_cfg: LiveConfig, seed: int = 0, progress=None
) -> ClosedLoopRun:
    """Run the closed loop (see the module doc)."""
    try:
        from ..collision import HullSet, query
        from ..control import ControlInputs, Environment, controller, make_params
        from ..robots.dh import ee_pose, forward_kinematics
        from ..sim.replay import (
            ReplayConfig,
            _Progress,
            build_script,
            demo_model,
            operator_twist,
            scene_planes,
        )
    except ImportError as exc:  # the replay module is shared with the offline demo
        raise ConfigError(f"closed loop: the replay module lacks {exc.name}") from None
    from .run import phantom_ids
    from .selffilter import RobotInView

    rcfg = ReplayConfig()
    model = demo_model(rcfg)
    view = RobotInView(model, "jaco")  # self-filter: the closed hand's geometry
    scene = LiveScene(cfg.scene, robot=view)
    rng = np.random.default_rng(seed)
    dt = rcfg.dt_s
    planes = scene_planes(rcfg)
    # first frame with the arm at home: the operator plans on the hulls it gives
    q = model.configuration("home")
    ps, ss = PrepareState(), IncrementalState()

    def frame_hulls(k: int, t: float, q_now: np.ndarray):
        nonlocal ps, ss
        r = scene.render(t, q_now, rng)
        fr = Frame(k, t, t, r.depth_raw, r.camera, None, q_now.copy())
        prep, ps = prepare(fr, view, ps, live_cfg)
        res, ss = segment(prep, ss, live_cfg)
        return res

    first = frame_hulls(0, 0.0, q)
    if not first.hulls:
        raise DataError("closed loop: the first frame gave no hull")
    script = build_script(model, first.hulls, phases=cfg.phases, cfg=rcfg)
    if not script.phases:
        raise DataError("closed loop: the operator found nothing to follow")
    q = np.array(script.q_start, dtype=np.float64)
    ctl = controller(cfg.controller)
    params = make_params(cfg.controller, model)
    state = ctl.initial_state(params, q)
    op = rcfg.operator
    tool = np.asarray(rcfg.tool.point_m, dtype=np.float64)
    budget = sum(p.nominal_s * op.timeout_factor for p in script.phases)
    t_max = budget if cfg.max_time_s is None else min(budget, cfg.max_time_s)
    env = Environment(hullset=HullSet.from_hulls(first.hulls), planes=planes)
    hull_t = 0.0
    pending: list[tuple[float, object]] = []
    prog = _Progress()
    rows: list[dict] = []
    snaps: list[tuple[float, list]] = [(0.0, first.hulls)]
    live_sets: list[tuple[float, float, list]] = [(0.0, first.stamp_s, first.hulls)]
    k_frame, n_steps, t = 1, 0, 0.0
    events: list[dict] = []

    def count_phantoms(res) -> int:
        ids = phantom_ids(res.hulls, view, res.q, _truth_boxes(scene, res.stamp_s))
        if ids and len(events) < 20:
            events.append({"t_s": round(res.stamp_s, 3), "ids": ids})
        return len(ids)

    phantoms = count_phantoms(first)
    published = 1
    completed: list[str] = []
    k = model.capsule_links.shape[0]
    excl = planes[0].exclude_links
    table_links = np.array([lnk not in excl for lnk in model.capsule_links])
    truth = _truth_hullset(scene, 0.0)
    while prog.index < len(script.phases) and t < t_max:
        if t + 1e-9 >= k_frame / cfg.fps:
            pending.append((t + cfg.latency_s, frame_hulls(k_frame, t, q)))
            k_frame += 1
            truth = _truth_hullset(scene, t)
        while pending and pending[0][0] <= t + 1e-9:
            _, res = pending.pop(0)
            env = Environment(hullset=HullSet.from_hulls(res.hulls), planes=planes)
            hull_t = res.stamp_s
            live_sets.append((t, res.stamp_s, res.hulls))
            phantoms += count_phantoms(res)
            published += 1
            if published % 30 == 0:
                snaps.append((t, res.hulls))
        phase = script.phases[prog.index]
        pose = ee_pose(model, q)
        twist, done = operator_twist(phase, pose, op, prog, tool)
        if done or t - prog.t_start > phase.nominal_s * op.timeout_factor:
            completed.append(phase.name if done else f"{phase.name} (timed out)")
            prog = _Progress(index=prog.index + 1, t_start=t)
            continue
        out, state = ctl.step(params, state, ControlInputs(q, twist, env))
        frames = forward_kinematics(model, q)
        sel = frames[model.geometry_links[: 2 * k]]
        caps = ((sel[:, :3, :3] @ model.geometry_local_m[: 2 * k, :, None])[:, :, 0]
                + sel[:, :3, 3]).reshape(k, 2, 3)  # fmt: skip
        d_true = query(truth, caps, model.capsule_radii_m, None, None, 0.3).distance
        d_obj = float(d_true.min()) if d_true.size else math.inf
        zlow = caps[:, :, 2].min(axis=1) - model.capsule_radii_m
        d_table = float(zlow[table_links].min()) if table_links.any() else math.inf
        p_tool = pose[:3, :3] @ tool + pose[:3, 3]
        rows.append({"t": t, "q": q.copy(), "tool": p_tool, "d_true_m": d_obj,
                     "d_table_m": d_table, "d_published_m": float(out.min_distance_m),
                     "hull_age_s": t - hull_t, "phase": prog.index,
                     "status": out.status,
                     "hull_set": len(live_sets) - 1})  # fmt: skip
        q = q + out.qdot * dt
        n_steps += 1
        t = round(n_steps * dt, 9)
        if progress is not None and n_steps % 100 == 0:
            progress(t, t_max)
    d_true = np.array([r["d_true_m"] for r in rows]) if rows else np.zeros(0)
    d_tab = np.array([r["d_table_m"] for r in rows]) if rows else np.zeros(0)
    pen_obj = int(np.count_nonzero(d_true < -PENETRATION_TOL_M))
    pen_tab = int(np.count_nonzero(d_tab < -PENETRATION_TOL_M))
    metrics = {
        "controller": cfg.controller,
        "simulated_s": round(t, 3),
        "cycles": n_steps,
        "frames": k_frame,
        "published_sets": published,
        "latency_s": cfg.latency_s,
        "closed_loop_penetrations": pen_obj + pen_tab,
        "object_penetration_cycles": pen_obj,
        "table_penetration_cycles": pen_tab,
        "min_true_clearance_m": round(float(d_true.min()), 5) if len(d_true) else None,
        "min_table_clearance_m": round(float(d_tab.min()), 5) if len(d_tab) else None,
        "arm_phantoms": phantoms,
        "arm_phantom_events": events,
        "phases": completed,
        "phases_planned": [p.name for p in script.phases],
        "moving_object": cfg.scene.moving_object if scene.moving is not None else None,
        "moved_m": np.round(scene.displacement(t), 4).tolist(),
        "arm_geometry": scene.arm_geometry,
    }
    foot = {
        "start": [np.asarray(m.vertices)[:, :2] for m in scene.object_meshes(0.0)],
        "end": [np.asarray(m.vertices)[:, :2] for m in scene.object_meshes(t)],
    }
    return ClosedLoopRun(rows, metrics, snaps, foot, live_sets, model)
