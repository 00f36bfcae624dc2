"""Contour-following replay: a scripted operator drives a simulated arm.

The thesis demo (seed ch. 2): the operator pushes the JACO's hand toward and along
the objects with a joystick; the sliding filter makes the hand trace the box, then
the bottle, then a complete contour around both, keeping a constant small distance
from their virtual contour. Here the operator is scripted from the objects found in
the hull set (`sim.replay_script`: reachable arcs checked by IK, approaches clear of
every obstacle), never from the scene's ground truth, so the same script runs on any
tabletop scan. Pure core: no files; `kinect2hull.replay_stage` reads and writes.

The operator (`sim.operator.operator_twist`) behaves like a person with a joystick
who sees the hand but does not know the exact geometry: it steers a *tool point* (the
fingertip centre of the closed hand, `ToolConfig`) along the contour, with a feedback
on its distance from the offset contour that presses a little into it, and heads
straight back when it is far from the contour. A phase that stops progressing is
abandoned with its reason and the script goes on. The world frame is the robot base
frame (z up, table top z = 0).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..collision import HullSet, query
from ..control import (
    ControlInputs,
    Environment,
    HalfSpace,
    controller,
    make_params,
    table,
)
from ..hulls import Hull
from ..robots import RobotModel, get_robot
from ..robots.dh import ee_pose, forward_kinematics
from ..robots.ik import (
    ReachConfig,
    hand_down_rotation,
    solve_ik,
    start_configuration,
)
from ..robots.jaco_hand import TOOL_POINT_M, hand_radius_about_axis, jaco_closed_hand
from .operator import Progress, finger_lobes, operator_twist
from .reach import plane_distances
from .replay_metrics import metrics
from .replay_script import (
    OperatorConfig,
    Phase,
    SceneObject,
    Script,
    closest_on_polygon,
    inset_polygon,
    perimeter,
    scene_objects,
)
from .replay_script import build_script as _build_script

__all__ = [
    "OperatorConfig",
    "Phase",
    "PhaseResult",
    "ReplayConfig",
    "Run",
    "SceneObject",
    "Script",
    "ToolConfig",
    "build_script",
    "closest_on_polygon",
    "demo_model",
    "evaluate_distances",
    "obstacle_planes",
    "scene_planes",
    "hand_down_rotation",
    "inset_polygon",
    "metrics",
    "operator_twist",
    "perimeter",
    "run",
    "scene_objects",
    "solve_ik",
    "start_configuration",
    "tool_radius",
]

HANDS = ("closed", "envelope")
#: Slower than this fraction of the operator's speed over give_up_s counts as stopped.
STOP_SPEED_FRACTION = 0.1
#: The replay's progress record (the name earlier versions used; `sim.operator`).
_Progress = Progress


@dataclass(frozen=True)
class ToolConfig:
    """The point the operator steers and its size."""

    point_m: tuple[float, float, float] = TOOL_POINT_M
    """Tool point in the flange frame (DH frame 6 = URDF end effector), metres: the
    fingertip centre of the closed hand (robots.jaco_hand)."""
    radius_m: float | None = None
    """The tool's radius seen from above (m); None: the hand's radius about the tool
    axis from its finger capsules (54 mm closed). Contour offset = clearance + this."""
    hand: str = "closed"
    """"closed": the hand's finger capsules of the closed hand (the demo's hand);
    "envelope": the model's capsules over every finger state (fingers may open)."""

    def __post_init__(self) -> None:
        if self.hand not in HANDS:
            raise ValueError(f"tool.hand: expected one of {HANDS}, got {self.hand!r}")
        if self.radius_m is not None and not self.radius_m >= 0:
            raise ValueError(f"tool.radius_m: must be >= 0, got {self.radius_m!r}")


@dataclass(frozen=True)
class ReplayConfig:
    """Replay settings."""

    dt_s: float = 0.01
    """JACO's 100 Hz velocity command period (s); also the controllers' Δt."""
    contact_band_m: float = 0.005
    """A cycle is "in contact" when the smallest distance is within clearance + this."""
    table_height_m: float = 0.0
    """Table top z (m) in the world (= robot base) frame."""
    stop_band_m: float = 0.02
    """An abandoned phase is "stopped at contact" when the arm spent its last
    give_up_s within clearance + this of an obstacle, (almost) not moving: the
    servo baseline's proximity threshold, where it scales the motion to zero."""
    operator: OperatorConfig = field(default_factory=OperatorConfig)
    tool: ToolConfig = field(default_factory=ToolConfig)
    reach: ReachConfig = field(default_factory=ReachConfig)
    """Reachability: tilt cone (default 25°), joint and singularity margins."""


def demo_model(cfg: ReplayConfig = ReplayConfig(), robot: str = "jaco") -> RobotModel:
    """The arm of the demo: the JACO with the closed hand (or its envelope)."""
    if robot != "jaco":
        raise ValueError(f"robot: the contour demo is for the JACO, got {robot!r}")
    return jaco_closed_hand() if cfg.tool.hand == "closed" else get_robot("jaco")


def tool_radius(model: RobotModel, cfg: ReplayConfig = ReplayConfig()) -> float:
    """The tool radius the contour offset uses (m)."""
    if cfg.tool.radius_m is not None:
        return float(cfg.tool.radius_m)
    return hand_radius_about_axis(model, np.asarray(cfg.tool.point_m))


def build_script(
    model: RobotModel,
    hulls: Sequence[Hull],
    op: OperatorConfig | None = None,
    phases: str = "full",
    cfg: ReplayConfig | None = None,
    clearance_m: float = 0.02,
    planes: Sequence[HalfSpace] = (),
) -> Script:
    """`replay_script.build_script` with the tool, reach and table of `cfg`; planes:
    the scan's planar obstacles besides the table (`obstacle_planes`)."""
    cfg = ReplayConfig() if cfg is None else cfg
    return _build_script(
        model,
        hulls,
        cfg.operator if op is None else op,
        phases,
        tool_local=np.asarray(cfg.tool.point_m),
        tool_radius_m=tool_radius(model, cfg),
        clearance_m=clearance_m,
        planes=scene_planes(cfg, planes),
        reach_cfg=cfg.reach,
    )


def scene_planes(cfg: ReplayConfig, planes: Sequence[HalfSpace] = ()) -> tuple:
    """The table of `cfg` plus the given planar obstacles."""
    return (table(cfg.table_height_m), *planes)


def obstacle_planes(planes: Sequence[Any]) -> tuple[HalfSpace, ...]:
    """`hulls.PlanarObstacle`s (hulls.json "planes": support, walls, ...) as solid
    half-spaces (n·x + d < 0 solid, the same convention); the arm's base and shoulder,
    mounted on the table, are never checked against them."""
    return tuple(
        HalfSpace(np.asarray(p.normal, float), float(p.offset), (0, 1), str(p.id))
        for p in planes
    )


@dataclass(frozen=True)
class PhaseResult:
    """One phase as it ran. status: "completed" | "stopped at contact" (abandoned with
    the arm held near an obstacle, not moving: the controller would not move it
    along) | "stalled" (not moving elsewhere) | "abandoned (...)" (moving, but its
    progress under abandon_m in abandon_s, e.g. circling) | "timed out" (3x its
    nominal duration) | "not started" (the time budget was used up).
    travelled_m: progress along the aim polygon (contour phases), length_m its goal."""

    name: str
    kind: str
    completed: bool
    t_start_s: float
    t_end_s: float
    status: str = "completed"
    travelled_m: float = 0.0
    length_m: float = 0.0
    arc_m: float = 0.0
    contour: str = ""


@dataclass(frozen=True)
class Run:
    """One controller's replay: per-cycle records (arrays over T cycles) + phases.

    t_s (T,), q (T, n), ee (T, 3) tool point, twist_cmd (T, 6), twist_exec (T, 6),
    min_hull_m (T,) smallest signed distance robot ↔ hulls (independent check),
    min_all_m (T,) including the table, link_min_m (T, n+1) per link,
    tool_hull_m (T,) signed distance tool point ↔ nearest hull, tool_normal_z (T,) z of
    that pair's normal (beside a face ~0, above a top ~1), n_active (T,),
    phase (T,) int, sigma_min (T,), status (T,) controller status words,
    contact_normals: list of (c, 3) world normals within the contact band, per cycle.
    """

    controller: str
    t_s: np.ndarray
    q: np.ndarray
    ee: np.ndarray
    twist_cmd: np.ndarray
    twist_exec: np.ndarray
    min_hull_m: np.ndarray
    min_all_m: np.ndarray
    link_min_m: np.ndarray
    n_active: np.ndarray
    phase: np.ndarray
    sigma_min: np.ndarray
    contact_normals: tuple[np.ndarray, ...]
    phases: tuple[PhaseResult, ...]
    active_counts: dict[str, int]
    tool_hull_m: np.ndarray = field(default_factory=lambda: np.zeros(0))
    tool_normal_z: np.ndarray = field(default_factory=lambda: np.zeros(0))
    status: tuple[str, ...] = ()
    tool_radius_m: float = 0.0


def evaluate_distances(
    model: RobotModel,
    hullset: HullSet,
    planes: Sequence[HalfSpace],
    q: np.ndarray,
    band_m: float,
    tool_point: np.ndarray | None = None,
) -> tuple[float, float, np.ndarray, np.ndarray, float]:
    """Independent distance check: (min to hulls, min incl. the planes, per-link min
    (n+1,), normals (c, 3) of the pairs within band_m, signed distance of
    `tool_point` (3,) to the nearest hull or +inf, and the z component of that pair's
    normal: near 0 beside a face, near 1 above a top)."""
    frames = forward_kinematics(model, q)
    k = model.capsule_links.shape[0]
    sel = frames[model.geometry_links[: 2 * k]]
    caps = (
        (sel[:, :3, :3] @ model.geometry_local_m[: 2 * k, :, None])[:, :, 0]
        + sel[:, :3, 3]
    ).reshape(k, 2, 3)
    pts = None if tool_point is None else np.asarray(tool_point)[None]
    res = query(hullset, caps, model.capsule_radii_m, pts, None, 0.5)
    dist = res.distance[:k]
    d_caps = dist.min(axis=1) if dist.shape[1] else np.full(k, np.inf)
    d_tool, nz_tool = math.inf, 0.0
    if pts is not None and dist.shape[1]:
        j = int(np.argmin(res.distance[k]))
        d_tool, nz_tool = float(res.distance[k, j]), float(res.normal[k, j, 2])
    table_d = plane_distances(model, caps, planes)
    link_min = np.full(model.n_joints + 1, np.inf)
    both = np.minimum(d_caps, table_d)
    np.minimum.at(link_min, model.capsule_links, both)
    near = dist < band_m
    normals = [res.normal[:k][near]]
    for pl in planes:
        if np.any(plane_distances(model, caps, (pl,)) < band_m):
            normals.append(pl.normal[None])
    return (float(d_caps.min()), float(both.min()), link_min, np.vstack(normals), d_tool,
            nz_tool)  # fmt: skip


def run(
    model: RobotModel,
    hulls: Sequence[Hull],
    name: str,
    script: Script,
    cfg: ReplayConfig = ReplayConfig(),
    params: Any = None,
    max_time_s: float | None = None,
    progress: Callable[[float, float], None] | None = None,
    planes: Sequence[HalfSpace] = (),
) -> Run:
    """Replay `script` with controller `name` ("sliding" | "spring-damper" | "servo").

    planes : planar obstacles besides the table of `cfg` (`obstacle_planes`).
    progress : called as progress(t_s, t_expected_s) about once per simulated second
        (t_expected_s: the script's nominal duration, within the time budget).
    """
    ctl = controller(name)
    params = make_params(name, model) if params is None else params
    hullset = HullSet.from_hulls(list(hulls))
    all_planes = scene_planes(cfg, planes)
    env = Environment(hullset=hullset, planes=all_planes)
    clearance = params.config.limits.clearance_m
    band = clearance + cfg.contact_band_m
    tool = np.asarray(cfg.tool.point_m, dtype=np.float64)
    q = np.array(script.q_start, dtype=np.float64)
    state = ctl.initial_state(params, q)
    op = cfg.operator
    budget = sum(p.nominal_s * op.timeout_factor for p in script.phases)
    t_max = budget if max_time_s is None else min(budget, max_time_s)
    expected = min(t_max, sum(p.nominal_s for p in script.phases))
    keys = (
        "t",
        "q",
        "ee",
        "cmd",
        "exe",
        "mh",
        "ma",
        "lm",
        "na",
        "ph",
        "sg",
        "cn",
        "td",
        "tz",
        "st",
    )
    rec: dict[str, list] = {k: [] for k in keys}
    phases: list[PhaseResult] = []
    prog = _Progress()
    active_counts: dict[str, int] = {}
    t = 0.0
    dt = cfg.dt_s
    n_steps = 0
    lag = int(round(op.give_up_s / dt))
    lobes = finger_lobes(model, tool) if op.face_finger else None

    def close(phase: Phase, status: str, t_end: float) -> None:
        phases.append(
            PhaseResult(
                phase.name,
                phase.kind,
                status == "completed",
                prog.t_start,
                t_end,
                status,
                max(prog.travelled, 0.0),
                phase.length_m,
                phase.arc_m,
                phase.contour,
            )
        )

    while prog.index < len(script.phases) and t < t_max:
        phase = script.phases[prog.index]
        pose = ee_pose(model, q)
        twist, done = operator_twist(phase, pose, op, prog, tool, lobes)
        status = "completed" if done else ""
        if not done and t - prog.t_start > phase.nominal_s * op.timeout_factor:
            status = "timed out"
        if not status and t - prog.t_start > op.give_up_s and len(rec["ee"]) > lag:
            moved = np.linalg.norm(rec["ee"][-1] - rec["ee"][-lag])
            # (almost) not moving: less than give_up_m, or creeping at less than a
            # tenth of the operator's speed (a scaled-to-zero baseline)
            if moved < max(
                op.give_up_m, STOP_SPEED_FRACTION * op.speed_m_s * op.give_up_s
            ):
                status = "stalled"
        if not status and prog.since_best * op.dt_s > op.abandon_s:
            status = (
                f"abandoned (progress under {op.abandon_m * 100:.0f} cm in "
                f"{op.abandon_s:.0f} s)"
            )
        if status and status != "completed" and len(rec["ee"]) > lag:
            # held off by an obstacle: near it and (almost) not moving for give_up_s
            near = float(np.median(rec["ma"][-lag:])) < clearance + cfg.stop_band_m
            crept = np.linalg.norm(rec["ee"][-1] - rec["ee"][-lag]) / op.give_up_s
            if near and crept < STOP_SPEED_FRACTION * op.speed_m_s:
                status = "stopped at contact"
        if status:
            close(phase, status, t)
            prog = _Progress(index=prog.index + 1, t_start=t)
            continue
        out, state = ctl.step(params, state, ControlInputs(q, twist, env))
        for lab in out.active:
            key = lab.split(":")[-1] if ":" in lab else lab
            active_counts[key] = active_counts.get(key, 0) + 1
        p_tool = pose[:3, :3] @ tool + pose[:3, 3]
        mh, ma, lm, cn, td, tz = evaluate_distances(
            model, hullset, all_planes, q, band, p_tool
        )
        for key, val in (
            ("t", t),
            ("q", q.copy()),
            ("ee", p_tool),
            ("cmd", twist),
            ("exe", out.twist_executed),
            ("mh", mh),
            ("ma", ma),
            ("lm", lm),
            ("na", out.n_active),
            ("ph", prog.index),
            ("sg", out.sigma_min),
            ("cn", cn),
            ("td", td),
            ("tz", tz),
            ("st", out.status),
        ):
            rec[key].append(val)
        q = q + out.qdot * dt  # the arm tracks joint velocities exactly at 100 Hz
        n_steps += 1
        t = round(n_steps * dt, 9)
        if progress is not None and n_steps % 100 == 0:
            progress(t, expected)
    if prog.index < len(script.phases):  # the running phase ran out of time
        close(script.phases[prog.index], "timed out", t)
        prog = _Progress(index=prog.index + 1, t_start=t)
    while prog.index < len(script.phases):  # phases never started (time budget)
        close(script.phases[prog.index], "not started", t)
        prog = _Progress(index=prog.index + 1, t_start=t)
    n = model.n_joints
    return Run(
        controller=name,
        t_s=np.array(rec["t"]),
        q=np.array(rec["q"]).reshape(-1, n),
        ee=np.array(rec["ee"]).reshape(-1, 3),
        twist_cmd=np.array(rec["cmd"]).reshape(-1, 6),
        twist_exec=np.array(rec["exe"]).reshape(-1, 6),
        min_hull_m=np.array(rec["mh"]),
        min_all_m=np.array(rec["ma"]),
        link_min_m=np.array(rec["lm"]).reshape(-1, n + 1),
        n_active=np.array(rec["na"], dtype=np.int64),
        phase=np.array(rec["ph"], dtype=np.int64),
        sigma_min=np.array(rec["sg"]),
        contact_normals=tuple(rec["cn"]),
        phases=tuple(phases),
        active_counts=active_counts,
        tool_hull_m=np.array(rec["td"]),
        tool_normal_z=np.array(rec["tz"]),
        status=tuple(rec["st"]),
        tool_radius_m=tool_radius(model, cfg),
    )
