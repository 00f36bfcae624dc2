"""Kinova JACO v2 j2n6s300 (6 DOF, non-spherical 60° wrist, 3 fingers) as data.

DH table: Kinova's classic DH for the j2n6 arm (REFERENCE §6; kinova-ros driver
values D1 = 0.2755, D2 = 0.41, D3 = 0.2073, D4 = D5 = 0.0741, D6 = 0.160,
e2 = 0.0098 m, wrist bend 60°, aa = 30°) with Kinova's joint-angle conventions
(θ1 = −q1, θ2 = q2 − π/2, θ3 = q3 + π/2, θ4 = q4, θ5 = q5 − π, θ6 = q6 + π/2). q is
the angle the driver and the URDF report.

URDF correspondence (checked by tests/test_robots_jaco.py at 200 seeded random
configurations against kinova_description's j2n6s300 URDF):
- base_transform = identity: DH frame 0 *is* the URDF `root` (= `j2n6s300_link_base`).
- tool_transform = identity: DH frame 6 *is* the URDF `j2n6s300_end_effector`, full
  pose (the URDF tool frame sits 0.16 m beyond the wrist, between the fingertips,
  z pointing out of the hand).
- With these, URDF and DH agree to < 0.08 mm in position and < 0.01° in
  orientation; the residue is the rounding of Kinova's D4/D5 (0.0741 vs the URDF's
  0.03703/0.06414 offsets).
- URDF link i frame → DH frame i is a constant transform for every link (the meshes
  are placed with it by tools/measure_link_radii.py).
"""

from __future__ import annotations

import numpy as np

from .capsules import points_along_capsules
from .dh import Capsule, DHRow, RobotModel, SingularitySpec

PI = np.pi
D1, D2, D3, D4, D5, D6, E2 = 0.2755, 0.41, 0.2073, 0.0741, 0.0741, 0.160, 0.0098
AA = PI / 6.0  # half the 60° wrist bend
_SA, _S2A = np.sin(AA), np.sin(2.0 * AA)
D4B = D3 + _SA / _S2A * D4
D5B = _SA / _S2A * D4 + _SA / _S2A * D5
D6B = _SA / _S2A * D5 + D6

DH_ROWS = (
    DHRow(a_m=0.0, d_m=D1, alpha_rad=PI / 2, theta_offset_rad=0.0, sign=-1.0),
    DHRow(a_m=D2, d_m=0.0, alpha_rad=PI, theta_offset_rad=-PI / 2),
    DHRow(a_m=0.0, d_m=-E2, alpha_rad=PI / 2, theta_offset_rad=PI / 2),
    DHRow(a_m=0.0, d_m=-D4B, alpha_rad=2 * AA, theta_offset_rad=0.0),
    DHRow(a_m=0.0, d_m=-D5B, alpha_rad=2 * AA, theta_offset_rad=-PI),
    DHRow(a_m=0.0, d_m=-D6B, alpha_rad=PI, theta_offset_rad=PI / 2),
)

#: URDF names, for checking against kinova_description.
URDF_ROOT = "root"
URDF_TIP = "j2n6s300_end_effector"
URDF_JOINTS = tuple(f"j2n6s300_joint_{i}" for i in range(1, 7))
URDF_LINKS = ("j2n6s300_link_base",) + tuple(f"j2n6s300_link_{i}" for i in range(1, 7))

#: URDF position limits: j2 0.8203..5.4629 rad, j3 0.3316..5.9516 rad, others continuous.
LOWER_RAD = (-np.inf, 0.8203047484373349, 0.33161255787892263, -np.inf, -np.inf, -np.inf)
UPPER_RAD = (np.inf, 5.462880558742252, 5.951572749300664, np.inf, np.inf, np.inf)
#: URDF velocity limits: 0.628 rad/s (36°/s) for j1-3, 0.838 rad/s (48°/s) for j4-6.
VELOCITY_RAD_S = (0.6283185307179586,) * 3 + (0.8377580409572781,) * 3

_DEG = PI / 180.0
#: Named configurations q (rad). Checked in tests: inside the limits; "home" is well
#: conditioned (smallest singular value of J ≈ 0.1) with the hand ≈ 0.33 m in front
#: of the base at 0.51 m height; "candle" stands straight up (tool at 1.18 m, fully
#: stretched, singular by construction); "retract" is folded over the base.
CONFIGURATIONS = {
    # kinova-ros j2n6s300 home position (275°, 167.5°, 57.5°, 240°, 82.5°, 75°)
    "home": tuple(v * _DEG for v in (275.0, 167.5, 57.5, 240.0, 82.5, 75.0)),
    # kinova_demo's "candle" (270°, 180°, 180°, 0°, 180°, 0°) is for the spherical
    # wrist; on the 60° wrist q5 = 0 lines the two bends up, so q5 = 0 here
    "candle": tuple(v * _DEG for v in (270.0, 180.0, 180.0, 0.0, 0.0, 0.0)),
    # kinova_demo's "retracted" (270°, 150°, 25°, 0°, 210°, 0°)
    "retract": tuple(v * _DEG for v in (270.0, 150.0, 25.0, 0.0, 210.0, 0.0)),
}

#: Link capsules (name, DH link, p0, p1 in the link's DH frame in metres, radius m),
#: MEASURED by tools/measure_link_radii.py from the j2n6s300 collision meshes
#: (kinova_description meshes as STL): every vertex of the link's collision mesh(es)
#: is placed in the DH frame, the smallest-volume enclosing capsule over the
#: principal and frame axes is fitted (radius = largest vertex distance from the
#: axis, ends pulled in as far as the caps still hold every vertex), and 0.5 mm is
#: added for rounding. The hand holds the hand body; each finger capsule holds its
#: proximal and distal phalanx at open, half-closed and closed finger states.
#: The base capsule reaches one radius below the mount plane (z < 0): exclude link 0
#: from table contact.
CAPSULE_DATA: tuple[tuple[str, int, tuple, tuple, float], ...] = (
    # measured 46.3 mm, 8540 vertices
    ("base", 0, (0.0000, 0.0050, 0.0204), (0.0000, 0.0050, 0.1567), 0.0468),
    # measured 47.3 mm, 4103 vertices
    ("shoulder", 1, (0.0000, -0.1188, 0.0061), (0.0000, -0.0007, 0.0061), 0.0478),
    # measured 43.7 mm, 4110 vertices
    ("arm", 2, (-0.4100, 0.0000, 0.0161), (0.0000, 0.0000, 0.0161), 0.0442),
    # measured 45.4 mm, 3505 vertices
    ("forearm", 3, (-0.0000, -0.0006, -0.1751), (-0.0000, -0.0006, -0.0025), 0.0459),
    # measured 36.6 mm, 1845 vertices
    ("wrist1", 4, (0.0044, 0.0309, 0.0182), (-0.0041, -0.0007, -0.0342), 0.0371),
    # measured 36.6 mm, 1845 vertices
    ("wrist2", 5, (0.0044, 0.0309, 0.0182), (-0.0041, -0.0007, -0.0342), 0.0371),
    # measured 56.5 mm, 13950 vertices
    ("hand", 6, (-0.0022, 0.0000, -0.1147), (-0.0022, 0.0000, -0.0754), 0.0570),
    # measured 43.2 mm, 6984 vertices
    ("finger1", 6, (0.0707, -0.0021, -0.0235), (0.0087, 0.0108, -0.0106), 0.0437),
    # measured 43.2 mm, 6984 vertices
    ("finger2", 6, (-0.0661, 0.0296, -0.0233), (-0.0039, 0.0179, -0.0102), 0.0437),
    # measured 43.2 mm, 6984 vertices
    ("finger3", 6, (-0.0661, -0.0295, -0.0233), (-0.0039, -0.0179, -0.0102), 0.0437),
)

CAPSULES = tuple(
    Capsule(name=n, link=k, p0_m=p0, p1_m=p1, radius_m=r)
    for n, k, p0, p1, r in CAPSULE_DATA
)

#: Singularity families (see robots/singularities.py). The 60° wrist is singular
#: when the axes of joints 4 and 6 line up (q5 = 0 mod 2π); the elbow measure is the
#: stretched-arm condition (shoulder, elbow and wrist points aligned), the shoulder
#: measure the wrist point on the joint-1 axis; for this non-spherical wrist those
#: two are workspace-boundary conditions of the wrist point, close to but not exactly
#: the rank loss of the full 6x6 Jacobian.
SINGULARITIES = (
    SingularitySpec(
        name="wrist",
        kind="wrist",
        joints=(4, 5, 6),
        note="axes of joints 4 and 6 aligned (q5 = 0): exact rank loss",
    ),
    SingularitySpec(
        name="elbow",
        kind="elbow",
        joints=(3,),
        points=((1, (0.0, 0.0, 0.0)), (2, (0.0, 0.0, 0.0)), (3, (0.0, 0.0, -D3))),
        note="arm stretched: joint-2 axis point, joint-3 axis point and wrist aligned",
    ),
    SingularitySpec(
        name="shoulder",
        kind="shoulder",
        joints=(1, 2),
        points=((3, (0.0, 0.0, -D3)),),
        note="wrist point in the plane of the joint-1 and joint-2 axes",
    ),
)

JACO = RobotModel(
    name="jaco",
    dh=DH_ROWS,
    joint_names=tuple(f"j{i}" for i in range(1, 7)),
    lower_rad=np.array(LOWER_RAD),
    upper_rad=np.array(UPPER_RAD),
    velocity_limit_rad_s=np.array(VELOCITY_RAD_S),
    base_transform=np.eye(4),
    tool_transform=np.eye(4),
    configurations=CONFIGURATIONS,
    capsules=CAPSULES,
    collision_points=points_along_capsules(CAPSULES),
    singularities=SINGULARITIES,
    link_names=("base", "shoulder", "arm", "forearm", "wrist1", "wrist2", "hand"),
    citation=(
        "Kinova, 'Kinova JACO v2 DH parameters' (j2n6 classic DH, kinova-ros driver); "
        "limits and meshes: Kinovarobotics/kinova-ros kinova_description j2n6s300 "
        "(BSD-3-Clause)"
    ),
    notes="base_transform = tool_transform = identity: DH frame 0 = URDF root, "
    "DH frame 6 = URDF j2n6s300_end_effector",
)
