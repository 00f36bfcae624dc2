"""Borgolte's Virtual Hindrance Robot (VHR): online collision avoidance for R-P-P robots.

Source: U. Borgolte, "Real time, rule based collision avoidance for two robots",
Preprints 4th IFAC Symposium on Robot Control (SYROCO), Capri, 1994 (seed 001). The
robots are cylindrical R-P-P arms: axis 1 rotation ``phi`` about the vertical, axis 2
vertical translation ``z``, axis 3 radial translation ``r`` (REFERENCE.md §6). Each arm
is a wire model: the third axis is a horizontal rod of total length ``arm_length_m``
(the seed's r_j^t) sliding through the column at height ``z``; its TCP is at radius
``r`` in direction ``phi`` and its backpoint at ``r - arm_length_m`` (behind the
column). Per-axis safety distances cover the real arm volume and the tool.

Frames and units: world frame x, y horizontal, z up, metres; each robot's local frame
has its origin on the column axis at the base, rotated by ``base_yaw_rad`` about z;
``phi`` is measured in that local frame (radians, counter-clockwise). Joint vectors are
``(phi_rad, z_m, r_m)``; ``z`` is measured from the robot's base height.

What this module implements (equation numbers of the seed):

* the characteristic triangle (eq. 1-6), the candidate shortest distances between the
  third axes and the perpendiculars (eq. 7-10, generalised to every configuration by
  an exact 2-D segment distance, the seed's "general case" being in Hoyer 1993 which we
  do not have), the special cases (parallel third axes, an axis aligned with the
  baseline a_kj, crossing arms) and the VHR's state-space vector (eq. 11-14);
* the danger-of-collision vector T (eq. 15-18), variable safety distances (eq. 19-24,
  cosine interpolation), the z strategy with its three intermediate desired values and
  the decision rule (eq. 25-32), the limit clamp (eq. 33) and the modified desired
  vector (eq. 34);
* phi and r strategies, which the seed leaves to Borgolte 1991a (not available): our
  design, documented at :func:`plane_strategy`;
* an axis model (velocity/acceleration-limited follower) for simulation.

The seed text is OCR'd and several equations are garbled; where an equation had to be
reconstructed from the surrounding prose, the code says so at that line
("reconstructed"). Everything per cycle is scalar arithmetic on Python floats and the
``math`` module: numpy call overhead (~1 us per call) would dominate a handful of
scalars (see bench/vhr.py).

Controllers follow ``step(params, state, inputs) -> (outputs, state)`` with frozen
dataclasses; robot models are immutable data.
"""

from __future__ import annotations

from .axis import (  # noqa: F401
    CellState,
    axis_step,
    cell_step,
    robot_step,
)
from .distances import (  # noqa: F401
    _clamp01,
    _point_segment_2d,
    arm_distance,
    cos_side,
    lambda_angle,
    segment_distance_3d,
    wrap_angle,
)
from .geometry import (  # noqa: F401
    CASES,
    VhrGeometry,
    _pair_case,
    _vhr_core,
    _vhr_fast,
    fig2_distances,
    vhr_geometry,
)
from .robot import (  # noqa: F401
    CylindricalRobot,
    arm_segment_world,
)
from .safety import (  # noqa: F401
    SafetyDistances,
    VhrParams,
    _safety,
    cosine_ramp,
    danger_time,
    safety_distances,
)
from .strategies import (  # noqa: F401
    Z_RULES,
    PairInputs,
    PairOutputs,
    PairState,
    _brake_deadline,
    clamp_limits,
    pair_step,
    plane_strategy,
    plane_zones,
    secure_time,
    z_strategy,
)
from .tolerances import (  # noqa: F401
    PARALLEL_TOL,
    T_GROW_TOL_S,
    TINY_M,
    TWO_PI,
    Z_BAND_M,
    Z_SPEED_TOL_MPS,
)

__all__ = [
    "CASES",
    "CellState",
    "CylindricalRobot",
    "PARALLEL_TOL",
    "PairInputs",
    "PairOutputs",
    "PairState",
    "SafetyDistances",
    "TINY_M",
    "TWO_PI",
    "T_GROW_TOL_S",
    "VhrGeometry",
    "VhrParams",
    "Z_BAND_M",
    "Z_RULES",
    "Z_SPEED_TOL_MPS",
    "arm_distance",
    "arm_segment_world",
    "axis_step",
    "cell_step",
    "clamp_limits",
    "cos_side",
    "cosine_ramp",
    "danger_time",
    "fig2_distances",
    "lambda_angle",
    "pair_step",
    "plane_strategy",
    "plane_zones",
    "robot_step",
    "safety_distances",
    "secure_time",
    "segment_distance_3d",
    "vhr_geometry",
    "wrap_angle",
    "z_strategy",
]
