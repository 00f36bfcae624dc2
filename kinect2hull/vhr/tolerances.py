"""Named tolerances of the VHR (metres, seconds, radians), each with its reason.

Part of the `kinect2hull.vhr` package (Borgolte's Virtual Hindrance Robot); see its
docstring for the source, frames and units.
"""

from __future__ import annotations

import math

TWO_PI = 2.0 * math.pi

#: |sin| of the angle between two arm directions (or an arm and the baseline) below
#: which they count as parallel / aligned. 1e-9 rad is far below any encoder
#: resolution; the triangle's law of sines divides by sin(alpha), so this also keeps
#: the lateral lengths finite (< 1e9 * a_kj).
PARALLEL_TOL = 1e-9

#: Relative z speeds below this (m/s) are "constant distance" for eq. 27/32: one
#: encoder count per second on a metre-scale axis.
Z_SPEED_TOL_MPS = 1e-6

#: Separations within this of a target (m) count as reached in the decision rule: a
#: hysteresis band so that a robot holding exactly the secure distance does not
#: alternate between the program and the avoidance value every cycle. 1 mm is well
#: inside delta^0 - 1 = 10 % of a 0.2 m safety distance.
Z_BAND_M = 1e-3

#: A danger time must fall by more than this (s) to count as "growing" (eq. 32):
#: static arms give T values that differ only by rounding from cycle to cycle.
T_GROW_TOL_S = 1e-6

#: Floor for distances used as divisors (m).
TINY_M = 1e-12
