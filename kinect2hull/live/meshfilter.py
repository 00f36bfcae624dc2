"""Robot self-filter with the URDF link meshes (MoveIt's mesh_filter geometry).

Each collision mesh of the URDF, scaled by `scale` about its centroid, is bounded by
the polytope of its `DOP_DIRECTIONS` supporting planes along fixed directions (a
discrete-orientation polytope: a superset of the mesh's convex hull, so nothing of the
link is missed, with a few dozen faces instead of the hull's thousands), padded by
moving every plane outward by `padding` (the padded polytope contains the mesh grown
by `padding` in every direction). A pixel is removed when its measured point
lies inside a padded link polytope at the frame's joint state: as the capsule filter's
"model" rule, with tighter geometry (a capsule is fatter than the link, most of all
around the fingers and the wrist). The test runs per link on the pixel window of the
link's bounding sphere, with an early exit on the first face the point is outside
of (`hull_mask_kernel`, numba); `mesh_mask_reference` is the numpy version it is
checked against.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..camera import Camera
from ..errors import ConfigError
from .render import windows_of
from .selffilter import RobotInView, SelfFilterConfig

DOP_DIRECTIONS = 64  # supporting planes per link polytope


def dop_directions(n: int) -> np.ndarray:
    """(n, 3) unit directions spread evenly over the sphere (Fibonacci lattice,
    deterministic), with the 6 axis directions first."""
    k = np.arange(n - 6) + 0.5
    phi = np.arccos(1.0 - 2.0 * k / (n - 6))
    theta = np.pi * (1.0 + 5.0**0.5) * k
    fib = np.column_stack(
        [np.cos(theta) * np.sin(phi), np.sin(theta) * np.sin(phi), np.cos(phi)]
    )
    return np.vstack([np.eye(3), -np.eye(3), fib])


@njit(cache=True)
def hull_mask_kernel(z, fx, fy, cx, cy, planes, nplanes, centers, radii, windows, out):
    """out |= pixels whose point (optical frame) is inside one of the padded link
    polytopes (planes (m, P, 4), inside n.p + d <= 0; only nplanes[k] rows used)."""
    for k in range(planes.shape[0]):
        v0, v1, u0, u1 = windows[k, 0], windows[k, 1], windows[k, 2], windows[k, 3]
        c0, c1, c2 = centers[k, 0], centers[k, 1], centers[k, 2]
        r2 = radii[k] * radii[k]
        for v in range(v0, v1):
            y = (v - cy) / fy
            for u in range(u0, u1):
                if out[v, u]:
                    continue
                zz = z[v, u]
                if zz <= 0.0:
                    continue
                px = (u - cx) / fx * zz
                py = y * zz
                dx, dy, dz = px - c0, py - c1, zz - c2
                if dx * dx + dy * dy + dz * dz > r2:
                    continue
                inside = True
                for j in range(nplanes[k]):
                    if (planes[k, j, 0] * px + planes[k, j, 1] * py
                            + planes[k, j, 2] * zz + planes[k, j, 3]) > 0.0:  # fmt: skip
                        inside = False
                        break
                if inside:
                    out[v, u] = True


class MeshSelfFilter:
    """The padded link polytopes of a robot's URDF meshes (see the module doc).

    Raises ConfigError when the robot has no URDF meshes (use the capsule filter)."""

    def __init__(
        self,
        robot: RobotInView,
        robot_name: str,
        cfg: SelfFilterConfig | None = None,
        robots_dir: str | None = None,
        fingers_rad: tuple[float, float] = (0.0, 0.0),
    ) -> None:
        from .scene import load_arm_meshes

        cfg = SelfFilterConfig() if cfg is None else cfg
        arm = load_arm_meshes(robot_name, robots_dir, "hull")
        if arm is None:
            raise ConfigError(
                f"self-filter meshes: no URDF meshes for {robot_name} (use capsules)"
            )
        self.robot, self.arm, self.cfg, self.fingers = robot, arm, cfg, fingers_rad
        planes, centers, radii = [], [], []
        dirs = dop_directions(DOP_DIRECTIONS)
        for _, _, v, _ in arm[2]:
            c = v.mean(axis=0)
            vs = c + cfg.scale * (v - c)
            # n.x <= max_v n.v + padding for every direction n (inside: n.x + d <= 0)
            eq = np.column_stack([dirs, -(vs @ dirs.T).max(axis=0) - cfg.padding_m])
            planes.append(eq)
            centers.append(c)
            radii.append(float(np.max(np.linalg.norm(vs - c, axis=1))) + cfg.padding_m)
        p_max = max(len(p) for p in planes)
        self._planes = np.zeros((len(planes), p_max, 4))
        for k, p in enumerate(planes):
            self._planes[k, : len(p)] = p
        self._nplanes = np.array([len(p) for p in planes], dtype=np.int64)
        self._centers = np.array(centers)
        self._radii = np.array(radii)

    def polytopes_camera(self, camera: Camera, q) -> tuple[np.ndarray, np.ndarray]:
        """(planes (m, P, 4), centres (m, 3)) of the padded link polytopes in the
        camera's optical frame at joints q."""
        from .scene import arm_mesh_poses

        poses = arm_mesh_poses(self.arm, q, self.robot.model.base_transform,
                               self.fingers)  # fmt: skip
        w2c = camera.world2camera
        planes = np.empty_like(self._planes)
        centers = np.empty_like(self._centers)
        for k, t in enumerate(poses):
            m2c = w2c @ t
            rot, tr = m2c[:3, :3], m2c[:3, 3]
            n = self._planes[k, :, :3] @ rot.T
            planes[k, :, :3] = n
            planes[k, :, 3] = self._planes[k, :, 3] - n @ tr
            centers[k] = rot @ self._centers[k] + tr
        return planes, centers

    def mask(self, depth_m: np.ndarray, camera: Camera, q) -> np.ndarray:
        """(h, w) bool: the pixels of `depth_m` (metres, 0 = none) on the robot."""
        z = np.ascontiguousarray(depth_m, dtype=np.float64)
        if z.shape != (camera.height, camera.width):
            raise ValueError(
                f"depth_m: shape {z.shape} does not match the camera "
                f"({camera.height}, {camera.width})"
            )
        planes, centers = self.polytopes_camera(camera, q)
        segs = np.repeat(centers[:, None, :], 2, axis=1)
        out = np.zeros(z.shape, dtype=bool)
        hull_mask_kernel(z, camera.fx, camera.fy, camera.cx, camera.cy, planes,
                         self._nplanes, centers, self._radii,
                         windows_of(camera, segs, self._radii), out)  # fmt: skip
        return out


def mesh_mask_reference(flt: MeshSelfFilter, depth_m, camera: Camera, q) -> np.ndarray:
    """The numpy version of `MeshSelfFilter.mask` (every pixel against every link)."""
    z = np.asarray(depth_m, dtype=np.float64)
    planes, _ = flt.polytopes_camera(camera, q)
    rays = camera.ray_directions().reshape(-1, 3)
    p = rays * z.reshape(-1, 1)
    valid = z.reshape(-1) > 0
    out = np.zeros(len(p), dtype=bool)
    for k in range(len(planes)):
        eq = planes[k, : flt._nplanes[k]]
        out |= valid & np.all(p @ eq[:, :3].T + eq[:, 3] <= 0.0, axis=1)
    return out.reshape(z.shape)
