"""Where the robots' URDFs and meshes are.

The JACO (Kinova j2n6s300) and UR5 descriptions ship with the package under
`robots/data/` (URDF + meshes, with their BSD licences next to them); the live closed
loop renders the arm's meshes and the viewer draws them. `$KINECT2HULL_ROBOTS` points
to another folder of the same layout (`kinova_j2n6s300/`, `ur5/`).
"""

from __future__ import annotations

import os
from pathlib import Path

PACKAGE_ROBOTS = Path(__file__).resolve().parent / "data"


def robots_dir() -> Path:
    """$KINECT2HULL_ROBOTS, else the descriptions shipped in the package."""
    env = os.environ.get("KINECT2HULL_ROBOTS")
    return Path(env) if env else PACKAGE_ROBOTS
