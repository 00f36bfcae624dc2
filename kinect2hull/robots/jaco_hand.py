"""The JACO j2n6s300 with a *closed* hand: the model the contour demo uses.

`jaco.CAPSULES` enclose every finger state (open, half-closed, closed), so with the
fingers spread the hand's envelope reaches 114 mm from the tool axis. For contour
following the hand is closed; its three finger capsules are then measured from the
closed-state meshes alone (finger joints 1.51 / 2.0 rad, the URDF upper limits), with
tools/measure_link_radii.py's fit (`robots.capsules.fit_capsule` on the proximal and
distal phalanx vertices placed in DH frame 6, + 0.5 mm rounding). The hand body,
wrist and arm capsules are unchanged.

Tool point: the fingertip centre of the closed hand, in DH frame 6 = URDF
`j2n6s300_end_effector`. Measured the same way, the mean of the distal-phalanx vertices
within 10 mm of each fingertip's far end lies at (3.1, 3.3, 0.8) mm; the tool point is
taken on the hand body's axis (x = -2.2 mm, y = 0, the axis of the hand capsule, 5 mm
from that mean) at the fingertips' height, so the closed hand is a body of revolution
about the tool axis. The tool's radius seen from above is that of the closed fingers'
capsules about the axis, 54 mm (`hand_radius_about_axis`); the hand body above them
is 57 mm.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .capsules import points_along_capsules
from .dh import Capsule, RobotModel
from .jaco import CAPSULES, JACO

#: Closed-hand finger capsules (name, DH link 6, p0, p1 in DH frame 6, radius), metres.
CLOSED_FINGER_DATA: tuple[tuple[str, int, tuple, tuple, float], ...] = (
    ("finger1", 6, (0.0209, 0.0060, -0.0336), (-0.0005, 0.0116, -0.0189), 0.0294),
    ("finger2", 6, (-0.0164, 0.0203, -0.0334), (0.0052, 0.0162, -0.0185), 0.0294),
    ("finger3", 6, (-0.0164, -0.0202, -0.0334), (0.0052, -0.0163, -0.0185), 0.0294),
)

#: Fingertip centre of the closed hand on the hand axis, DH frame 6 (metres).
TOOL_POINT_M = (-0.0022, 0.0, 0.0008)


def closed_hand_capsules() -> tuple[Capsule, ...]:
    """`jaco.CAPSULES` with the finger capsules replaced by the closed-hand ones."""
    closed = {n: Capsule(n, k, p0, p1, r) for n, k, p0, p1, r in CLOSED_FINGER_DATA}
    return tuple(closed.get(c.name, c) for c in CAPSULES)


def jaco_closed_hand() -> RobotModel:
    """The JACO model with the closed-hand capsules (same kinematics and limits)."""
    caps = closed_hand_capsules()
    return dataclasses.replace(
        JACO,
        capsules=caps,
        collision_points=points_along_capsules(caps),
        notes=JACO.notes + "; closed hand (robots.jaco_hand)",
    )


def hand_radius_about_axis(
    model: RobotModel,
    tool_local: np.ndarray,
    names: tuple[str, ...] = ("finger1", "finger2", "finger3"),
) -> float:
    """Largest distance (m) of the surfaces of the flange-link capsules called `names`
    (default the fingers: the tool) from the tool axis (the z axis of frame 6 through
    `tool_local`): the tool's radius seen from above when the hand points down.
    Closed hand: 54 mm (the hand body above it, 57 mm); finger envelope: 114 mm."""
    sel = (model.capsule_links == model.n_joints) & np.isin(
        [c.name for c in model.capsules], names
    )
    if not sel.any():
        raise ValueError(f"{model.name}: no flange capsule named {names}")
    seg = model.capsule_segments_local_m[sel]  # (h, 2, 3)
    rad = model.capsule_radii_m[sel]
    off = seg[:, :, :2] - np.asarray(tool_local, dtype=np.float64)[:2]
    return float((np.linalg.norm(off, axis=2).max(axis=1) + rad).max())
