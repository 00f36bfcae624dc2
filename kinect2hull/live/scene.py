"""The synthetic live scene: the tabletop of `synth`, one object pushed along a path,
and the robot arm itself, rendered every frame with the Kinect v1 noise model.

The static part (table, floor, the objects that do not move) is ray cast once,
noise-free; each frame casts only the moving object and the arm, on the pixels of
their image window, composites by depth, and then applies the noise model of
`kinect2hull.noise` to the whole image: axial noise sigma_z(z, theta), disparity
quantisation, dropout at grazing incidence, flying (mixed) pixels at depth edges and
speckle. Simplifications against `synth.render` (said here, recorded in outputs):
no lateral jitter re-cast, and projector shadows only of the static scene.

The arm is drawn from its URDF link meshes (`robots_dir`: the package's `robots/data`)
placed by the URDF's own kinematics, so the self-filter (which uses the model's
capsules) is tested against independent geometry; `arm_detail="hull"` draws each
mesh's convex hull (4x faster), "full" the meshes; without meshes the capsules.
"""

from __future__ import annotations

import logging
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..camera import Camera
from ..constants import KINECT_V1_BASELINE_M
from ..errors import ConfigError
from ..noise import axial_sigma_m, quantise_disparity
from ..synth import SynthConfig, camera_for, tabletop_scene
from .render import capsule_depth

log = logging.getLogger("kinect2hull")

SCENARIOS = ("box-bottle-moving", "box-bottle-static")
ARM_ID = 10  # hit id of arm pixels (objects 0.., table, floor come first)
_MESH_ROBOTS = {
    "jaco": (
        "kinova_j2n6s300/j2n6s300_flattened.urdf",
        "kinova_j2n6s300/meshes",
        "root",
        tuple(f"j2n6s300_joint_{i}" for i in range(1, 7)),
    )
}


@dataclass(frozen=True)
class LiveSceneConfig:
    """The moving synthetic scene. Lengths in metres, times in seconds."""

    scenario: str = "box-bottle-moving"
    """"box-bottle-moving" (the bottle is pushed) or "box-bottle-static"."""
    moving_object: str = "bottle"
    """Name of the object that moves."""
    displacement_m: tuple[float, float, float] = (0.0, -0.08, 0.0)
    """Total displacement of the moving object along a straight path."""
    speed_m_s: float = 0.04
    """Push speed (the issue's bound is 5 cm/s)."""
    start_s: float = 2.0
    """Time the push starts."""
    noise: bool = True
    """Apply the Kinect noise model."""
    fingers_rad: tuple[float, float] = (0.0, 0.0)
    """JACO finger joint values (proximal, distal) of the drawn hand: (0, 0) open,
    (1.51, 2.0) closed (the contour demo's hand)."""
    arm_detail: str = "hull"
    """"hull" (convex hull of each link mesh), "full" (the meshes) or "capsules"."""
    robots_dir: str | None = None
    """Folder holding the URDFs and meshes (default $KINECT2HULL_ROBOTS or the
    descriptions shipped in the package, `robots.assets`)."""
    flying_pixel_prob: float = 0.6
    """Probability that the far pixel at a depth edge becomes a mixed pixel."""
    edge_jump_m: float = 0.03
    """Depth jump between neighbours that makes an edge."""
    speckle_count: int = 40
    """Outlier pixels at random depths per frame."""
    grazing_deg: float = 82.0
    """Incidence beyond which depth goes missing (ramp over the last 8 degrees)."""

    def __post_init__(self) -> None:
        if self.scenario not in SCENARIOS:
            raise ConfigError(
                f"synthetic scenario {self.scenario!r}: known {', '.join(SCENARIOS)}"
            )
        if not 0 < self.speed_m_s <= 0.5:
            raise ConfigError(f"speed_m_s: expected (0, 0.5], got {self.speed_m_s}")
        if self.arm_detail not in ("hull", "full", "capsules"):
            raise ConfigError(
                f"arm_detail: expected hull|full|capsules, got {self.arm_detail!r}"
            )


def default_robots_dir() -> Path:
    from ..robots.assets import robots_dir

    return robots_dir()


@dataclass(frozen=True)
class LiveRender:
    """One synthetic frame: raw uint16 depth (h, w), the exact depth (metres), the id of
    the surface hit per pixel (objects 0.., table, floor, ARM_ID arm, -1 none)."""

    depth_raw: np.ndarray
    depth_true_m: np.ndarray
    hit_id: np.ndarray
    camera: Camera


def _o3d_scene(meshes: list[tuple[np.ndarray, np.ndarray]]):
    import open3d as o3d

    rs = o3d.t.geometry.RaycastingScene()
    for v, f in meshes:
        tm = o3d.t.geometry.TriangleMesh()
        tm.vertex.positions = o3d.core.Tensor(np.ascontiguousarray(v, dtype=np.float32))
        tm.triangle.indices = o3d.core.Tensor(np.ascontiguousarray(f, dtype=np.int32))
        rs.add_triangles(tm)
    return rs


def _cast(rs, origin: np.ndarray, dirs: np.ndarray) -> tuple[np.ndarray, ...]:
    import open3d as o3d

    rays = np.zeros((len(dirs), 6), dtype=np.float32)
    rays[:, :3] = origin
    rays[:, 3:] = dirs
    ans = rs.cast_rays(o3d.core.Tensor(rays))
    t = ans["t_hit"].numpy()
    nrm = ans["primitive_normals"].numpy()
    gid = ans["geometry_ids"].numpy().astype(np.int64)
    return t, nrm, gid


def _incidence(nrm: np.ndarray, dirs: np.ndarray) -> np.ndarray:
    unit = dirs / np.linalg.norm(dirs, axis=1, keepdims=True)
    return np.arccos(np.clip(np.abs(np.einsum("ij,ij->i", nrm, unit)), 0.0, 1.0))


def load_arm_meshes(robot_name: str, robots_dir: str | None, detail: str = "hull"):
    """(chain, spec, [(link, origin, vertices, faces)]) of the robot's URDF collision
    meshes (`detail` "hull": each mesh's convex hull, "full": as is), or None (with a
    warning) when the robot has no URDF meshes under `robots_dir`."""
    spec = _MESH_ROBOTS.get(robot_name)
    root = Path(robots_dir) if robots_dir else default_robots_dir()
    if spec is None or not (root / spec[0]).is_file():
        log.warning(
            "no URDF meshes for %s under %s; using the arm's capsules (set "
            "KINECT2HULL_ROBOTS)",
            robot_name,
            root,
        )
        return None
    import trimesh

    from ..exchange.urdf_chain import read_urdf

    chain = read_urdf(root / spec[0])
    meshes = []
    for m in chain.collision_meshes:
        stem = os.path.splitext(os.path.basename(m.filename))[0]
        cand = [p for p in (root / spec[1]).iterdir() if p.stem == stem]
        if not cand:
            raise ConfigError(f"{root / spec[1]}: no mesh file for {m.filename}")
        tm = trimesh.load(cand[0], force="mesh")
        if detail == "hull":
            tm = tm.convex_hull
        v = np.asarray(tm.vertices, dtype=np.float64) * m.scale
        meshes.append((m.link, m.origin, v, np.asarray(tm.faces, dtype=np.int32)))
    return chain, spec, meshes


def arm_mesh_poses(arm, q, base2world: np.ndarray, fingers_rad=(0.0, 0.0)) -> list:
    """(4, 4) mesh -> world pose of every mesh of `arm` (`load_arm_meshes`) at the arm
    joints q, the JACO's fingers at `fingers_rad` (proximal, tip)."""
    from ..errors import DataError
    from ..exchange.urdf_chain import joint_motion

    chain, spec, meshes = arm
    values = dict(zip(spec[3], np.asarray(q, dtype=np.float64), strict=True))
    for i in (1, 2, 3):  # the JACO's three fingers (other robots have no such joints)
        values[f"j2n6s300_joint_finger_{i}"] = fingers_rad[0]
        values[f"j2n6s300_joint_finger_tip_{i}"] = fingers_rad[1]
    by_child = {j.child: j for j in chain.joints}
    # each link's pose once, from its parent's (as urdf_chain.link_transform composes)
    cache: dict[str, np.ndarray] = {spec[2]: np.asarray(base2world, dtype=np.float64)}

    def pose(link: str) -> np.ndarray:
        t = cache.get(link)
        if t is None:
            joint = by_child.get(link)
            if joint is None:
                raise DataError(f"URDF {chain.name}: link {link!r} is not below "
                                f"{spec[2]!r}")  # fmt: skip
            t = pose(joint.parent) @ joint.origin
            if joint.type != "fixed":
                t = t @ joint_motion(joint, float(values.get(joint.name, 0.0)))
            cache[link] = t
        return t

    return [pose(link) @ origin for link, origin, _, _ in meshes]


class LiveScene:
    """Renders the synthetic scene at time t with the arm at joint values q.

    Holds the precomputed static render and the arm meshes; `render` is a pure function
    of (t, q, rng) given them.
    """

    def __init__(
        self,
        cfg: LiveSceneConfig = LiveSceneConfig(),
        synth_cfg: SynthConfig | None = None,
        robot: Any = None,
        robot_name: str = "jaco",
    ) -> None:
        self.cfg = cfg
        self.camera = camera_for(synth_cfg or SynthConfig())
        self.scene = tabletop_scene()
        self.robot = robot  # RobotInView or None (no arm in view)
        names = [o.name for o in self.scene.objects]
        if cfg.scenario == "box-bottle-moving" and cfg.moving_object not in names:
            raise ConfigError(f"moving_object {cfg.moving_object!r}: not in {names}")
        self.moving = (
            names.index(cfg.moving_object)
            if cfg.scenario == "box-bottle-moving"
            else None
        )
        cam = self.camera
        self._dirs_cam = cam.ray_directions().reshape(-1, 3).astype(np.float64)
        self._dirs_w = self._dirs_cam @ cam.camera2world[:3, :3].T
        static = [
            (o.mesh.vertices, o.mesh.faces)
            for k, o in enumerate(self.scene.objects)
            if k != self.moving
        ]
        static_ids = [k for k in range(len(names)) if k != self.moving]
        static += [(self.scene.table.mesh.vertices, self.scene.table.mesh.faces)]
        static += [(self.scene.floor.mesh.vertices, self.scene.floor.mesh.faces)]
        static_ids += [len(names), len(names) + 1]
        rs = _o3d_scene(static)
        t, nrm, gid = _cast(rs, cam.center_world, self._dirs_w)
        hit = np.isfinite(t)
        self._z0 = np.where(hit, t, np.inf)
        self._th0 = np.where(hit, _incidence(nrm, self._dirs_w), 0.0)
        lut = np.array(static_ids + [-1])
        self._id0 = np.where(hit, lut[np.clip(gid, 0, len(static_ids))], -1)
        # projector shadows of the static scene (the pattern comes from -x of the camera)
        proj = cam.center_world - cam.camera2world[:3, 0] * KINECT_V1_BASELINE_M
        pts = cam.center_world + self._dirs_w * np.where(hit, t, 0.0)[:, None]
        to_pt = pts - proj
        dist = np.linalg.norm(to_pt, axis=1)
        dist = np.where(hit & (dist > 0), dist, 1.0)
        ts, _, _ = _cast(rs, proj, to_pt / dist[:, None])
        self._shadow0 = hit & (ts < dist - 2e-3)
        self._arm_meshes = self._load_arm(robot_name) if robot is not None else None
        self.arm_geometry = (
            "none"
            if robot is None
            else ("capsules" if self._arm_meshes is None else f"urdf-{cfg.arm_detail}")
        )

    # ------------------------------------------------------------------ geometry
    def _load_arm(self, robot_name: str):
        if self.cfg.arm_detail == "capsules":
            return None
        return load_arm_meshes(robot_name, self.cfg.robots_dir, self.cfg.arm_detail)

    def object_pose(self, k: int, t_s: float) -> np.ndarray:
        """(4, 4) pose of scene object k at time t_s (object -> world)."""
        pose = np.array(self.scene.objects[k].pose)
        if k == self.moving:
            pose[:3, 3] += self.displacement(t_s)
        return pose

    def displacement(self, t_s: float) -> np.ndarray:
        """(3,) displacement of the moving object at t_s, metres (0 when static)."""
        if self.moving is None:
            return np.zeros(3)
        d = np.asarray(self.cfg.displacement_m, dtype=np.float64)
        total = float(np.linalg.norm(d))
        if total == 0:
            return np.zeros(3)
        s = np.clip((t_s - self.cfg.start_s) * self.cfg.speed_m_s, 0.0, total)
        return d * (s / total)

    def object_meshes(self, t_s: float) -> list:
        """The scene objects' trimesh meshes at time t_s (world frame)."""
        out = []
        for k, o in enumerate(self.scene.objects):
            m = o.mesh.copy()
            if k == self.moving:
                m.apply_translation(self.displacement(t_s))
            out.append(m)
        return out

    def _arm_world(self, q: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
        poses = arm_mesh_poses(self._arm_meshes, q, self.robot.model.base_transform,
                               self.cfg.fingers_rad)  # fmt: skip
        return [
            (v @ t[:3, :3].T + t[:3, 3], f)
            for t, (_, _, v, f) in zip(poses, self._arm_meshes[2], strict=True)
        ]

    # ------------------------------------------------------------------ render
    def render(
        self, t_s: float, q: np.ndarray | None, rng: np.random.Generator
    ) -> LiveRender:
        """One frame at time t_s with the arm at q (ignored without a robot)."""
        cam = self.camera
        h, w = cam.height, cam.width
        z = self._z0.copy()
        th = self._th0.copy()
        ids = self._id0.copy()
        dyn: list[tuple[np.ndarray, np.ndarray]] = []
        dyn_ids: list[int] = []
        if self.moving is not None:
            m = self.scene.objects[self.moving].mesh
            dyn.append((np.asarray(m.vertices) + self.displacement(t_s), m.faces))
            dyn_ids.append(self.moving)
        if self.robot is not None and q is not None and self._arm_meshes is not None:
            arm = self._arm_world(q)
            dyn += arm
            dyn_ids += [ARM_ID] * len(arm)
        if dyn:
            self._composite(dyn, dyn_ids, z, th, ids)
        if self.robot is not None and q is not None and self._arm_meshes is None:
            segs, rad = self.robot.capsules_world(q)
            w2c = cam.world2camera
            dz, di = capsule_depth(cam, segs @ w2c[:3, :3].T + w2c[:3, 3], rad)
            dz, di = dz.reshape(-1), di.reshape(-1)
            nearer = (di >= 0) & (dz < z)
            z[nearer] = dz[nearer]
            th[nearer] = 0.3  # capsule normals are not tracked: a typical incidence
            ids[nearer] = ARM_ID
        hit = np.isfinite(z)
        z_true = np.where(hit, z, 0.0)
        ids = np.where(hit, ids, -1)
        zm = z_true.copy()
        if self.cfg.noise:
            zm = self._noise(zm, th, hit, rng)
        zm = zm.reshape(h, w)
        zm[(zm < 0.4) | (zm > cam.depth_trunc_m)] = 0.0
        raw = np.round(zm * cam.depth_scale).astype(np.uint16)
        return LiveRender(raw, z_true.reshape(h, w), ids.reshape(h, w), cam)

    def _composite(self, dyn, dyn_ids, z, th, ids) -> None:
        cam = self.camera
        allv = np.concatenate([v for v, _ in dyn])
        pc = allv @ cam.world2camera[:3, :3].T + cam.world2camera[:3, 3]
        front = pc[:, 2] > 0.05
        if not np.any(front):
            return
        if np.all(front):
            u = cam.fx * pc[:, 0] / pc[:, 2] + cam.cx
            v = cam.fy * pc[:, 1] / pc[:, 2] + cam.cy
            u0, u1 = max(int(u.min()) - 1, 0), min(int(u.max()) + 2, cam.width)
            v0, v1 = max(int(v.min()) - 1, 0), min(int(v.max()) + 2, cam.height)
        else:  # something reaches behind the camera: cast every pixel
            u0, u1, v0, v1 = 0, cam.width, 0, cam.height
        if u0 >= u1 or v0 >= v1:
            return
        pix = (
            np.arange(v0, v1)[:, None] * cam.width + np.arange(u0, u1)[None, :]
        ).reshape(-1)
        rs = _o3d_scene(dyn)
        dirs = self._dirs_w[pix]
        t, nrm, gid = _cast(rs, cam.center_world, dirs)
        nearer = np.isfinite(t) & (t < z[pix])
        sel = pix[nearer]
        z[sel] = t[nearer]
        th[sel] = _incidence(nrm[nearer], dirs[nearer])
        ids[sel] = np.asarray(dyn_ids)[gid[nearer]]

    def _noise(self, z, th, hit, rng: np.random.Generator) -> np.ndarray:
        cfg = self.cfg
        n = len(z)
        g0 = np.deg2rad(cfg.grazing_deg - 8.0)
        p_drop = np.clip((th - g0) / np.deg2rad(8.0), 0.0, 1.0)
        drop = hit & ((rng.random(n) < p_drop) | self._shadow0)
        zn = z + np.where(hit, rng.standard_normal(n) * axial_sigma_m(z, th), 0.0)
        zn = np.where(hit, quantise_disparity(np.maximum(zn, 1e-3), self.camera.fx), 0.0)
        zn[drop] = 0.0
        img = zn.reshape(self.camera.height, self.camera.width)
        img = _mixed_pixels(img, cfg.edge_jump_m, cfg.flying_pixel_prob, rng)
        if cfg.speckle_count > 0:
            idx = rng.choice(n, cfg.speckle_count, replace=False)
            img.reshape(-1)[idx] = rng.uniform(0.5, 3.0, cfg.speckle_count)
        return img.reshape(-1)


def _mixed_pixels(
    z: np.ndarray, jump_m: float, prob: float, rng: np.random.Generator
) -> np.ndarray:
    """At depth edges, the far-side pixel becomes a mixture of both sides with
    probability prob/2 per direction (the sensor footprint straddles the edge)."""
    out = z.copy()
    for axis in (0, 1):
        a = z if axis == 1 else z.T
        o = out if axis == 1 else out.T
        left, right = a[:, :-1], a[:, 1:]
        edge = (left > 0) & (right > 0) & (np.abs(left - right) > jump_m)
        rows, cols = np.nonzero(edge)
        pick = rng.random(len(rows)) < prob / 2
        rows, cols = rows[pick], cols[pick]
        alpha = rng.uniform(0.15, 0.85, len(rows))
        lv, rv = left[rows, cols], right[rows, cols]
        cols_far = np.where(rv > lv, cols + 1, cols)
        o[rows, cols_far] = alpha * lv + (1 - alpha) * rv
    return out


__all__ = ["ARM_ID", "SCENARIOS", "LiveRender", "LiveScene", "LiveSceneConfig"]
