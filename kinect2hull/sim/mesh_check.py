"""Arm capsules against exact (ground-truth) meshes: did a replay touch the real objects?

The controllers only see the hulls made from a scan; a scan misses occluded parts, so
a replay with no hull penetration can still run into the real object. This check takes
the exact closed meshes of `scene.json` (world frame) and the replay's joint
trajectory and returns the signed clearance of the arm's capsules to them per cycle:
each capsule axis is sampled every `step_m`, the distance of the samples to the
triangles (Open3D RaycastingScene) minus the capsule radius is taken, negative when a
sample lies inside a mesh. The sampling can miss at most the sagitta between samples
(< step² / (8 r), 0.1 mm for 5 mm steps and 3 cm radii).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..robots import RobotModel
from ..robots.dh import forward_kinematics


def _scene(meshes: Sequence[tuple[np.ndarray, np.ndarray]]):
    import open3d as o3d

    rs = o3d.t.geometry.RaycastingScene()
    for v, f in meshes:
        rs.add_triangles(
            o3d.core.Tensor(np.asarray(v, dtype=np.float32)),
            o3d.core.Tensor(np.asarray(f, dtype=np.uint32)),
        )
    return rs, o3d


def capsule_mesh_clearance(
    model: RobotModel,
    q: np.ndarray,
    meshes: Sequence[tuple[np.ndarray, np.ndarray]],
    step_m: float = 0.005,
) -> np.ndarray:
    """(T,) smallest signed distance (m) of the arm's capsules to the meshes
    ((vertices (v, 3), faces (f, 3)) each, world frame) at each row of q (T, n)."""
    q = np.asarray(q, dtype=np.float64).reshape(-1, model.n_joints)
    if not len(q) or not len(meshes):
        return np.full(len(q), np.inf)
    seg = model.capsule_segments_local_m  # (k, 2, 3) in link frames
    links = model.capsule_links
    n_s = np.maximum(
        2, np.ceil(np.linalg.norm(seg[:, 1] - seg[:, 0], axis=1) / step_m).astype(int) + 1
    )
    t = np.concatenate([np.linspace(0.0, 1.0, n) for n in n_s])
    cap = np.repeat(np.arange(len(seg)), n_s)
    local = seg[cap, 0] + t[:, None] * (seg[cap, 1] - seg[cap, 0])  # (s, 3)
    radius = model.capsule_radii_m[cap]
    rs, o3d = _scene(meshes)
    out = np.full(len(q), np.inf)
    chunk = max(1, 200_000 // len(local))
    for a in range(0, len(q), chunk):
        frames = np.stack([forward_kinematics(model, qi) for qi in q[a : a + chunk]])
        fr = frames[:, links[cap]]  # (c, s, 4, 4)
        pts = (fr[..., :3, :3] @ local[None, :, :, None])[..., 0] + fr[..., :3, 3]
        flat = o3d.core.Tensor(pts.reshape(-1, 3).astype(np.float32))
        dist = rs.compute_distance(flat).numpy().reshape(len(pts), -1)
        inside = rs.compute_occupancy(flat).numpy().reshape(len(pts), -1) > 0.5
        signed = np.where(inside, -dist, dist) - radius[None]
        out[a : a + chunk] = signed.min(axis=1)
    return out


def penetration_events(clearance_m: np.ndarray) -> int:
    """Entries into negative clearance (a run of penetrating cycles counts once)."""
    pen = np.asarray(clearance_m) < 0
    return int(np.sum(pen[1:] & ~pen[:-1]) + (1 if pen.size and pen[0] else 0))
