"""Robot models as data (DH tables, limits, link capsules) and pure kinematics.

    from kinect2hull.robots import get_robot, collision_geometry
    from kinect2hull.robots.dh import forward_kinematics, jacobian, \
        points_positions_and_jacobians

    model = get_robot("jaco")
    q = model.configuration("home")
    geo = collision_geometry(model, q)      # capsules and collision points, base frame
    pos, jac = points_positions_and_jacobians(model, q, geo.point_link,
                                              model.points_local_m)

Frames and conventions: see `robots.dh`. Singularity measures and conditioning:
`robots.singularities`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import ConfigError
from .dh import (
    Capsule,
    CollisionPoint,
    DHRow,
    RobotModel,
    SingularitySpec,
    _positions,
    ee_pose,
    forward_kinematics,
    jacobian,
    point_jacobian,
    point_position,
    points_jacobians_world,
    points_positions,
    points_positions_and_jacobians,
    with_base,
)
from .jaco import JACO
from .ur5 import UR5

ROBOTS: dict[str, RobotModel] = {"jaco": JACO, "ur5": UR5}

__all__ = [
    "ROBOTS",
    "Capsule",
    "CollisionGeometry",
    "CollisionPoint",
    "DHRow",
    "RobotModel",
    "SingularitySpec",
    "collision_geometry",
    "ee_pose",
    "forward_kinematics",
    "get_robot",
    "jacobian",
    "point_jacobian",
    "point_position",
    "points_jacobians_world",
    "points_positions",
    "points_positions_and_jacobians",
    "with_base",
]


def get_robot(name: str) -> RobotModel:
    """The model registered as `name` ("jaco", "ur5"); ConfigError listing the names."""
    try:
        return ROBOTS[name]
    except (KeyError, TypeError):
        raise ConfigError(
            f"robot: unknown robot {name!r} (known: {', '.join(sorted(ROBOTS))})"
        ) from None


@dataclass(frozen=True)
class CollisionGeometry:
    """The robot's collision primitives at one configuration, base frame, metres.

    capsules : (k, 2, 3) segment end points. radii : (k,) capsule radii.
    capsule_link : (k,) int64, link index (0 = fixed base) of each capsule.
    points : (m, 3) collision points (seed §3.2.3). point_link : (m,) int64.
    point_min_distance : (m,) closest allowed approach of each point (link diameter).
    frames : (n+1, 4, 4) the FK frames they were computed from (reuse them for
        `points_jacobians_world(model, q, links, pts, frames)`).
    """

    capsules: np.ndarray
    radii: np.ndarray
    capsule_link: np.ndarray
    points: np.ndarray
    point_link: np.ndarray
    point_min_distance: np.ndarray
    frames: np.ndarray


def collision_geometry(
    model: RobotModel, q: Any, frames: np.ndarray | None = None
) -> CollisionGeometry:
    """Capsules and collision points of `model` placed at joint values q (n,).

    One FK (or the given `frames`) and a few array ops; no loop over primitives.
    """
    if frames is None:
        frames = forward_kinematics(model, q)
    k = model.capsule_links.shape[0]
    placed = _positions(frames, model.geometry_links, model.geometry_local_m)
    seg, pts = placed[: 2 * k], placed[2 * k :]
    return CollisionGeometry(
        capsules=seg.reshape(k, 2, 3),
        radii=model.capsule_radii_m,
        capsule_link=model.capsule_links,
        points=pts,
        point_link=model.point_links,
        point_min_distance=model.point_min_distance_m,
        frames=frames,
    )
