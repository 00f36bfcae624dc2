"""Robot self-filter: remove the robot's own pixels from a depth image.

As MoveIt's depth self-filter (mesh_filter: link geometry rendered into the camera,
`padding` added to every surface, `scale` applied to its size), with the link
capsules of the robot model as the geometry: every capsule becomes radius
`r * scale + padding` about a segment scaled by `scale` about its midpoint, and is
ray cast into the image (`render.cast_capsules`, only on each capsule's pixel window).
A pixel is removed when

- its measured point lies inside a padded capsule (entry <= z <= exit: "model"), or
- with `shadow`, its ray passes through the unpadded capsule and it measures at or
  behind the padded entry ("shadow": for exact link geometry such a return is a mixed
  pixel or multipath; for capsules it can be real scene, so it is off by default).

Pixels in front of the padded arm (something between camera and robot) are kept, and
so are pixels seen past the padding ring beside the arm (the real scene right next to
the gripper).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..camera import Camera
from ..errors import ConfigError
from ..robots import collision_geometry, get_robot, with_base
from ..robots.dh import RobotModel
from .render import cast_capsules


@dataclass(frozen=True)
class SelfFilterConfig:
    """Self-filter geometry (MoveIt's defaults)."""

    padding_m: float = 0.01
    """Added to every capsule radius (MoveIt depth self-filter default 1 cm)."""
    scale: float = 1.0
    """Size factor of every capsule (radius and length), MoveIt default 1.0."""
    shadow: bool = False
    """Also remove returns behind the unpadded capsule (MoveIt's "shadow" label). Off
    by default: capsules are fatter than the link meshes, so the scene seen past a
    thin link but inside its capsule's silhouette is real; measured on the synthetic
    JACO, the shadow rule removed up to 10 % of an object's pixels behind the hand
    (bench/live.py). Mixed pixels at the arm's silhouette go with the flying-pixel
    filter instead."""
    geometry: str = "capsules"
    """"capsules" (the model's link capsules) or "meshes" (the URDF link meshes,
    `live.meshfilter`; robots with URDF meshes only)."""
    fingers_rad: tuple[float, float] = (0.0, 0.0)
    """Finger joints (proximal, tip) for the meshes of a JACO hand (the arm's joint
    state has 6 values)."""

    def __post_init__(self) -> None:
        if self.geometry not in ("capsules", "meshes"):
            raise ConfigError(
                f"self-filter geometry: expected capsules|meshes, got {self.geometry!r}"
            )
        if not (np.isfinite(self.padding_m) and self.padding_m >= 0):
            raise ConfigError(
                f"self-filter padding_m: must be >= 0, got {self.padding_m}"
            )
        if not (np.isfinite(self.scale) and self.scale > 0):
            raise ConfigError(f"self-filter scale: must be > 0, got {self.scale}")


@dataclass(frozen=True)
class RobotInView:
    """A robot model placed in the world: `model` with its base at `base2world`."""

    model: RobotModel
    name: str | None = None
    """The robot's name (`named`): where its URDF meshes are found."""

    @classmethod
    def named(cls, name: str, base2world: Any = None) -> RobotInView:
        model = get_robot(name)
        if base2world is not None:
            model = with_base(model, np.asarray(base2world, dtype=np.float64))
        return cls(model, name)

    def capsules_world(self, q: Any) -> tuple[np.ndarray, np.ndarray]:
        """((k, 2, 3) segment ends, (k,) radii), world frame, metres, at joints q."""
        geo = collision_geometry(self.model, np.asarray(q, dtype=np.float64))
        return geo.capsules, geo.radii


_MESH_FILTERS: dict[tuple, Any] = {}


def robot_mask(depth_m, camera: Camera, robot: RobotInView, q,
               cfg: SelfFilterConfig) -> np.ndarray:  # fmt: skip
    """(h, w) bool robot pixels at joints q with the configured geometry (the mesh
    filter is built once per robot and config)."""
    if cfg.geometry == "meshes":
        from .meshfilter import MeshSelfFilter

        key = (id(robot), cfg)
        hit = _MESH_FILTERS.get(key)
        if hit is None or hit[0] is not robot:
            if robot.name is None:
                raise ConfigError("self-filter meshes: the robot has no name (use "
                                  "RobotInView.named)")  # fmt: skip
            if len(_MESH_FILTERS) > 4:
                _MESH_FILTERS.clear()
            hit = (robot, MeshSelfFilter(robot, robot.name, cfg,
                                         fingers_rad=cfg.fingers_rad))  # fmt: skip
            _MESH_FILTERS[key] = hit
        return hit[1].mask(depth_m, camera, q)
    segs, rad = robot.capsules_world(q)
    return self_filter_mask(depth_m, camera, segs, rad, cfg)


def padded(
    segments: np.ndarray, radii: np.ndarray, cfg: SelfFilterConfig
) -> tuple[np.ndarray, np.ndarray]:
    """Capsules scaled about their midpoints and padded: (k, 2, 3), (k,)."""
    segs = np.asarray(segments, dtype=np.float64)
    mid = segs.mean(axis=1, keepdims=True)
    return mid + cfg.scale * (segs - mid), cfg.scale * np.asarray(radii) + cfg.padding_m


def _inputs(
    depth_m: np.ndarray, camera: Camera, segments_world: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The depth image checked against the camera, and the capsule segments in the
    camera (optical) frame: what both versions of the mask start from."""
    z = np.asarray(depth_m)
    if z.shape != (camera.height, camera.width):
        raise ValueError(
            f"depth_m: shape {z.shape} does not match the camera "
            f"({camera.height}, {camera.width})"
        )
    w2c = camera.world2camera
    segs = np.asarray(segments_world, dtype=np.float64)
    return z, segs @ w2c[:3, :3].T + w2c[:3, 3]


def self_filter_mask(
    depth_m: np.ndarray,
    camera: Camera,
    segments_world: np.ndarray,
    radii: np.ndarray,
    cfg: SelfFilterConfig = SelfFilterConfig(),
) -> np.ndarray:
    """(h, w) bool: the pixels of `depth_m` (metres, 0 = none) that belong to the robot.

    segments_world : (k, 2, 3) capsule segment ends, metres, world frame.
    radii : (k,) capsule radii, metres (before scale and padding).
    Compiled kernel (`_mask_kernel`); `self_filter_mask_reference` is the numpy
    version it is checked against.
    """
    from ._mask_kernel import robot_mask_kernel
    from .render import windows_of

    z, seg_cam = _inputs(depth_m, camera, segments_world)
    ps, pr = padded(seg_cam, radii, cfg)
    core_r = cfg.scale * np.asarray(radii, dtype=np.float64)
    out = np.zeros(z.shape, dtype=bool)
    robot_mask_kernel(
        np.ascontiguousarray(z, dtype=np.float64), camera.fx, camera.fy, camera.cx,
        camera.cy, np.ascontiguousarray(ps), np.ascontiguousarray(pr, dtype=np.float64),
        core_r, windows_of(camera, ps, pr), bool(cfg.shadow), out,
    )  # fmt: skip
    return out


def self_filter_mask_reference(
    depth_m: np.ndarray,
    camera: Camera,
    segments_world: np.ndarray,
    radii: np.ndarray,
    cfg: SelfFilterConfig = SelfFilterConfig(),
) -> np.ndarray:
    """(h, w) bool: the pixels of `depth_m` (metres, 0 = none) that belong to the robot.

    segments_world : (k, 2, 3) capsule segment ends, metres, world frame.
    radii : (k,) capsule radii, metres (before scale and padding).
    """
    z, seg_cam = _inputs(depth_m, camera, segments_world)
    ps, pr = padded(seg_cam, radii, cfg)
    removed = np.zeros(z.shape, dtype=bool)
    outer = cast_capsules(camera, ps, pr)
    inner = None
    if cfg.shadow:
        cs, cr = padded(seg_cam, radii, SelfFilterConfig(0.0, cfg.scale, False))
        inner = cast_capsules(camera, cs, cr)
    core = {}
    if inner is not None:
        core = dict(
            zip(inner.index, zip(inner.windows, inner.entry, strict=True), strict=True)
        )
    for k, (v0, v1, u0, u1), t_in, t_out in zip(
        outer.index, outer.windows, outer.entry, outer.exit, strict=True
    ):
        zw = z[v0:v1, u0:u1]
        valid = zw > 0
        hit = valid & (zw >= t_in) & (zw <= t_out)
        if k in core:
            (cv0, cv1, cu0, cu1), c_in = core[k]
            # the core window lies inside the padded one: place it
            sub = np.full(zw.shape, np.inf, dtype=np.float32)
            sub[cv0 - v0 : cv1 - v0, cu0 - u0 : cu1 - u0] = c_in
            hit |= valid & np.isfinite(sub) & (zw >= t_in)
        removed[v0:v1, u0:u1] |= hit
    return removed


def remove_robot(cloud, robot: RobotInView, q: Any, cfg: SelfFilterConfig):
    """(the Cloud without the robot's points, how many were removed), offline.

    Organised clouds use the depth-image filter (`self_filter_mask`); unorganised
    ones drop the points inside the padded capsules.
    """
    from ..ingest import Cloud
    from ..robots.capsules import distance_to_segments

    segs, rad = robot.capsules_world(q)
    if (
        cloud.depth_m is not None
        and len(cloud.pixel_index)
        and cloud.pixel_index.min() >= 0
    ):
        mask = self_filter_mask(cloud.depth_m, cloud.camera, segs, rad, cfg)
        drop = mask.reshape(-1)[cloud.pixel_index]
        depth = np.where(mask, 0.0, cloud.depth_m)
    else:
        ps, pr = padded(segs, rad, cfg)
        d = distance_to_segments(cloud.points_world, ps[:, 0], ps[:, 1]) - pr[None, :]
        drop = (d <= 0).any(axis=1)
        depth = cloud.depth_m
    keep = np.flatnonzero(~drop)
    sub = cloud.subset(keep)
    return Cloud(sub.points_world, sub.pixel_index, sub.colors, depth, sub.camera), int(
        drop.sum()
    )
