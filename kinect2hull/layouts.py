"""Tabletop layouts for `synth`: random scenes in JACO's reach and named test cases.

A layout is a ground-truth `Scene` (world frame: z up, table top at z = 0, JACO base
at the origin) and the camera pose that looks at it. Object kinds:

- single solids: ``box``, ``cylinder`` (64-gon prism), ``bottle`` (revolved
  `bottle_profile`);
- two-part objects (`SceneObject.parts`, true contacts in `SceneObject.boundaries`):
  ``L`` (a low box with an upright box standing on one end, face contact),
  ``touching-boxes`` (face contact), ``standing-pair`` (a cylinder or bottle standing
  against a box face, line contact), ``leaning-pair`` (a cylinder or bottle tilted
  onto a box's top edge, point contact), ``laptop`` (a thin lid hinged on a base,
  line contact).

Random layouts draw everything from one `numpy.random.Generator`: the same seed
gives the same scene and camera.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from .synth import (
    Scene,
    SceneObject,
    _pose,
    bottle_profile,
    scene_surfaces,
    table_and_floor,
    tabletop_scene,
    true_hits,
)
from .transforms import rotation_about_axis

CYLINDER_SECTIONS = 64
"""Sides of the cylinder prism (its volume is 0.16 % below pi r^2 h)."""
BOTTLE_SECTIONS = 48
"""Sides of a revolved bottle (as the box-bottle scene)."""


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
    bearing_max_deg: float = 55.0
    """Layout centre within this angle of the base's +x axis."""
    cluster_radius_m: float = 0.18
    """Object centres within this distance of the layout centre."""
    gap_m: float = 0.01
    """Smallest horizontal gap between the footprints of different objects."""
    ring_min_m: float = 0.9
    """Camera horizontal distance from the layout centre, lower bound."""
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
    max_attempts: int = 400
    """Placement and camera draws before giving up (then an error)."""


@dataclass(frozen=True)
class Layout:
    """A scene and its camera: optical centre `eye_m` looking at `target_m` (world)."""

    name: str
    scene: Scene
    eye_m: tuple[float, float, float]
    target_m: tuple[float, float, float]


# --- solids in their own frame (z up, resting on z = 0) ------------------------------


def _box(name: str, size, local: np.ndarray) -> SceneObject:
    mesh = trimesh.creation.box(extents=size, transform=local)
    return SceneObject(
        name, "box", local, {"size_m": [float(v) for v in size]}, mesh,
        volume_m3=float(np.prod(size)),
    )  # fmt: skip


def _cylinder(name: str, radius: float, height: float, local: np.ndarray) -> SceneObject:
    n = CYLINDER_SECTIONS
    mesh = trimesh.creation.cylinder(radius=radius, height=height, sections=n)
    mesh.apply_translation((0.0, 0.0, height / 2))
    mesh.apply_transform(local)
    vol = 0.5 * n * radius**2 * np.sin(2 * np.pi / n) * height  # the n-gon prism
    params = {"radius_m": float(radius), "height_m": float(height), "sections": n}
    return SceneObject(name, "cylinder", local, params, mesh, volume_m3=float(vol))


def _bottle(name: str, dims: dict, local: np.ndarray) -> SceneObject:
    prof, zparts = bottle_profile(**dims)
    mesh = trimesh.creation.revolve(prof[::-1], sections=BOTTLE_SECTIONS, transform=local)
    if mesh.volume < 0:
        mesh.invert()
    params = {"profile_m": prof[:, ::-1].tolist(), "parts": zparts}
    return SceneObject(name, "bottle", local, params, mesh, volume_m3=float(mesh.volume))


def _rand_bottle_dims(rng: np.random.Generator) -> dict:
    return {
        "body_radius_m": float(rng.uniform(0.025, 0.045)),
        "body_height_m": float(rng.uniform(0.08, 0.16)),
        "shoulder_height_m": float(rng.uniform(0.02, 0.05)),
        "neck_radius_m": float(rng.uniform(0.010, 0.016)),
        "neck_height_m": float(rng.uniform(0.02, 0.06)),
    }


def _translate(xyz) -> np.ndarray:
    t = np.eye(4)
    t[:3, 3] = xyz
    return t


def _plane(normal, point) -> list[float]:
    n = np.asarray(normal, float)
    n = n / np.linalg.norm(n)
    return [*n.tolist(), float(-n @ np.asarray(point, float))]


def _union(meshes: list[trimesh.Trimesh]) -> trimesh.Trimesh:
    """Boolean union (manifold3d) of parts that share a face, in the object frame."""
    u = trimesh.boolean.union(meshes, engine="manifold")
    if not u.is_watertight:
        raise RuntimeError("layouts: boolean union of touching parts is not closed")
    return u


def _composite(
    kind: str, parts: list[SceneObject], boundaries: list[dict], params: dict, face: bool
) -> SceneObject:
    meshes = [p.mesh for p in parts]
    mesh = _union(meshes) if face else trimesh.util.concatenate(meshes)
    vol = float(sum(p.volume for p in parts))
    return SceneObject(
        kind, kind, np.eye(4), params, mesh, tuple(parts), tuple(boundaries), vol
    )


def make_l(low_size, upright_size) -> SceneObject:
    """L: low box (lx, w, h1) along x; upright box (t, w, h2) on its +x end."""
    lx, w, h1 = low_size
    t, _, h2 = upright_size
    low = _box("low", (lx, w, h1), _translate((0.0, 0.0, h1 / 2)))
    up = _box("upright", (t, w, h2), _translate((lx / 2 - t / 2, 0.0, h1 + h2 / 2)))
    x0, x1, y = lx / 2 - t, lx / 2, w / 2
    poly = [[x0, -y, h1], [x1, -y, h1], [x1, y, h1], [x0, y, h1]]
    b = {"parts": [0, 1], "contact": "face", "plane": _plane((0, 0, 1), (0, 0, h1)),
         "polygon": poly}  # fmt: skip
    params = {"low_size_m": [lx, w, h1], "upright_size_m": [t, w, h2]}
    return _composite("L", [low, up], [b], params, face=True)


def make_touching_boxes(size_a, size_b, offset_y: float) -> SceneObject:
    """Box a centred at the origin, box b against a's +x face, shifted by offset_y."""
    ax, ay, az = size_a
    bx, by, bz = size_b
    a = _box("box_a", size_a, _translate((0.0, 0.0, az / 2)))
    b = _box("box_b", size_b, _translate((ax / 2 + bx / 2, offset_y, bz / 2)))
    y0, y1 = max(-ay / 2, offset_y - by / 2), min(ay / 2, offset_y + by / 2)
    x, z = ax / 2, min(az, bz)
    poly = [[x, y0, 0.0], [x, y1, 0.0], [x, y1, z], [x, y0, z]]
    bd = {"parts": [0, 1], "contact": "face", "plane": _plane((1, 0, 0), (x, 0, 0)),
          "polygon": poly}  # fmt: skip
    params = {"size_a_m": list(size_a), "size_b_m": list(size_b), "offset_y_m": offset_y}
    return _composite("touching-boxes", [a, b], [bd], params, face=True)


def _round_part(kind: str, dims: dict, local: np.ndarray) -> SceneObject:
    if kind == "cylinder":
        return _cylinder("cylinder", dims["radius_m"], dims["height_m"], local)
    if kind == "bottle":
        return _bottle("bottle", dims, local)
    raise ValueError(f"layouts: unknown round part kind {kind!r}")


def _round_radius_height(kind: str, dims: dict) -> tuple[float, float]:
    """Body radius and the height of the straight body of a cylinder/bottle."""
    if kind == "cylinder":
        return dims["radius_m"], dims["height_m"]
    return dims["body_radius_m"], dims["body_height_m"]


def make_standing_pair(box_size, kind: str, dims: dict, offset_y: float) -> SceneObject:
    """A box with its +x face at x = 0 and a cylinder/bottle standing against it."""
    bx, by, bz = box_size
    box = _box("box", box_size, _translate((-bx / 2, 0.0, bz / 2)))
    r, hb = _round_radius_height(kind, dims)
    # a vertex of the revolved polygon lies on the -x side, so the contact is exact
    rnd = _round_part(kind, dims, _translate((r, offset_y, 0.0)))
    zc = min(bz, hb)
    b = {"parts": [0, 1], "contact": "line", "plane": _plane((1, 0, 0), (0, 0, 0)),
         "polygon": [[0.0, offset_y, 0.0], [0.0, offset_y, zc]]}  # fmt: skip
    params = {"box_size_m": list(box_size), "round_kind": kind, "round_dims": dims,
              "offset_y_m": offset_y}  # fmt: skip
    return _composite("standing-pair", [box, rnd], [b], params, face=False)


def make_leaning_pair(
    box_size, kind: str, dims: dict, offset_y: float, tilt_deg: float
) -> SceneObject:
    """A box with its +x face at x = 0 and a cylinder/bottle tilted by `tilt_deg`
    towards it, its bottom rim on the table and its side on the box's top edge."""
    bx, by, bz = box_size
    box = _box("box", box_size, _translate((-bx / 2, 0.0, bz / 2)))
    r, hb = _round_radius_height(kind, dims)
    a = np.deg2rad(tilt_deg)
    if bz / np.cos(a) > hb:
        raise ValueError("layouts: the box is taller than the leaning body")
    # axis (-sin a, 0, cos a); lowest rim point on the table; the generatrix through
    # it touches the edge (x = 0, z = bz)
    c0 = np.array([r * np.cos(a) + bz * np.tan(a), offset_y, r * np.sin(a)])
    local = np.eye(4)
    local[:3, :3] = rotation_about_axis(np.array([0.0, 1.0, 0.0]), -a)
    local[:3, 3] = c0
    rnd = _round_part(kind, dims, local)
    u = np.array([np.cos(a), 0.0, np.sin(a)])
    edge = [0.0, offset_y, bz]
    b = {"parts": [0, 1], "contact": "point", "plane": _plane(u, edge),
         "polygon": [edge]}  # fmt: skip
    params = {"box_size_m": list(box_size), "round_kind": kind, "round_dims": dims,
              "offset_y_m": offset_y, "tilt_deg": tilt_deg}  # fmt: skip
    return _composite("leaning-pair", [box, rnd], [b], params, face=False)


def make_laptop(base_size, lid_thickness: float, open_deg: float) -> SceneObject:
    """A laptop: base (d along x, w, h) and a lid hinged on the base's -x top edge,
    opened by `open_deg` (90 = upright, more leans back)."""
    d, w, h = base_size
    base = _box("base", base_size, _translate((0.0, 0.0, h / 2)))
    beta = np.deg2rad(open_deg - 90.0)
    lid_local = np.eye(4)
    lid_local[:3, :3] = rotation_about_axis(np.array([0.0, 1.0, 0.0]), -beta)
    lid_local[:3, 3] = (-d / 2, 0.0, h)
    # the lid box in its hinge frame: thickness towards -x, up along +z
    hinge2box = _translate((-lid_thickness / 2, 0.0, d / 2))
    lid = _box("lid", (lid_thickness, w, d), lid_local @ hinge2box)
    b = {"parts": [0, 1], "contact": "line", "plane": _plane((-1, 0, 0), (-d / 2, 0, 0)),
         "polygon": [[-d / 2, -w / 2, h], [-d / 2, w / 2, h]]}  # fmt: skip
    params = {"base_size_m": list(base_size), "lid_thickness_m": lid_thickness,
              "open_deg": open_deg}  # fmt: skip
    return _composite("laptop", [base, lid], [b], params, face=False)


def place(obj: SceneObject, name: str, xy, yaw_deg: float) -> SceneObject:
    """`obj` (built in its own frame) moved onto the table at `xy` with `yaw_deg`."""
    pose = _pose((float(xy[0]), float(xy[1]), 0.0), float(yaw_deg))

    def moved(o: SceneObject, nm: str) -> SceneObject:
        m = o.mesh.copy()
        m.apply_transform(pose)
        return SceneObject(nm, o.kind, pose @ o.pose, o.params, m, volume_m3=o.volume_m3)

    parts = tuple(moved(p, f"{name}/{p.name}") for p in obj.parts)
    bds = []
    for b in obj.boundaries:
        n = pose[:3, :3] @ np.asarray(b["plane"][:3])
        poly = np.asarray(b["polygon"], float) @ pose[:3, :3].T + pose[:3, 3]
        bds.append({**b, "plane": _plane(n, poly[0]), "polygon": poly.tolist()})
    m = obj.mesh.copy()
    m.apply_transform(pose)
    return SceneObject(
        name, obj.kind, pose @ obj.pose, obj.params, m, parts, tuple(bds), obj.volume_m3
    )


# --- random layouts -------------------------------------------------------------------


def _rand_box(rng, lo=0.04, hi=0.20, hlo=0.03, hhi=0.20) -> tuple[float, float, float]:
    return (float(rng.uniform(lo, hi)), float(rng.uniform(lo, hi)),
            float(rng.uniform(hlo, hhi)))  # fmt: skip


def random_object(rng: np.random.Generator, kind: str) -> SceneObject:
    """One object of `kind` with random realistic dimensions, in its own frame."""
    if kind == "box":
        s = _rand_box(rng)
        return _box("box", s, _translate((0.0, 0.0, s[2] / 2)))
    if kind == "cylinder":
        r, h = float(rng.uniform(0.02, 0.06)), float(rng.uniform(0.05, 0.20))
        return _cylinder("cylinder", r, h, np.eye(4))
    if kind == "bottle":
        return _bottle("bottle", _rand_bottle_dims(rng), np.eye(4))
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
        r, hb = _round_radius_height(rk, dims)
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
    return bool(np.all(rho >= cfg.reach_min_m) and np.all(rho <= cfg.reach_max_m))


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
    return (float(target[0] + ring * np.cos(az)), float(target[1] + ring * np.sin(az)),
            float(target[2] + ring * np.tan(elev)))  # fmt: skip


def check_camera(eye, target, cfg: LayoutConfig):
    """The coarse visibility-check camera of `cfg` at `eye` looking at `target`."""
    from .camera import Camera
    from .transforms import look_at

    w, h = cfg.check_width, cfg.check_height
    c2w = look_at(np.asarray(eye), np.asarray(target), np.array([0.0, 0.0, 1.0]))
    return Camera(width=w, height=h, fx=cfg.check_fx, fy=cfg.check_fx,
                  cx=(w - 1) / 2.0, cy=(h - 1) / 2.0, depth_scale=1000.0,
                  depth_trunc_m=4.0, camera2world=c2w)  # fmt: skip


def visible_pixels(scene: Scene, camera) -> np.ndarray:
    """(n_objects,) pixels of each object seen by `camera` (exact depth)."""
    meshes, obj_idx, _ = scene_surfaces(scene)
    _, ids = true_hits(meshes, camera)
    hit_obj = np.append(obj_idx, -1)[ids.ravel()]
    return np.bincount(hit_obj[hit_obj >= 0], minlength=len(obj_idx))[
        : len(scene.objects)
    ]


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
    return bool(np.all(visible_pixels(scene, cam) >= cfg.min_visible_px))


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
