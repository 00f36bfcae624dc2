"""Universal Robots UR5 (CB3) as data.

DH table: the official UR5 DH (Universal Robots, "DH parameters for calculations of
kinematics and dynamics"; ur_description config/physical_parameters.yaml):
d1 = 0.089159, a2 = −0.425, a3 = −0.39225, d4 = 0.10915, d5 = 0.09465, d6 = 0.0823 m,
α = [π/2, 0, 0, π/2, −π/2, 0], no joint offsets or sign changes (θ = q).

URDF correspondence (checked by tests/test_robots_ur5.py at 200 seeded random
configurations against ros-industrial ur_description's UR5 URDF):
- base_transform = Rz(π): the URDF `base_link` is the DH base frame rotated by π
  about z (x and y negated; REP-103 "x forward" vs UR's controller "Base" frame, which
  is the URDF `base` link = DH frame 0).
- tool_transform = identity: DH frame 6 *is* the URDF `tool0` (and `wrist_3_link`),
  full pose.
- With these, URDF and DH agree to < 1e-6 mm in position and < 1e-6° in orientation.
- URDF link i frame → DH frame i is a constant rotation (plus the link length for
  upper_arm/forearm) for every link.
"""

from __future__ import annotations

import numpy as np

from .capsules import points_along_capsules
from .dh import Capsule, DHRow, RobotModel, SingularitySpec

PI = np.pi
D1, A2, A3, D4, D5, D6 = 0.089159, -0.425, -0.39225, 0.10915, 0.09465, 0.0823

DH_ROWS = (
    DHRow(a_m=0.0, d_m=D1, alpha_rad=PI / 2),
    DHRow(a_m=A2, d_m=0.0, alpha_rad=0.0),
    DHRow(a_m=A3, d_m=0.0, alpha_rad=0.0),
    DHRow(a_m=0.0, d_m=D4, alpha_rad=PI / 2),
    DHRow(a_m=0.0, d_m=D5, alpha_rad=-PI / 2),
    DHRow(a_m=0.0, d_m=D6, alpha_rad=0.0),
)

#: URDF names, for checking against ur_description.
URDF_ROOT = "base_link"
URDF_TIP = "tool0"
URDF_JOINTS = (
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
)
URDF_LINKS = (
    "base_link_inertia",
    "shoulder_link",
    "upper_arm_link",
    "forearm_link",
    "wrist_1_link",
    "wrist_2_link",
    "wrist_3_link",
)

#: DH frame 0 → URDF base_link: rotation by π about z.
BASE_TRANSFORM = np.diag([-1.0, -1.0, 1.0, 1.0])

#: ±2π on every joint and 3.14 rad/s (180°/s), as the UR5 manual and the README give.
#: (ur_description halves the elbow to ±π for planners; the controller allows ±2π.)
LOWER_RAD = (-2 * PI,) * 6
UPPER_RAD = (2 * PI,) * 6
VELOCITY_RAD_S = (PI,) * 6

#: Named configurations q (rad). "zero" and "up" are singular by construction (elbow
#: s3 = 0 and wrist s5 = 0; checked in tests); "home" is a regular ready pose with the
#: elbow at 90°, the tool pointing down about 0.49 m in front of the base.
CONFIGURATIONS = {
    "zero": (0.0, 0.0, 0.0, 0.0, 0.0, 0.0),  # arm stretched horizontally
    "up": (0.0, -PI / 2, 0.0, -PI / 2, 0.0, 0.0),  # UR's upright "candle" pose
    "home": (0.0, -PI / 2, PI / 2, -PI / 2, -PI / 2, 0.0),
}

#: Link capsules (name, DH link, p0, p1 in the link's DH frame in metres, radius m),
#: MEASURED by tools/measure_link_radii.py from ur_description's UR5 collision meshes:
#: every vertex placed in the DH frame, the smallest-volume enclosing capsule over the
#: principal and frame axes fitted (radius = largest vertex distance from the axis,
#: ends pulled in as far as the caps hold every vertex), plus 0.5 mm for rounding.
#: The base capsule reaches below the mount plane: exclude link 0 from table contact.
CAPSULE_DATA: tuple[tuple[str, int, tuple, tuple, float], ...] = (
    # measured 74.0 mm, 283 vertices
    ("base", 0, (-0.0000, -0.0022, 0.0094), (-0.0000, 0.0363, 0.0094), 0.0745),
    # measured 83.6 mm, 341 vertices
    ("shoulder", 1, (-0.0002, -0.0044, -0.0071), (-0.0002, -0.0044, 0.0150), 0.0841),
    # measured 61.5 mm, 223 vertices
    (
        "upper_arm_shoulder",
        2,
        (0.4233, -0.0001, 0.0808),
        (0.4233, -0.0001, 0.1799),
        0.0620,
    ),
    # measured 58.7 mm, 148 vertices
    ("upper_arm", 2, (0.0705, 0.0002, 0.1359), (0.3545, 0.0002, 0.1359), 0.0592),
    # measured 61.5 mm, 227 vertices
    ("upper_arm_elbow", 2, (0.0015, -0.0003, 0.0832), (0.0015, -0.0003, 0.1808), 0.0620),
    # measured 61.0 mm, 170 vertices
    ("forearm_elbow", 3, (0.3895, 0.0007, 0.0114), (0.3895, 0.0007, 0.0710), 0.0615),
    # measured 61.9 mm, 367 vertices
    ("forearm", 3, (-0.0036, 0.0001, 0.0144), (0.3293, 0.0001, 0.0144), 0.0624),
    # measured 50.8 mm, 355 vertices
    ("wrist1", 4, (-0.0001, -0.0113, -0.0299), (-0.0001, -0.0113, 0.0333), 0.0513),
    # measured 50.5 mm, 355 vertices
    ("wrist2", 5, (0.0000, 0.0121, -0.0308), (0.0000, 0.0121, 0.0372), 0.0510),
    # measured 39.9 mm, 233 vertices
    ("wrist3", 6, (0.0000, -0.0034, -0.0209), (-0.0000, 0.0014, -0.0204), 0.0404),
)

CAPSULES = tuple(
    Capsule(name=n, link=k, p0_m=p0, p1_m=p1, radius_m=r)
    for n, k, p0, p1, r in CAPSULE_DATA
)

#: Singularity families (det J = s3 s5 a2 a3 (a2 c2 + a3 c23 + d5 s234) for the UR).
SINGULARITIES = (
    SingularitySpec(
        name="wrist",
        kind="wrist",
        joints=(4, 5, 6),
        note="s5 = 0: axes of joints 4 and 6 parallel (seed eq. 3.2-3.4)",
    ),
    SingularitySpec(
        name="elbow",
        kind="elbow",
        joints=(3,),
        points=((1, (0.0, 0.0, 0.0)), (2, (0.0, 0.0, 0.0)), (3, (0.0, 0.0, 0.0))),
        note="s3 = 0: arm stretched or folded",
    ),
    SingularitySpec(
        name="shoulder",
        kind="shoulder",
        joints=(1, 2),
        points=((4, (0.0, 0.0, D5)),),
        note="a2 c2 + a3 c23 + d5 s234 = 0: wrist centre (axes 5 and 6 meet) in the "
        "plane of the joint-1 and joint-2 axes",
    ),
)

UR5 = RobotModel(
    name="ur5",
    dh=DH_ROWS,
    joint_names=tuple(j.replace("_joint", "") for j in URDF_JOINTS),
    lower_rad=np.array(LOWER_RAD),
    upper_rad=np.array(UPPER_RAD),
    velocity_limit_rad_s=np.array(VELOCITY_RAD_S),
    base_transform=BASE_TRANSFORM,
    tool_transform=np.eye(4),
    configurations=CONFIGURATIONS,
    capsules=CAPSULES,
    collision_points=points_along_capsules(CAPSULES),
    singularities=SINGULARITIES,
    link_names=("base", "shoulder", "upper_arm", "forearm", "wrist1", "wrist2", "wrist3"),
    citation=(
        "Universal Robots, 'DH parameters for calculations of kinematics and dynamics' "
        "(UR5); limits and meshes: ros-industrial/universal_robot ur_description (BSD)"
    ),
    notes="base_transform = Rz(pi): URDF base_link = DH base rotated by pi about z; "
    "tool_transform = identity: DH frame 6 = URDF tool0",
)
