"""The scripted operator of the contour demo: one joystick twist per cycle.

`operator_twist` behaves like a person with a joystick who sees the hand and the
hulls' footprints but does not know the exact geometry. It steers a *tool point* (the
fingertip centre of the closed hand) along a contour phase's aim polygon (the
footprint shrunk by `aim_inset_m`) at `v_op`, counter-clockwise or, for a leg back,
clockwise, with a feedback on the tool point's distance from the offset contour (the
footprint dilated by clearance + tool radius, the "virtual contour" the thesis demo
keeps the effector at): it pushes in by `normal_gain_1_s` times the distance error,
aiming `press_m` inside, up to `push_angle_deg`; the controller keeps the arm out of
the clearance where the hand is wider than the tool radius. A height hold aims at
`z_aim`. When the tool point is more than `return_m` outside the offset contour
(pushed away, or slid along the edge of the workspace) it heads straight back to it.
It holds the hand pointing down, tilted where the script's IK needed it; with
`face_lobes` (OperatorConfig.face_finger) it also turns a finger, the closed hand's
widest part (42-54 mm from its axis), toward the contour. Transit phases go straight
to via points. `Progress` keeps the best progress and the cycles since, so the replay
can abandon a phase that no longer advances.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..robots import RobotModel
from ..robots.ik import rotation_error, tilted_down_rotation
from .replay_script import OperatorConfig, Phase, closest_on_polygon, perimeter


@dataclass
class Progress:
    """Mutable bookkeeping of the running phase (local to a replay loop)."""

    index: int = 0
    t_start: float = 0.0
    s_prev: float | None = None
    travelled: float = 0.0
    rate: float = 1.0  # smoothed progress speed along the aim path (m/s)
    lifting: bool = False
    returning: bool = False  # heading back to a contour the tool is far from
    best: float = -math.inf  # best progress so far (contour: travelled; goto: -dist)
    since_best: int = 0  # operator cycles since `best` last grew by progress_m
    yaw_prev: float | None = None  # previous hand-yaw target about the tool axis
    xy_prev: np.ndarray = field(default_factory=lambda: np.zeros(2))
    tang_prev: np.ndarray = field(default_factory=lambda: np.zeros(2))  # along-dir


def finger_lobes(model: RobotModel, tool_local: np.ndarray) -> np.ndarray:
    """Directions (rad, in the flange frame's xy about the tool axis) of the closed
    hand's widest points: one per finger capsule of the flange link (its end point
    farthest from the tool axis). Empty when the flange has no finger capsules."""
    names = np.array([c.name for c in model.capsules])
    sel = (model.capsule_links == model.n_joints) & np.char.startswith(
        names.astype(str), "finger"
    )
    if not sel.any():
        return np.zeros(0)
    off = model.capsule_segments_local_m[sel][:, :, :2] - np.asarray(tool_local)[:2]
    far = off[np.arange(len(off)), np.argmax(np.linalg.norm(off, axis=2), axis=1)]
    return np.arctan2(far[:, 1], far[:, 0])


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def _rot_z(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _lobe_yaw(
    r_tilt: np.ndarray, r_now: np.ndarray, toward: np.ndarray, lobes: np.ndarray
) -> float:
    """Yaw ψ about the tool z axis (target rotation r_tilt @ Rz(ψ)) that points the
    finger lobe nearest the hand's present yaw along the horizontal `toward` (2,)."""
    m = r_tilt.T @ r_now
    psi_now = math.atan2(m[1, 0], m[0, 0])
    xw, yw = r_tilt[:2, 0], r_tilt[:2, 1]
    # a tool-frame direction at angle b projects to cos b·xw + sin b·yw: solve for b
    a_mat = np.column_stack((xw, yw))
    cb, sb = np.linalg.solve(a_mat, toward)
    b = math.atan2(sb, cb)
    cands = [psi_now + _wrap(b - lobe - psi_now) for lobe in lobes]
    return min(cands, key=lambda c: abs(c - psi_now))


def _tilt_at(phase: Phase, s: float | None) -> float:
    if phase.kind != "contour" or s is None or not len(phase.s_samples):
        return phase.tilt_rad
    per = perimeter(phase.aim)
    d = np.abs((phase.s_samples - s + 0.5 * per) % per - 0.5 * per)
    return float(phase.tilt_samples[int(np.argmin(d))])


def _note_progress(prog: Progress, value: float, step_m: float) -> None:
    if value > prog.best + step_m or prog.best == -math.inf:
        prog.best, prog.since_best = value, 0
    else:
        prog.since_best += 1


def operator_twist(
    phase: Phase,
    pose: np.ndarray,
    op: OperatorConfig,
    prog: Progress,
    tool_local: np.ndarray | None = None,
    face_lobes: np.ndarray | None = None,
) -> tuple[np.ndarray, bool]:
    """The operator's twist (6,) of the flange for its pose (4, 4), steering the tool
    point `tool_local` (3,) (flange frame; default the flange origin); phase done?

    face_lobes : directions of the hand's widest points about the tool axis
    (`finger_lobes`); in contour phases one of them is turned toward the contour.
    None or empty: the hand's yaw is held (tool x radial)."""
    r = pose[:3, :3] @ (np.zeros(3) if tool_local is None else tool_local)
    p = pose[:3, 3] + r
    v = op.speed_m_s
    s_here = None
    if phase.kind == "contour":
        cp, dist, s_here, inside = closest_on_polygon(phase.aim, p[:2])
    target_rot = tilted_down_rotation(p, _tilt_at(phase, s_here))
    w_ff = np.zeros(3)
    if phase.kind == "contour" and face_lobes is not None and len(face_lobes):
        toward = (cp - p[:2]) if not inside else (p[:2] - cp)
        if dist > 1e-6:
            psi = _lobe_yaw(target_rot, pose[:3, :3], toward / dist, face_lobes)
            if prog.yaw_prev is not None:  # feed-forward of the target's turn rate
                w_ff = target_rot[:, 2] * float(
                    np.clip(_wrap(psi - prog.yaw_prev) / op.dt_s, -1.0, 1.0)
                )
            prog.yaw_prev = psi
            target_rot = target_rot @ _rot_z(psi)
    if op.hold_yaw:
        w = op.orientation_gain_1_s * rotation_error(target_rot, pose[:3, :3]) + w_ff
    else:  # tilt the tool z axis back to its target; no yaw command
        w = op.orientation_gain_1_s * np.cross(pose[:3, 2], target_rot[:, 2])
    if phase.kind == "goto":
        e = phase.target - p
        dist = float(np.linalg.norm(e))
        if prog.s_prev is not None:
            prog.rate += 0.02 * ((prog.s_prev - dist) / op.dt_s - prog.rate)
        prog.s_prev = dist
        _note_progress(prog, -dist, op.abandon_m)
        # reached, or close and no longer getting closer (held off by an obstacle)
        if dist < op.goal_tol_m or (dist < 0.05 and prog.rate < 0.1 * v):
            return np.zeros(6), True
        lin = e / dist * min(v, 2.0 * dist + 0.01)
        return np.r_[lin - np.cross(w, r), w], False
    # contour: along the aim polygon, pushing inward, holding the height
    sense = -1.0 if phase.direction < 0 else 1.0
    per_aim = perimeter(phase.aim)
    if prog.s_prev is not None:
        ds = s_here - prog.s_prev
        ds -= per_aim * round(ds / per_aim)  # unwrap across vertex 0
        prog.travelled += sense * ds
        # the tool's speed along the direction it was sent (around a corner of the
        # aim polygon the closest point, and so s, stands still while it moves on)
        along = float((p[:2] - prog.xy_prev) @ prog.tang_prev)
        prog.rate += 0.02 * (along / op.dt_s - prog.rate)  # ~0.5 s smoothing
    prog.s_prev = s_here
    # how far outside the contour to follow (the footprint dilated by offset_m)
    off = 0.0
    if phase.offset_m > 0 and len(phase.footprint):
        _, df, _, in_f = closest_on_polygon(phase.footprint, p[:2])
        off = (-df if in_f else df) - phase.offset_m
    # progress: along the contour, or back toward it from far outside
    far = max(off, 0.0)
    _note_progress(prog, prog.travelled - far, op.abandon_m)
    if prog.travelled >= phase.length_m:
        return np.zeros(6), True
    if dist > 1e-9:
        n_out = (p[:2] - cp) / dist if not inside else (cp - p[:2]) / dist
    else:
        n_out = p[:2] - phase.aim.mean(axis=0)
        n_out = n_out / max(np.linalg.norm(n_out), 1e-12)
    vz = float(np.clip(op.height_gain_1_s * (phase.z_aim_m - p[2]), -v, v))
    # far outside the contour to follow: head straight back to it (hysteresis)
    if len(phase.footprint) and off > op.return_m:
        prog.returning = True
    elif off < 0.5 * op.return_m:
        prog.returning = False
    if prog.returning:
        prog.lifting, prog.rate = False, 0.5 * v
        prog.xy_prev, prog.tang_prev = p[:2].copy(), -n_out
        lin = np.r_[-n_out * v, vz]
        return np.r_[lin - np.cross(w, r), w], False
    # a person whose hand is stuck in a gap it does not fit lifts it over the
    # obstruction, then comes back down once it moves again
    if prog.rate < op.stuck_fraction * op.speed_m_s:
        prog.lifting = True
    elif prog.rate > 0.5 * op.speed_m_s:
        prog.lifting = False
    tang = sense * np.array([-n_out[1], n_out[0]])  # CCW for sense 1
    prog.xy_prev, prog.tang_prev = p[:2].copy(), tang
    push_max = math.tan(math.radians(op.push_angle_deg))
    if len(phase.footprint):  # feedback on the tool point's distance from the contour
        push = float(np.clip(op.normal_gain_1_s * (off + op.press_m) / v, -push_max,
                             push_max))  # fmt: skip
    else:  # no contour offset known: a constant push into the aim polygon
        push = push_max * min(1.0, dist / op.push_band_m) * (1.0 if not inside else -1.0)
    if prog.lifting:
        push = 0.0  # lifting straight up beside the face, not over the object
    d_xy = tang - push * n_out
    d_xy = d_xy / np.linalg.norm(d_xy) * v
    if prog.lifting:
        vz = 0.5 * v
    lin = np.r_[d_xy, vz]
    return np.r_[lin - np.cross(w, r), w], False  # flange velocity = tool's − ω × r
