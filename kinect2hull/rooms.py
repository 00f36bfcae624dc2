"""Synthetic pose-less room frames: a corridor, a dining room with a table and chairs,
a 3 m wall. Scenes are built here and rendered with `kinect2hull.synth.render` (same
ray caster and Kinect v1 noise model as the tabletop scan).

World frame of the room scenes: z up, floor at z = 0. A rendered `RoomFrame` keeps the
true camera pose (for evaluation) but its `pose_less_camera` has identity
camera_to_world, as a real frame without a pose; `up_camera` is the true up direction
in the optical frame, the hand label a real frame would carry.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import trimesh

from .camera import Camera
from .synth import Scene, SceneObject, SynthConfig, render


def _box(name: str, centre, size, yaw_deg: float = 0.0) -> SceneObject:
    t = np.eye(4)
    c, s = np.cos(np.deg2rad(yaw_deg)), np.sin(np.deg2rad(yaw_deg))
    t[:3, :3] = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
    t[:3, 3] = centre
    mesh = trimesh.creation.box(extents=size, transform=t)
    return SceneObject(name, "box", t, {"size_m": [float(v) for v in size]}, mesh)


def _cylinder(name: str, base, radius: float, height: float) -> SceneObject:
    t = np.eye(4)
    t[:3, 3] = [base[0], base[1], base[2] + height / 2]
    mesh = trimesh.creation.cylinder(radius=radius, height=height, sections=32)
    mesh.apply_transform(t)
    return SceneObject(
        name, "cylinder", t, {"radius_m": radius, "height_m": height}, mesh
    )


def _merge(name: str, parts: list[SceneObject]) -> SceneObject:
    mesh = trimesh.util.concatenate([p.mesh for p in parts])
    return SceneObject(name, "compound", parts[0].pose, {"parts": len(parts)}, mesh)


def chair(name: str, x: float, y: float, yaw_deg: float = 0.0) -> SceneObject:
    """A chair: seat at 0.45 m, a backrest to 0.9 m, four legs (one mesh)."""
    c, s = np.cos(np.deg2rad(yaw_deg)), np.sin(np.deg2rad(yaw_deg))

    def at(dx: float, dy: float) -> tuple[float, float]:
        return x + c * dx - s * dy, y + s * dx + c * dy

    parts = [_box(f"{name}-seat", (*at(0, 0), 0.44), (0.42, 0.42, 0.03), yaw_deg)]
    parts.append(_box(f"{name}-back", (*at(0, 0.2), 0.68), (0.42, 0.03, 0.45), yaw_deg))
    for dx, dy in ((-0.19, -0.19), (0.19, -0.19), (-0.19, 0.19), (0.19, 0.19)):
        parts.append(_box(f"{name}-leg", (*at(dx, dy), 0.215), (0.03, 0.03, 0.43)))
    return _merge(name, parts)


def _floor(size=(8.0, 8.0), centre=(0.0, 0.0)) -> SceneObject:
    return _box("floor", (centre[0], centre[1], -0.01), (size[0], size[1], 0.02))


def corridor_scene(ceiling: bool = False) -> Scene:
    """A 1.6 m wide corridor along +x with two side walls, a box and a bin on the floor
    and, optionally, a ceiling at 2.4 m."""
    objs = [
        _box("wall_left", (2.5, 0.81, 1.2), (7.0, 0.02, 2.4)),
        _box("wall_right", (2.5, -0.81, 1.2), (7.0, 0.02, 2.4)),
        _box("wall_end", (5.5, 0.0, 1.2), (0.02, 1.6, 2.4)),
        _box("box", (1.6, 0.3, 0.2), (0.4, 0.3, 0.4), 10.0),
        _cylinder("bin", (2.2, -0.45, 0.0), 0.15, 0.5),
    ]
    if ceiling:
        objs.append(_box("ceiling", (2.5, 0.0, 2.41), (7.0, 1.6, 0.02)))
    table = _box("shelf", (3.0, 0.6, 0.9), (0.6, 0.3, 0.03))
    return Scene(objects=objs, table=table, floor=_floor())


def dining_scene() -> Scene:
    """A room: a 1.2 x 0.8 m table (top at 0.75 m) with a box and a bottle on it, three
    chairs, a back wall and a side wall."""
    top = 0.75
    objs = [
        _box("box", (0.05, 0.1, top + 0.06), (0.18, 0.12, 0.12), 20.0),
        _cylinder("bottle", (-0.25, -0.15, top), 0.04, 0.22),
        chair("chair0", -0.2, 0.65, 0.0),
        chair("chair1", 0.35, 0.65, 5.0),
        chair("chair2", 0.85, -0.1, 90.0),
        _box("wall_back", (0.0, 2.2, 1.3), (5.0, 0.02, 2.6)),
        _box("wall_side", (-2.0, 0.5, 1.3), (0.02, 4.0, 2.6)),
    ]
    legs = [
        _box(
            f"leg{i}", (sx * 0.55, sy * 0.35, (top - 0.03) / 2), (0.05, 0.05, top - 0.03)
        )
        for i, (sx, sy) in enumerate(((-1, -1), (1, -1), (-1, 1), (1, 1)))
    ]
    table = _merge(
        "table", [_box("top", (0.0, 0.0, top - 0.015), (1.2, 0.8, 0.03))] + legs
    )
    return Scene(objects=objs, table=table, floor=_floor())


def wall_scene() -> Scene:
    """A 3 m wide wall 3 m in front of the camera, and a box on the floor before it."""
    objs = [
        _box("wall", (3.0, 0.0, 1.3), (0.02, 3.0, 2.6)),
        _box("box", (1.3, 0.1, 0.15), (0.3, 0.3, 0.3), 30.0),
    ]
    return Scene(
        objects=objs,
        table=_box("step", (2.2, -0.8, 0.05), (0.3, 0.5, 0.1)),
        floor=_floor(),
    )


#: name -> (scene builder, camera eye, camera target, expected support kind)
ROOMS = {
    "synth_corridor": (corridor_scene, (0.0, 0.0, 1.4), (3.0, 0.0, 0.8), "floor"),
    "synth_corridor_ceiling": (
        lambda: corridor_scene(ceiling=True),
        (0.0, 0.0, 0.7),
        (3.0, 0.0, 0.9),
        "floor",
    ),
    "synth_dining": (dining_scene, (0.0, -1.3, 1.6), (0.0, 0.1, 0.6), "table"),
    "synth_wall": (wall_scene, (0.0, 0.0, 1.3), (3.0, 0.0, 0.55), "floor"),
}


@dataclass(frozen=True)
class RoomFrame:
    """A rendered room: raw depth, colour, the pose-less camera, the true pose, and
    per pixel the index of the mesh hit (-1 none; `names` order)."""

    name: str
    depth_raw: np.ndarray
    color: np.ndarray
    pose_less_camera: Camera
    camera2world: np.ndarray
    up_camera: np.ndarray
    support_kind: str
    support_height_m: float
    hit_id: np.ndarray
    names: tuple[str, ...]


def render_room(name: str, seed: int = 0, cfg: SynthConfig | None = None) -> RoomFrame:
    """Render room `name` of ROOMS (seeded) as a pose-less Kinect v1 frame."""
    if name not in ROOMS:
        raise KeyError(f"unknown room {name!r}; known: {', '.join(ROOMS)}")
    build, eye, target, kind = ROOMS[name]
    scene = build()
    base = cfg or SynthConfig()
    r = render(
        scene, replace(base, eye_m=eye, target_m=target), np.random.default_rng(seed)
    )
    c2w = r.camera.camera2world
    up_cam = c2w[:3, :3].T @ np.array([0.0, 0.0, 1.0])
    height = 0.75 if kind == "table" else 0.0
    return RoomFrame(
        name=name,
        depth_raw=r.depth_raw,
        color=r.color,
        pose_less_camera=replace(r.camera, camera2world=np.eye(4)),
        camera2world=c2w,
        up_camera=up_cam,
        support_kind=kind,
        support_height_m=height,
        hit_id=r.hit_id,
        names=tuple(o.name for o in scene.objects) + (scene.table.name, scene.floor.name),
    )
