"""Ray-cast test scenes with exact ground truth (Open3D RaycastingScene, CPU).

A pinhole camera looks down at a table (top at z = 0) holding known meshes. Each frame
gives the depth image, per-pixel object ids and one `ObjectCloud` per object (perfect
segmentation, optionally eroded by a pixel like an edge filter does), so tests of the
convex-piece stage do not depend on the table removal and clustering stages.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import open3d as o3d
import trimesh

from kinect2hull.camera import Camera
from kinect2hull.segment import ObjectCloud
from kinect2hull.transforms import look_at, transform_points


def box_mesh(size, center_xy=(0.5, 0.0), yaw_rad=0.0) -> trimesh.Trimesh:
    m = trimesh.creation.box(extents=size)
    m.apply_translation([0, 0, size[2] / 2])
    t = trimesh.transformations.rotation_matrix(yaw_rad, [0, 0, 1])
    t[:2, 3] = center_xy
    m.apply_transform(t)
    return m


def bottle_profile(r_body=0.035, z_body=0.15, r_neck=0.013, z_shoulder=0.20, z_top=0.26):
    return np.array(
        [
            [0.0, 0.0],
            [r_body, 0.0],
            [r_body, z_body],
            [r_neck, z_shoulder],
            [r_neck, z_top],
            [0.0, z_top],
        ]
    )


def bottle_mesh(center_xy=(0.5, 0.0), sections=48, **kw) -> trimesh.Trimesh:
    m = trimesh.creation.revolve(bottle_profile(**kw), sections=sections)
    m.apply_translation([center_xy[0], center_xy[1], 0.0])
    if m.volume < 0:
        m.invert()
    return m


def l_mesh(a=0.16, b=0.16, t=0.05, depth=0.06, center_xy=(0.5, 0.0), yaw_rad=0.0):
    """L-shaped prism standing up: the L lies in the x-z plane, `depth` along y."""
    poly = np.array([[0, 0], [a, 0], [a, t], [t, t], [t, b], [0, b]], dtype=np.float64)
    n = len(poly)
    v0 = np.column_stack([poly[:, 0], np.zeros(n), poly[:, 1]])
    v1 = v0 + [0.0, depth, 0.0]
    verts = np.vstack([v0, v1])
    fan = [(3, 4, 5), (3, 5, 0), (3, 0, 1), (3, 1, 2)]
    faces = []
    for i, j, k in fan:
        faces.append((i, k, j))
        faces.append((n + i, n + j, n + k))
    for i in range(n):
        j = (i + 1) % n
        faces.append((i, j, n + j))
        faces.append((i, n + j, n + i))
    m = trimesh.Trimesh(verts, np.array(faces), process=True)
    trimesh.repair.fix_normals(m)
    m.apply_translation([-a / 2, -depth / 2, 0.0])
    tr = trimesh.transformations.rotation_matrix(yaw_rad, [0, 0, 1])
    tr[:2, 3] = center_xy
    m.apply_transform(tr)
    return m


def mug_meshes(center_xy=(0.5, 0.0), r=0.04, h=0.10, handle_r=0.03, handle_t=0.008):
    body = trimesh.creation.cylinder(radius=r, height=h, sections=48)
    body.apply_translation([center_xy[0], center_xy[1], h / 2])
    handle = trimesh.creation.torus(
        handle_r, handle_t, major_sections=48, minor_sections=12
    )
    # torus in the x-z plane (axis along y), on the +y side... placed at the body's side
    handle.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    handle.apply_translation([center_xy[0], center_xy[1] + r + handle_r - 0.01, h / 2])
    return [body, handle]


def table_mesh(size=(1.2, 1.2, 0.04), center_xy=(0.5, 0.0)) -> trimesh.Trimesh:
    m = trimesh.creation.box(extents=size)
    m.apply_translation([center_xy[0], center_xy[1], -size[2] / 2])
    return m


def kinect_camera(
    eye=(-0.35, -0.25, 0.75), target=(0.5, 0.0, 0.08), width=640, height=480
):
    c2w = look_at(np.array(eye), np.array(target), np.array([0.0, 0.0, 1.0]))
    return Camera(
        width=width,
        height=height,
        fx=525.0,
        fy=525.0,
        cx=319.5,
        cy=239.5,
        camera2world=c2w,
    )


@dataclass
class Frame:
    camera: Camera
    depth_m: np.ndarray  # (h, w) float64, 0 = no return
    ids: np.ndarray  # (h, w) int64, -1 none, 0 table, 1.. objects (group ids)
    objects: list  # list[ObjectCloud]
    meshes: list  # list[trimesh.Trimesh] ground truth, one per object group (list)
    support_plane: np.ndarray


def render(
    groups: list,
    camera: Camera | None = None,
    noise: bool = False,
    erode_px: int = 0,
    seed: int = 0,
    table: bool = True,
) -> Frame:
    """Ray-cast `groups` (each a mesh or list of meshes = one object) on a table."""
    cam = camera or kinect_camera()
    scene = o3d.t.geometry.RaycastingScene()
    gid = {}
    meshes = []
    all_groups = ([table_mesh()] if table else []) + list(groups)
    for g, grp in enumerate(all_groups):
        parts = grp if isinstance(grp, list) else [grp]
        for m in parts:
            tm = o3d.t.geometry.TriangleMesh()
            tm.vertex.positions = o3d.core.Tensor(np.asarray(m.vertices, np.float32))
            tm.triangle.indices = o3d.core.Tensor(np.asarray(m.faces, np.int32))
            gid[int(scene.add_triangles(tm))] = g if table else g + 1
        if g > 0 or not table:
            meshes.append(parts)
    rays_c = cam.ray_directions().reshape(-1, 3)
    c2w = cam.camera2world
    dirs = rays_c @ c2w[:3, :3].T
    orig = np.broadcast_to(c2w[:3, 3], dirs.shape)
    rays = o3d.core.Tensor(np.hstack([orig, dirs]).astype(np.float32))
    ans = scene.cast_rays(rays)
    t = ans["t_hit"].numpy().astype(np.float64)  # = depth z since ray z = 1
    geo = ans["geometry_ids"].numpy().astype(np.int64)
    hit = np.isfinite(t)
    ids = -np.ones(len(t), dtype=np.int64)
    ids[hit] = np.vectorize(gid.get)(geo[hit])
    z = np.where(hit, t, 0.0)
    if noise:
        rng = np.random.default_rng(seed)
        sig = 0.0012 + 0.0019 * (z - 0.4) ** 2
        z = np.where(hit, z + rng.normal(size=z.shape) * sig, 0.0)
    h, w = cam.height, cam.width
    depth = z.reshape(h, w)
    ids = ids.reshape(h, w)
    objects = []
    for o in range(1, len(meshes) + 1):
        mask = ids == o
        if erode_px > 0:
            import cv2

            k = np.ones((2 * erode_px + 1, 2 * erode_px + 1), np.uint8)
            mask = cv2.erode(mask.astype(np.uint8), k).astype(bool)
        flat = np.flatnonzero(mask.reshape(-1))
        pc = rays_c[flat] * depth.reshape(-1)[flat, None]
        pw = transform_points(c2w, pc)
        objects.append(
            ObjectCloud(points_world=pw, pixel_index=flat.astype(np.int64), object=o - 1)
        )
    return Frame(cam, depth, ids, objects, meshes, np.array([0.0, 0.0, 1.0, 0.0]))
