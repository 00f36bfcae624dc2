"""Ground-truth solids for synth layouts, built in their own frame (z up, resting on
z = 0) and placed on the table: boxes, cylinders (64-gon prisms), revolved bottles,
and two-part objects with their true part contacts (`SceneObject.boundaries`).
"""

from __future__ import annotations

import numpy as np
import trimesh

from .synth import SceneObject, _pose, bottle_profile
from .transforms import rotation_about_axis

CYLINDER_SECTIONS = 64
"""Sides of the cylinder prism (its volume is 0.16 % below pi r^2 h)."""
BOTTLE_SECTIONS = 48
"""Sides of a revolved bottle (as the box-bottle scene)."""


def box_solid(name: str, size, local: np.ndarray) -> SceneObject:
    """A box of `size` (x, y, z extents) centred at `local` (object frame)."""
    mesh = trimesh.creation.box(extents=size, transform=local)
    return SceneObject(
        name,
        "box",
        local,
        {"size_m": [float(v) for v in size]},
        mesh,
        volume_m3=float(np.prod(size)),
    )


def cylinder_solid(
    name: str, radius: float, height: float, local: np.ndarray
) -> SceneObject:
    """A cylinder prism standing on its base at `local` (base centre)."""
    n = CYLINDER_SECTIONS
    mesh = trimesh.creation.cylinder(radius=radius, height=height, sections=n)
    mesh.apply_translation((0.0, 0.0, height / 2))
    mesh.apply_transform(local)
    vol = 0.5 * n * radius**2 * np.sin(2 * np.pi / n) * height  # the n-gon prism
    params = {"radius_m": float(radius), "height_m": float(height), "sections": n}
    return SceneObject(name, "cylinder", local, params, mesh, volume_m3=float(vol))


def bottle_solid(name: str, dims: dict, local: np.ndarray) -> SceneObject:
    """A revolved `bottle_profile(**dims)` standing at `local` (bottom centre)."""
    prof, zparts = bottle_profile(**dims)
    mesh = trimesh.creation.revolve(prof[::-1], sections=BOTTLE_SECTIONS, transform=local)
    if mesh.volume < 0:
        mesh.invert()
    params = {"profile_m": prof[:, ::-1].tolist(), "parts": zparts}
    return SceneObject(name, "bottle", local, params, mesh, volume_m3=float(mesh.volume))


def translation(xyz) -> np.ndarray:
    t = np.eye(4)
    t[:3, 3] = xyz
    return t


def plane_through(normal, point) -> list[float]:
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
    low = box_solid("low", (lx, w, h1), translation((0.0, 0.0, h1 / 2)))
    up = box_solid("upright", (t, w, h2), translation((lx / 2 - t / 2, 0.0, h1 + h2 / 2)))
    x0, x1, y = lx / 2 - t, lx / 2, w / 2
    poly = [[x0, -y, h1], [x1, -y, h1], [x1, y, h1], [x0, y, h1]]
    b = {
        "parts": [0, 1],
        "contact": "face",
        "plane": plane_through((0, 0, 1), (0, 0, h1)),
        "polygon": poly,
    }
    params = {"low_size_m": [lx, w, h1], "upright_size_m": [t, w, h2]}
    return _composite("L", [low, up], [b], params, face=True)


def make_touching_boxes(size_a, size_b, offset_y: float) -> SceneObject:
    """Box a centred at the origin, box b against a's +x face, shifted by offset_y."""
    ax, ay, az = size_a
    bx, by, bz = size_b
    a = box_solid("box_a", size_a, translation((0.0, 0.0, az / 2)))
    b = box_solid("box_b", size_b, translation((ax / 2 + bx / 2, offset_y, bz / 2)))
    y0, y1 = max(-ay / 2, offset_y - by / 2), min(ay / 2, offset_y + by / 2)
    x, z = ax / 2, min(az, bz)
    poly = [[x, y0, 0.0], [x, y1, 0.0], [x, y1, z], [x, y0, z]]
    bd = {
        "parts": [0, 1],
        "contact": "face",
        "plane": plane_through((1, 0, 0), (x, 0, 0)),
        "polygon": poly,
    }
    params = {"size_a_m": list(size_a), "size_b_m": list(size_b), "offset_y_m": offset_y}
    return _composite("touching-boxes", [a, b], [bd], params, face=True)


def _round_part(kind: str, dims: dict, local: np.ndarray) -> SceneObject:
    if kind == "cylinder":
        return cylinder_solid("cylinder", dims["radius_m"], dims["height_m"], local)
    if kind == "bottle":
        return bottle_solid("bottle", dims, local)
    raise ValueError(f"layouts: unknown round part kind {kind!r}")


def round_radius_height(kind: str, dims: dict) -> tuple[float, float]:
    """Body radius and the height of the straight body of a cylinder/bottle."""
    if kind == "cylinder":
        return dims["radius_m"], dims["height_m"]
    return dims["body_radius_m"], dims["body_height_m"]


def make_standing_pair(box_size, kind: str, dims: dict, offset_y: float) -> SceneObject:
    """A box with its +x face at x = 0 and a cylinder/bottle standing against it."""
    bx, by, bz = box_size
    box = box_solid("box", box_size, translation((-bx / 2, 0.0, bz / 2)))
    r, hb = round_radius_height(kind, dims)
    # a vertex of the revolved polygon lies on the -x side, so the contact is exact
    rnd = _round_part(kind, dims, translation((r, offset_y, 0.0)))
    zc = min(bz, hb)
    b = {
        "parts": [0, 1],
        "contact": "line",
        "plane": plane_through((1, 0, 0), (0, 0, 0)),
        "polygon": [[0.0, offset_y, 0.0], [0.0, offset_y, zc]],
    }
    params = {
        "box_size_m": list(box_size),
        "round_kind": kind,
        "round_dims": dims,
        "offset_y_m": offset_y,
    }
    return _composite("standing-pair", [box, rnd], [b], params, face=False)


def make_leaning_pair(
    box_size, kind: str, dims: dict, offset_y: float, tilt_deg: float
) -> SceneObject:
    """A box with its +x face at x = 0 and a cylinder/bottle tilted by `tilt_deg`
    towards it, its bottom rim on the table and its side on the box's top edge."""
    bx, by, bz = box_size
    box = box_solid("box", box_size, translation((-bx / 2, 0.0, bz / 2)))
    r, hb = round_radius_height(kind, dims)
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
    b = {
        "parts": [0, 1],
        "contact": "point",
        "plane": plane_through(u, edge),
        "polygon": [edge],
    }
    params = {
        "box_size_m": list(box_size),
        "round_kind": kind,
        "round_dims": dims,
        "offset_y_m": offset_y,
        "tilt_deg": tilt_deg,
    }
    return _composite("leaning-pair", [box, rnd], [b], params, face=False)


def make_laptop(base_size, lid_thickness: float, open_deg: float) -> SceneObject:
    """A laptop: base (d along x, w, h) and a lid hinged on the base's -x top edge,
    opened by `open_deg` (90 = upright, more leans back)."""
    d, w, h = base_size
    base = box_solid("base", base_size, translation((0.0, 0.0, h / 2)))
    beta = np.deg2rad(open_deg - 90.0)
    lid_local = np.eye(4)
    lid_local[:3, :3] = rotation_about_axis(np.array([0.0, 1.0, 0.0]), -beta)
    lid_local[:3, 3] = (-d / 2, 0.0, h)
    # the lid box in its hinge frame: thickness towards -x, up along +z
    hinge2box = translation((-lid_thickness / 2, 0.0, d / 2))
    lid = box_solid("lid", (lid_thickness, w, d), lid_local @ hinge2box)
    b = {
        "parts": [0, 1],
        "contact": "line",
        "plane": plane_through((-1, 0, 0), (-d / 2, 0, 0)),
        "polygon": [[-d / 2, -w / 2, h], [-d / 2, w / 2, h]],
    }
    params = {
        "base_size_m": list(base_size),
        "lid_thickness_m": lid_thickness,
        "open_deg": open_deg,
    }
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
        bds.append({**b, "plane": plane_through(n, poly[0]), "polygon": poly.tolist()})
    m = obj.mesh.copy()
    m.apply_transform(pose)
    return SceneObject(
        name, obj.kind, pose @ obj.pose, obj.params, m, parts, tuple(bds), obj.volume_m3
    )
