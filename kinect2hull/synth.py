"""Simulated Kinect v1 scans of a tabletop scene with exact ground truth.

The scene is built in the world (robot base) frame: z up, table top at z = 0, the
JACO base at the origin. Depth is rendered by ray casting (Open3D RaycastingScene, CPU)
and degraded with a Kinect v1 noise model:

- axial noise sigma_z(z, theta) (Nguyen, Izadi, Lovell 2012) and lateral jitter
  sigma_L(theta) pixels on the ray direction;
- disparity quantisation (1/8 px, 7.5 cm baseline);
- missing depth where the IR projector (7.5 cm beside the camera) cannot see the point
  (shadows) and at grazing incidence;
- flying (mixed) pixels at depth edges, between foreground and background depth;
- a few speckle outliers at random depths.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import trimesh

from .camera import Camera
from .constants import KINECT_V1_BASELINE_M
from .noise import axial_sigma_m, lateral_sigma_px, quantise_disparity
from .transforms import look_at, rotation_about_axis


@dataclass(frozen=True)
class SynthConfig:
    """Simulated Kinect and scene parameters. Lengths in metres, angles in degrees."""

    width: int = 640
    """Image width (Kinect v1)."""
    height: int = 480
    """Image height (Kinect v1)."""
    fx: float = 525.0
    """Focal length in pixels (Kinect v1 factory value)."""
    fy: float = 525.0
    """Focal length in pixels."""
    eye_m: tuple[float, float, float] = (1.30, 0.25, 0.70)
    """Camera optical centre in the world frame (~1.2 m from the objects)."""
    target_m: tuple[float, float, float] = (0.45, -0.02, 0.06)
    """Point the camera looks at."""
    depth_scale: float = 1000.0
    """Raw depth units per metre written to depth.png (millimetres)."""
    noise: bool = True
    """Apply the noise model (False renders exact depth)."""
    flying_pixel_prob: float = 0.6
    """Probability that a pixel at a depth edge becomes a mixed pixel."""
    edge_jump_m: float = 0.03
    """Depth jump between neighbours that makes an edge."""
    grazing_deg: float = 82.0
    """Incidence beyond which depth goes missing (ramp over the last 8 degrees)."""
    speckle_count: int = 40
    """Random outlier pixels at random depths."""
    jitter_pos_m: float = 0.0
    """Camera position jitter (standard deviation) for recorded sequences."""
    jitter_rot_deg: float = 0.0
    """Camera orientation jitter (standard deviation) for recorded sequences."""

    def __post_init__(self) -> None:
        from .validate import GE0, GE1, GT0, Range, check_fields

        unit, angle = Range(0.0, 1.0), Range(0.0, 90.0, lo_open=True)
        check_fields(self, "synth", {
            "width": GE1, "height": GE1, "fx": GT0, "fy": GT0, "depth_scale": GT0,
            "flying_pixel_prob": unit, "edge_jump_m": GT0, "grazing_deg": angle,
            "speckle_count": GE0, "jitter_pos_m": GE0, "jitter_rot_deg": GE0,
        })  # fmt: skip
        if self.eye_m == self.target_m:
            from .errors import ConfigError

            raise ConfigError("synth eye_m: must differ from target_m")


@dataclass(frozen=True)
class SceneObject:
    """One ground-truth object: name, kind, pose (object->world), parameters, mesh.

    `mesh` is closed and outward in the world frame; for a multi-part object its
    occupancy is the union of the parts' (a boolean union where parts share a face,
    the parts' meshes side by side where they touch along a line or at a point).
    `parts` are the object's rigid parts (empty for a single solid); `boundaries` the
    true contacts between parts: dicts {"parts": [i, j], "contact": "face" | "line" |
    "point", "plane": [a, b, c, d] (separating plane, part i on the side <= 0),
    "polygon": (k, 3) contact set in the world frame}. `volume_m3` is the exact
    volume of the solid (None: the mesh's volume).
    """

    name: str
    kind: str
    pose: np.ndarray
    params: dict
    mesh: trimesh.Trimesh
    parts: tuple[SceneObject, ...] = ()
    boundaries: tuple[dict, ...] = ()
    volume_m3: float | None = None

    @property
    def volume(self) -> float:
        """Exact volume of the solid, m^3."""
        return float(self.mesh.volume if self.volume_m3 is None else self.volume_m3)

    def part_meshes(self) -> list[trimesh.Trimesh]:
        """The meshes that make up the object's surface (its parts, or itself)."""
        return [p.mesh for p in self.parts] if self.parts else [self.mesh]


@dataclass(frozen=True)
class Scene:
    """Ground truth: objects on a table, the support plane, the floor, and other
    non-object surfaces (`structures`: walls, panels) that the camera may see."""

    objects: list[SceneObject]
    table: SceneObject
    floor: SceneObject
    support_plane: np.ndarray = field(
        default_factory=lambda: np.array([0.0, 0.0, 1.0, 0.0])
    )
    structures: list[SceneObject] = field(default_factory=list)


def _pose(xyz: tuple[float, float, float], yaw_deg: float) -> np.ndarray:
    t = np.eye(4)
    t[:3, :3] = rotation_about_axis(np.array([0.0, 0.0, 1.0]), np.deg2rad(yaw_deg))
    t[:3, 3] = xyz
    return t


def bottle_profile(
    body_radius_m: float = 0.04,
    body_height_m: float = 0.16,
    shoulder_height_m: float = 0.05,
    neck_radius_m: float = 0.014,
    neck_height_m: float = 0.06,
    n_shoulder: int = 8,
) -> tuple[np.ndarray, dict]:
    """(n, 2) [r, z] profile of a bottle (body, cosine shoulder, neck), closed on the
    axis, and the z ranges of its parts."""
    z1 = body_height_m
    z2 = z1 + shoulder_height_m
    z3 = z2 + neck_height_m
    s = np.linspace(0.0, 1.0, n_shoulder + 1)[1:-1]
    shoulder_r = neck_radius_m + (body_radius_m - neck_radius_m) * 0.5 * (
        1 + np.cos(np.pi * s)
    )
    rz = [[0.0, 0.0], [body_radius_m, 0.0], [body_radius_m, z1]]
    rz += [[r, z1 + shoulder_height_m * si] for r, si in zip(shoulder_r, s, strict=True)]
    rz += [[neck_radius_m, z2], [neck_radius_m, z3], [0.0, z3]]
    parts = {"body": [0.0, z1], "shoulder": [z1, z2], "neck": [z2, z3]}
    return np.array(rz), parts


def tabletop_scene() -> Scene:
    """The box-and-bottle scene of the JACO demo (thesis chapter 2), in JACO's reach."""
    box_size = (0.12, 0.18, 0.10)
    box_pose = _pose((0.42, 0.17, box_size[2] / 2), 25.0)
    box = trimesh.creation.box(extents=box_size, transform=box_pose)
    box_obj = SceneObject(
        "box",
        "box",
        box_pose,
        {"size_m": list(box_size)},
        box,
        volume_m3=float(np.prod(box_size)),
    )

    prof, parts = bottle_profile()
    bottle_pose = _pose((0.47, -0.16, 0.0), 0.0)
    bottle = trimesh.creation.revolve(prof[::-1], sections=48, transform=bottle_pose)
    if bottle.volume < 0:
        bottle.invert()
    bottle_obj = SceneObject(
        "bottle",
        "bottle",
        bottle_pose,
        {"profile_m": prof[:, ::-1].tolist(), "parts": parts},
        bottle,
    )
    table, floor = table_and_floor((1.0, 1.0), (0.45, 0.0))
    return Scene(objects=[box_obj, bottle_obj], table=table, floor=floor)


def table_and_floor(
    size_xy_m: tuple[float, float], centre_xy_m: tuple[float, float]
) -> tuple[SceneObject, SceneObject]:
    """A 5 cm thick table (top at z = 0) and the floor 0.75 m below it."""
    table_size = (size_xy_m[0], size_xy_m[1], 0.05)
    table_pose = _pose((centre_xy_m[0], centre_xy_m[1], -table_size[2] / 2), 0.0)
    table = SceneObject(
        "table",
        "box",
        table_pose,
        {"size_m": list(table_size)},
        trimesh.creation.box(extents=table_size, transform=table_pose),
    )
    floor_pose = _pose((centre_xy_m[0], centre_xy_m[1], -0.76), 0.0)
    floor = SceneObject(
        "floor",
        "box",
        floor_pose,
        {"size_m": [6.0, 6.0, 0.02]},
        trimesh.creation.box(extents=(6.0, 6.0, 0.02), transform=floor_pose),
    )
    return table, floor


def camera_for(cfg: SynthConfig, rng: np.random.Generator | None = None) -> Camera:
    """The simulated Kinect: intrinsics and camera2world (with optional jitter)."""
    eye = np.asarray(cfg.eye_m, dtype=np.float64)
    c2w = look_at(eye, np.asarray(cfg.target_m), np.array([0.0, 0.0, 1.0]))
    if rng is not None and (cfg.jitter_pos_m > 0 or cfg.jitter_rot_deg > 0):
        axis = rng.normal(size=3)
        ang = np.deg2rad(rng.normal(0.0, cfg.jitter_rot_deg))
        c2w[:3, :3] = rotation_about_axis(axis, ang) @ c2w[:3, :3]
        c2w[:3, 3] += rng.normal(0.0, cfg.jitter_pos_m, size=3)
    return Camera(
        width=cfg.width,
        height=cfg.height,
        fx=cfg.fx,
        fy=cfg.fy,
        cx=(cfg.width - 1) / 2.0,
        cy=(cfg.height - 1) / 2.0,
        depth_scale=cfg.depth_scale,
        depth_trunc_m=4.0,
        camera2world=c2w,
    )


def scene_surfaces(scene: Scene) -> tuple[list[trimesh.Trimesh], np.ndarray, np.ndarray]:
    """Every surface the camera can see, as (meshes, object index, part index).

    Object parts come first in object order (object index i, part index within the
    object, -1 for single solids), then the table (index n), the floor (n + 1) and
    the structures (n + 2, ...), all with part index -1.
    """
    meshes, obj_idx, part_idx = [], [], []
    for i, o in enumerate(scene.objects):
        pm = o.part_meshes()
        meshes += pm
        obj_idx += [i] * len(pm)
        part_idx += list(range(len(pm))) if o.parts else [-1]
    rest = [scene.table, scene.floor, *scene.structures]
    n = len(scene.objects)
    meshes += [s.mesh for s in rest]
    obj_idx += list(range(n, n + len(rest)))
    part_idx += [-1] * len(rest)
    return meshes, np.array(obj_idx, np.int64), np.array(part_idx, np.int64)


def _raycaster(meshes) -> object:
    """Open3D raycasting scene of meshes (anything with .vertices and .faces)."""
    import open3d as o3d

    rs = o3d.t.geometry.RaycastingScene()
    for m in meshes:
        tm = o3d.t.geometry.TriangleMesh()
        tm.vertex.positions = o3d.core.Tensor(np.asarray(m.vertices, dtype=np.float32))
        tm.triangle.indices = o3d.core.Tensor(np.asarray(m.faces, dtype=np.int32))
        rs.add_triangles(tm)
    return rs


def true_hits(meshes, camera: Camera) -> tuple[np.ndarray, np.ndarray]:
    """Exact, noise-free depth and the index of the mesh hit at each pixel.

    meshes : sequence of objects with .vertices (n, 3) and .faces (m, 3), world frame
    (trimesh meshes, `GroundTruthObject`s of scene.json). Returns depth (h, w)
    float64 metres along the optical axis (0 = no hit) and ids (h, w) int64 (-1 none).
    """
    h, w = camera.height, camera.width
    rs = _raycaster(meshes)
    rays_cam = camera.ray_directions().reshape(-1, 3)
    origin = np.broadcast_to(camera.center_world, (h * w, 3))
    ans = _cast(rs, origin, rays_cam @ camera.camera2world[:3, :3].T)
    t = ans["t_hit"].astype(np.float64)
    hit = np.isfinite(t)
    depth = np.where(hit, t, 0.0).reshape(h, w)  # camera rays have z = 1
    ids = np.where(hit, ans["geometry_ids"].astype(np.int64), -1).reshape(h, w)
    return depth, ids


def true_depth(meshes, camera: Camera) -> np.ndarray:
    """(h, w) float64 exact depth in metres of `meshes` seen by `camera`, 0 = no hit."""
    return true_hits(meshes, camera)[0]


def _cast(rs, origins: np.ndarray, dirs: np.ndarray) -> dict:
    import open3d as o3d

    rays = np.concatenate([origins, dirs], axis=1).astype(np.float32)
    ans = rs.cast_rays(o3d.core.Tensor(rays))
    return {k: v.numpy() for k, v in ans.items()}


def _cast_view(rs, origin: np.ndarray, dirs_w: np.ndarray):
    """Cast camera rays: (t, normals, geometry ids, hit mask, directions, incidence)."""
    ans = _cast(rs, origin, dirs_w)
    t = ans["t_hit"].astype(np.float64)
    normals = ans["primitive_normals"].astype(np.float64)
    gid = ans["geometry_ids"].astype(np.int64)
    unit = dirs_w / np.linalg.norm(dirs_w, axis=1, keepdims=True)
    theta = np.arccos(np.clip(np.abs(np.einsum("ij,ij->i", normals, unit)), 0.0, 1.0))
    return t, normals, gid, np.isfinite(t), dirs_w, theta


@dataclass(frozen=True)
class Render:
    """A simulated frame: raw depth (h, w) uint16, colour (h, w, 3) uint8, the camera,
    the id of the object hit at each pixel (-1 none; scene object order, then
    table, floor, structures) and the part of that object (-1 none or a single
    solid)."""

    depth_raw: np.ndarray
    color: np.ndarray
    camera: Camera
    hit_id: np.ndarray
    hit_part: np.ndarray | None = None


_PALETTE = np.array(
    [[200, 120, 40], [40, 140, 60], [60, 90, 190], [190, 60, 60], [170, 150, 40]], float
)
_TABLE_RGB, _FLOOR_RGB, _STRUCTURE_RGB = (150, 150, 150), (90, 80, 70), (175, 170, 160)


def _albedo(obj_idx: np.ndarray, n_objects: int) -> np.ndarray:
    """(n_meshes + 1, 3) albedo per surface (parts take their object's colour); the
    last row is for misses."""
    rgb = []
    for i in obj_idx:
        if i < n_objects:
            rgb.append(_PALETTE[i % len(_PALETTE)])
        elif i == n_objects:
            rgb.append(_TABLE_RGB)
        elif i == n_objects + 1:
            rgb.append(_FLOOR_RGB)
        else:
            rgb.append(_STRUCTURE_RGB)
    return np.array([*rgb, _FLOOR_RGB], float)


def render(scene: Scene, cfg: SynthConfig, rng: np.random.Generator) -> Render:
    """Render one noisy Kinect v1 frame of `scene` (seeded through `rng`)."""
    cam = camera_for(cfg, rng)
    h, w = cam.height, cam.width
    meshes, obj_idx, part_idx = scene_surfaces(scene)
    rs = _raycaster(meshes)
    rays_cam = cam.ray_directions().reshape(-1, 3)
    rot = cam.camera2world[:3, :3]
    origin = np.broadcast_to(cam.center_world, (h * w, 3))
    t, normals, gid, hit, dirs_w, theta = _cast_view(rs, origin, rays_cam @ rot.T)
    if cfg.noise:
        # lateral noise: re-cast through a pixel position jittered by sigma_L(theta),
        # the incidence of the first cast
        sl = lateral_sigma_px(theta)
        rj = rays_cam.copy()
        rj[:, 0] += rng.normal(0.0, 1.0, h * w) * sl * 0.5 / cam.fx
        rj[:, 1] += rng.normal(0.0, 1.0, h * w) * sl * 0.5 / cam.fy
        t, normals, gid, hit, dirs_w, theta = _cast_view(rs, origin, rj @ rot.T)
    z = np.where(hit, t, 0.0)  # rays have z = 1 in the camera frame, so t is depth
    hit_points = origin + dirs_w * np.where(hit, t, 0.0)[:, None]
    if cfg.noise:
        # projector shadow: the IR pattern comes from 7.5 cm along the camera's -x
        proj = cam.center_world - rot[:, 0] * KINECT_V1_BASELINE_M
        to_pt = hit_points - proj
        dist = np.linalg.norm(to_pt, axis=1)
        dist_safe = np.where(hit, dist, 1.0)
        sh = _cast(rs, np.broadcast_to(proj, (h * w, 3)), to_pt / dist_safe[:, None])
        shadow = hit & (sh["t_hit"] < dist_safe - 2e-3)
        # grazing incidence: dropout probability ramps up over the last 8 degrees
        g0 = np.deg2rad(cfg.grazing_deg - 8.0)
        p_drop = np.clip((theta - g0) / np.deg2rad(8.0), 0.0, 1.0)
        grazing = hit & (rng.random(h * w) < p_drop)
        z = z + np.where(hit, rng.normal(0.0, 1.0, h * w) * axial_sigma_m(z, theta), 0.0)
        z = np.where(hit, quantise_disparity(np.maximum(z, 1e-3), cam.fx), 0.0)
        z[shadow | grazing] = 0.0
        z = z.reshape(h, w)
        z = _flying_pixels(z, cfg, rng)
        n_sp = cfg.speckle_count
        if n_sp > 0:
            idx = rng.choice(h * w, n_sp, replace=False)
            z.reshape(-1)[idx] = rng.uniform(0.5, 3.0, n_sp)
    else:
        z = z.reshape(h, w)
    z[(z < 0.4) | (z > cam.depth_trunc_m)] = 0.0
    depth_raw = np.round(z * cfg.depth_scale).astype(np.uint16)
    # colour: Lambert shading under a light above the camera
    light = np.array([0.3, 0.2, 1.0])
    light /= np.linalg.norm(light)
    shade = 0.35 + 0.65 * np.clip(np.abs(normals @ light), 0, 1)
    gid = np.where(hit, gid, len(meshes))
    alb = _albedo(obj_idx, len(scene.objects))[gid]
    col = np.where(hit[:, None], alb * shade[:, None], 0.0)
    col += rng.normal(0.0, 3.0, col.shape)
    color = np.clip(col, 0, 255).astype(np.uint8).reshape(h, w, 3)
    hit_id = np.append(obj_idx, -1)[gid].reshape(h, w)
    hit_part = np.append(part_idx, -1)[gid].reshape(h, w)
    return Render(depth_raw, color, cam, hit_id, hit_part)


def _flying_pixels(
    z: np.ndarray, cfg: SynthConfig, rng: np.random.Generator
) -> np.ndarray:
    """Replace pixels at depth edges by mixtures of the two sides (mixed pixels)."""
    out = z.copy()
    h, w = z.shape
    for axis in (0, 1):
        a = z if axis == 1 else z.T
        o = out if axis == 1 else out.T
        left, right = a[:, :-1], a[:, 1:]
        edge = (left > 0) & (right > 0) & (np.abs(left - right) > cfg.edge_jump_m)
        pick = edge & (rng.random(edge.shape) < cfg.flying_pixel_prob / 2)
        alpha = rng.uniform(0.15, 0.85, edge.shape)
        mix = alpha * left + (1 - alpha) * right
        # the far-side pixel becomes the mixed one (the sensor's footprint straddles)
        far_is_right = right > left
        rows, cols = np.nonzero(pick)
        cols_far = np.where(far_is_right[rows, cols], cols + 1, cols)
        o[rows, cols_far] = mix[rows, cols]
    return out
