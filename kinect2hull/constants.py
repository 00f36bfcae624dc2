"""Named tolerances and physical constants, each with the reason for its value.

All lengths are metres, all times seconds.
"""

from __future__ import annotations

#: A point is "inside" a hull when its signed plane distance is at most this. Chosen
#: as a few float64 ulps at 10 m, so exact-arithmetic ties do not flip containment.
INSIDE_TOL_M = 1e-9

#: Plane equations equal after rounding to this many decimals (normal components and
#: offsets in metres) are merged in the H-representation. Coplanar hull triangles
#: repeat their plane to ~1e-12; 1e-7 m is far below any sensor detail.
PLANE_DEDUP_DECIMALS = 7

#: Kinect v1 usable depth range (Nguyen, Izadi, Lovell 2012; Khoshelham 2012).
KINECT_V1_MIN_DEPTH_M = 0.4
KINECT_V1_MAX_DEPTH_M = 4.0

#: Kinect v1 disparity model: z = b f / (d / 8) with baseline 7.5 cm and 1/8 subpixel
#: disparity steps; gives ~3 mm steps at 1 m and ~11 mm at 2 m (Khoshelham 2012).
KINECT_V1_BASELINE_M = 0.075
KINECT_V1_DISPARITY_SUBPIXEL = 8.0
