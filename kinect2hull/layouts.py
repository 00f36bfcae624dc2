"""Tabletop layouts for `synth`: random scenes in JACO's reach and named test cases.

A layout is a ground-truth `Scene` (world frame: z up, table top at z = 0, JACO base
at the origin) and the camera pose that looks at it. Object kinds:

- single solids: ``box``, ``cylinder`` (64-gon prism), ``bottle`` (revolved
  `bottle_profile`);
- two-part objects (built in `solids`; `SceneObject.parts`, true contacts in
  `SceneObject.boundaries`): ``L`` (a low box with an upright box standing on one
  end, face contact), ``touching-boxes`` (face contact), ``standing-pair`` (a
  cylinder or bottle standing against a box face, line contact), ``leaning-pair`` (a
  cylinder or bottle tilted onto a box's top edge, point contact), ``laptop`` (a thin
  lid hinged on a base, line contact).

Random layouts draw everything from one `numpy.random.Generator`: the same seed
gives the same scene and camera.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import trimesh

from .solids import (
    bottle_solid,
    box_solid,
    cylinder_solid,
    make_l,
    make_laptop,
    make_leaning_pair,
    make_standing_pair,
    make_touching_boxes,
    place,
    round_radius_height,
    translation,
)
from .synth import (
    Scene,
    SceneObject,
    SynthConfig,
    scene_surfaces,
    table_and_floor,
    tabletop_scene,
    true_hits,
)


@dataclass(frozen=True)
class LayoutConfig:
    """Random layout parameters. Lengths in metres, angles in degrees."""

    n_objects_min: int = 1
    """Fewest objects drawn."""
    n_objects_max: int = 5
    """Most objects drawn (fewer when they do not fit)."""
    kinds: tuple[str, ...] = (
        "box",
        "cylinder",
        "bottle",
        "L",
        "touching-boxes",
        "standing-pair",
        "leaning-pair",
    )
    """Object kinds drawn uniformly."""
    reach_min_m: float = 0.35
    """Every object point at least this far (horizontally) from the robot base."""
    reach_max_m: float = 0.75
    """... and at most this far (JACO's reach)."""
    min_x_m: float = 0.05
    """Every object point in front of the robot: world x at least this."""
    bearing_max_deg: float = 55.0
    """Layout centre within this angle of the base's +x axis."""
    cluster_radius_m: float = 0.18
    """Object centres within this distance of the layout centre."""
    gap_m: float = 0.03
    """Smallest horizontal gap between the footprints of different objects (touching
    objects are the two-part kinds, whose contacts are known)."""
    ring_min_m: float = 0.9
    """Camera distance from the layout centre (along its line of sight), lower bound:
    a Kinect 0.9-1.6 m from what it looks at, like the sample scan's 1.2 m."""
    ring_max_m: float = 1.6
    """... upper bound."""
    elevation_min_deg: float = 25.0
    """Camera elevation above the layout centre, lower bound."""
    elevation_max_deg: float = 60.0
    """... upper bound."""
    robot_side_deg: float = 40.0
    """No camera within this azimuth of the direction from the layout to the robot
    base (the arm would fill the view there)."""
    range_min_m: float = 0.5
    """Every object point at least this far from the camera (Kinect v1 near range)."""
    range_max_m: float = 3.0
    """... and at most this far."""
    check_width: int = 160
    """Image width of the visibility check (same field of view as the Kinect)."""
    check_height: int = 120
    """Image height of the visibility check."""
    check_fx: float = 131.25
    """Focal length of the visibility check, pixels (Kinect's 525 at 1/4 size)."""
    frame_margin_px: float = 4.0
    """Every object vertex at least this far inside the check image."""
    min_visible_px: int = 15
    """Pixels of each object that must be visible in the check image."""
    min_visible_part_px: int = 6
    """Pixels of each part of a two-part object that must be visible (no part wholly
    hidden behind its partner)."""
    max_attempts: int = 400
    """Placement and camera draws before giving up (then an error)."""


@dataclass(frozen=True)
class Layout:
    """A scene and its camera: optical centre `eye_m` looking at `target_m` (world)."""

    name: str
    scene: Scene
    eye_m: tuple[float, float, float]
    target_m: tuple[float, float, float]

    def synth_config(self, cfg: SynthConfig | None = None) -> SynthConfig:
        """`cfg` (default `SynthConfig()`) with this layout's camera pose."""
        return dataclasses.replace(
            cfg or SynthConfig(), eye_m=self.eye_m, target_m=self.target_m
        )


def _rand_bottle_dims(rng: np.random.Generator) -> dict:
    return {
        "body_radius_m": float(rng.uniform(0.025, 0.045)),
        "body_height_m": float(rng.uniform(0.08, 0.16)),
        "shoulder_height_m": float(rng.uniform(0.02, 0.05)),
        "neck_radius_m": float(rng.uniform(0.010, 0.016)),
        "neck_height_m": float(rng.uniform(0.02, 0.06)),
    }


# --- random layouts -------------------------------------------------------------------


def _rand_box(rng, lo=0.04, hi=0.20, hlo=0.03, hhi=0.20) -> tuple[float, float, float]:
    return (float(rng.uniform(lo, hi)), float(rng.uniform(lo, hi)),
            float(rng.uniform(hlo, hhi)))  # fmt: skip


def random_object(rng: np.random.Generator, kind: str) -> SceneObject:
    """One object of `kind` with random realistic dimensions, in its own frame."""
    if kind == "box":
        s = _rand_box(rng)
        return box_solid("box", s, translation((0.0, 0.0, s[2] / 2)))
    if kind == "cylinder":
        r, h = float(rng.uniform(0.02, 0.06)), float(rng.uniform(0.05, 0.20))
        return cylinder_solid("cylinder", r, h, np.eye(4))
    if kind == "bottle":
        return bottle_solid("bottle", _rand_bottle_dims(rng), np.eye(4))
    if kind == "L":
        lx, w = float(rng.uniform(0.12, 0.20)), float(rng.uniform(0.05, 0.12))
        h1, t = float(rng.uniform(0.03, 0.06)), float(rng.uniform(0.03, 0.06))
        return make_l((lx, w, h1), (t, w, float(rng.uniform(0.06, 0.15))))
    if kind == "touching-boxes":
        a, b = _rand_box(rng, 0.05, 0.15), _rand_box(rng, 0.05, 0.15)
        lim = max((a[1] + b[1]) / 2 - 0.03, 0.0)
        return make_touching_boxes(a, b, float(rng.uniform(-lim, lim)))
    if kind in ("standing-pair", "leaning-pair"):
        rk = "bottle" if rng.random() < 0.5 else "cylinder"
        if rk == "bottle":
            dims = _rand_bottle_dims(rng)
        else:
            dims = {"radius_m": float(rng.uniform(0.02, 0.05)),
                    "height_m": float(rng.uniform(0.08, 0.20))}  # fmt: skip
        r, hb = round_radius_height(rk, dims)
        bx, by = float(rng.uniform(0.06, 0.16)), float(rng.uniform(0.08, 0.18))
        off = float(rng.uniform(-1.0, 1.0)) * (by / 2 - r) * 0.8
        if kind == "standing-pair":
            return make_standing_pair((bx, by, float(rng.uniform(0.04, 0.16))), rk,
                                      dims, off)  # fmt: skip
        tilt = float(rng.uniform(10.0, 25.0))
        bz = float(rng.uniform(0.4, 0.8)) * hb * np.cos(np.deg2rad(tilt))
        return make_leaning_pair((bx, by, bz), rk, dims, off, tilt)
    raise ValueError(f"layouts: unknown object kind {kind!r}")


def _footprint(mesh: trimesh.Trimesh):
    from shapely.geometry import MultiPoint

    return MultiPoint(np.asarray(mesh.vertices)[:, :2]).convex_hull


def _in_reach(mesh: trimesh.Trimesh, cfg: LayoutConfig) -> bool:
    v = np.asarray(mesh.vertices)
    rho = np.hypot(v[:, 0], v[:, 1])
    ok = np.all(rho >= cfg.reach_min_m) and np.all(rho <= cfg.reach_max_m)
    return bool(ok and np.all(v[:, 0] >= cfg.min_x_m))


def random_layout(
    rng: np.random.Generator, cfg: LayoutConfig | None = None, name: str = "random"
) -> Layout:
    """A random tabletop: 1-5 objects in reach without interpenetration, and a camera
    on a ring around them from which every object is in view and partly visible."""
    cfg = cfg or LayoutConfig()
    for _ in range(cfg.max_attempts):
        objects = _random_objects(rng, cfg)
        if not objects:
            continue
        table, floor = table_and_floor((1.3, 1.8), (0.45, 0.0))
        scene = Scene(objects=objects, table=table, floor=floor)
        centre = np.mean([o.mesh.bounds.mean(axis=0) for o in objects], axis=0)
        target = (float(centre[0]), float(centre[1]), 0.05)
        for _ in range(20):
            eye = _random_eye(rng, cfg, target)
            if _camera_ok(scene, eye, target, cfg):
                return Layout(name, scene, eye, target)
    raise RuntimeError(
        f"layouts: no valid random layout in {cfg.max_attempts} attempts "
        "(reach, ring or visibility bounds too tight)"
    )


def _random_objects(rng: np.random.Generator, cfg: LayoutConfig) -> list[SceneObject]:
    n = int(rng.integers(cfg.n_objects_min, cfg.n_objects_max + 1))
    bearing = np.deg2rad(rng.uniform(-cfg.bearing_max_deg, cfg.bearing_max_deg))
    rho_c = rng.uniform(cfg.reach_min_m + 0.12, cfg.reach_max_m - 0.12)
    c = rho_c * np.array([np.cos(bearing), np.sin(bearing)])
    placed: list[SceneObject] = []
    shapes = []
    for _ in range(8 * n):
        if len(placed) == n:
            break
        kind = cfg.kinds[int(rng.integers(len(cfg.kinds)))]
        obj = random_object(rng, kind)
        for _ in range(30):
            rr = cfg.cluster_radius_m * np.sqrt(rng.random()) if placed else 0.05
            phi = rng.uniform(0, 2 * np.pi)
            xy = c + rr * np.array([np.cos(phi), np.sin(phi)])
            cand = place(obj, f"{kind}_{len(placed)}", xy, rng.uniform(0.0, 360.0))
            if not _in_reach(cand.mesh, cfg):
                continue
            fp = _footprint(cand.mesh)
            if all(fp.distance(s) >= cfg.gap_m for s in shapes):
                placed.append(cand)
                shapes.append(fp)
                break
    return placed


def _random_eye(rng, cfg: LayoutConfig, target) -> tuple[float, float, float]:
    # azimuth measured from the direction layout -> base, outside +-robot_side_deg
    side = np.deg2rad(cfg.robot_side_deg)
    az = np.arctan2(-target[1], -target[0]) + rng.uniform(side, 2 * np.pi - side)
    ring = rng.uniform(cfg.ring_min_m, cfg.ring_max_m)
    elev = np.deg2rad(rng.uniform(cfg.elevation_min_deg, cfg.elevation_max_deg))
    flat = ring * np.cos(elev)
    return (float(target[0] + flat * np.cos(az)), float(target[1] + flat * np.sin(az)),
            float(target[2] + ring * np.sin(elev)))  # fmt: skip


def check_camera(eye, target, cfg: LayoutConfig):
    """The coarse visibility-check camera of `cfg` at `eye` looking at `target`."""
    from .camera import Camera
    from .transforms import look_at

    w, h = cfg.check_width, cfg.check_height
    c2w = look_at(np.asarray(eye), np.asarray(target), np.array([0.0, 0.0, 1.0]))
    return Camera(width=w, height=h, fx=cfg.check_fx, fy=cfg.check_fx,
                  cx=(w - 1) / 2.0, cy=(h - 1) / 2.0, depth_scale=1000.0,
                  depth_trunc_m=4.0, camera2world=c2w)  # fmt: skip


def visible_pixels(scene: Scene, camera) -> tuple[np.ndarray, list[np.ndarray]]:
    """Pixels seen by `camera` (exact depth): (n_objects,) per object, and per object
    an array of pixels per part (empty for single solids)."""
    meshes, obj_idx, part_idx = scene_surfaces(scene)
    _, ids = true_hits(meshes, camera)
    per_mesh = np.bincount(ids[ids >= 0], minlength=len(meshes))
    n = len(scene.objects)
    per_obj = np.bincount(obj_idx, weights=per_mesh, minlength=n)[:n].astype(np.int64)
    per_part = [
        per_mesh[(obj_idx == i) & (part_idx >= 0)] for i in range(n)
    ]  # parts are listed in order
    return per_obj, per_part


def _camera_ok(scene: Scene, eye, target, cfg: LayoutConfig) -> bool:
    cam = check_camera(eye, target, cfg)
    w2c = np.linalg.inv(cam.camera2world)
    for o in scene.objects:
        v = np.asarray(o.mesh.vertices)
        dist = np.linalg.norm(v - np.asarray(eye), axis=1)
        if dist.min() < cfg.range_min_m or dist.max() > cfg.range_max_m:
            return False
        u, vv, z = cam.project(v @ w2c[:3, :3].T + w2c[:3, 3])
        m = cfg.frame_margin_px
        if np.any(z <= 0) or np.any((u < m) | (u > cam.width - 1 - m)):
            return False
        if np.any((vv < m) | (vv > cam.height - 1 - m)):
            return False
    per_obj, per_part = visible_pixels(scene, cam)
    if np.any(per_obj < cfg.min_visible_px):
        return False
    return all(np.all(p >= cfg.min_visible_part_px) for p in per_part)


# --- named layouts --------------------------------------------------------------------

NAMED_LAYOUTS = ("box-bottle", "occluder", "l-endon", "touching-boxes", "box-wall",
                 "laptop")  # fmt: skip
"""Fixed layouts (`named_layout`); "box-bottle" is the JACO demo scene."""
LAYOUT_NAMES = (*NAMED_LAYOUTS, "random")
"""Names `synth --layout` accepts."""


def named_layout(name: str) -> Layout:
    """The fixed layout `name` (one of NAMED_LAYOUTS) with its camera."""
    from .layouts_named import build_named

    if name not in NAMED_LAYOUTS:
        raise ValueError(
            f"layouts: unknown layout {name!r} (choose from {', '.join(LAYOUT_NAMES)})"
        )
    return build_named(name)


def layout_for(name: str, rng: np.random.Generator, cfg: LayoutConfig | None = None):
    """The named layout `name`, or a random one drawn from `rng` for "random"."""
    if name == "random":
        return random_layout(rng, cfg)
    return named_layout(name)


__all__ = [
    "LAYOUT_NAMES",
    "Layout",
    "LayoutConfig",
    "layout_for",
    "make_l",
    "make_laptop",
    "make_leaning_pair",
    "make_standing_pair",
    "make_touching_boxes",
    "named_layout",
    "place",
    "random_layout",
    "random_object",
    "tabletop_scene",
    "visible_pixels",
]
