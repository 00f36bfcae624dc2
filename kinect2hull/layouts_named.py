"""Named tabletop layouts that force the hard cases of segmentation and completion.

Each is built in the world frame (JACO base at the origin, table top z = 0) with a
fixed camera; `kinect2hull.layouts.named_layout(name)` is the entry point.
"""

from __future__ import annotations

import numpy as np
import trimesh

from .layouts import Layout
from .solids import (
    bottle_solid,
    box_solid,
    cylinder_solid,
    make_l,
    make_laptop,
    make_touching_boxes,
    place,
    translation,
)
from .synth import Scene, SceneObject, SynthConfig, _pose, table_and_floor, tabletop_scene


def _scene(objects, structures=()) -> Scene:
    table, floor = table_and_floor((1.0, 1.0), (0.45, 0.0))
    return Scene(objects=list(objects), table=table, floor=floor,
                 structures=list(structures))  # fmt: skip


def _single(obj: SceneObject, name: str, xy, yaw_deg: float) -> SceneObject:
    return place(obj, name, xy, yaw_deg)


def box_bottle() -> Layout:
    """The JACO demo scene (`synth.tabletop_scene`) and the default camera."""
    d = SynthConfig()
    return Layout("box-bottle", tabletop_scene(), d.eye_m, d.target_m)


def occluder() -> Layout:
    """A wide box in front of a cylinder and a bottle, hiding about the lower half
    of each (their bottoms included) from the camera."""
    box = box_solid("box", (0.07, 0.34, 0.13), translation((0.0, 0.0, 0.065)))
    cyl = cylinder_solid("cylinder", 0.04, 0.16, np.eye(4))
    dims = {"body_radius_m": 0.035, "body_height_m": 0.13, "shoulder_height_m": 0.04,
            "neck_radius_m": 0.013, "neck_height_m": 0.04}  # fmt: skip
    bottle = bottle_solid("bottle", dims, np.eye(4))
    objs = [
        _single(box, "box", (0.63, 0.0), 0.0),
        _single(cyl, "cylinder", (0.47, 0.08), 0.0),
        _single(bottle, "bottle", (0.47, -0.08), 0.0),
    ]
    return Layout("occluder", _scene(objs), (1.55, 0.04, 0.50), (0.52, 0.0, 0.07))


def l_endon() -> Layout:
    """An L seen from its upright end, about 25 degrees off its long axis: the
    upright box hides part of the low box."""
    ell = make_l((0.20, 0.09, 0.05), (0.05, 0.09, 0.13))
    objs = [place(ell, "L", (0.50, 0.0), 0.0)]
    return Layout("l-endon", _scene(objs), (1.42, 0.42, 0.62), (0.50, 0.0, 0.06))


def touching_boxes() -> Layout:
    """Two boxes of different sizes touching face to face."""
    pair = make_touching_boxes((0.10, 0.14, 0.12), (0.08, 0.10, 0.07), 0.02)
    objs = [place(pair, "touching-boxes", (0.48, 0.02), 30.0)]
    return Layout("touching-boxes", _scene(objs), (1.30, 0.30, 0.70), (0.50, 0.0, 0.05))


def box_wall() -> Layout:
    """A box in front of a tall panel standing on the table: the camera sees the
    panel above and beside the box, so the space behind the box's top is free."""
    box = box_solid("box", (0.10, 0.16, 0.10), translation((0.0, 0.0, 0.05)))
    objs = [_single(box, "box", (0.50, 0.0), 0.0)]
    size = (0.02, 0.70, 0.50)
    wall_pose = _pose((0.30, 0.0, size[2] / 2), 0.0)
    wall = SceneObject("wall", "box", wall_pose, {"size_m": list(size)},
                       trimesh.creation.box(extents=size, transform=wall_pose),
                       volume_m3=float(np.prod(size)))  # fmt: skip
    return Layout("box-wall", _scene(objs, [wall]), (1.35, 0.10, 0.65),
                  (0.50, 0.0, 0.06))  # fmt: skip


def laptop() -> Layout:
    """An open laptop (thin lid on a base) facing the camera."""
    lap = make_laptop((0.23, 0.32, 0.018), 0.006, 110.0)
    objs = [place(lap, "laptop", (0.52, 0.0), 10.0)]
    return Layout("laptop", _scene(objs), (1.30, 0.25, 0.70), (0.48, 0.0, 0.08))


_BUILDERS = {
    "box-bottle": box_bottle,
    "occluder": occluder,
    "l-endon": l_endon,
    "touching-boxes": touching_boxes,
    "box-wall": box_wall,
    "laptop": laptop,
}


def build_named(name: str) -> Layout:
    """Build the named layout (the names are checked by `layouts.named_layout`)."""
    return _BUILDERS[name]()
