"""Frames rendered by `kinect2hull.synth` for the thin-piece tests: one object on a
table with a panel behind it, seen by the synthetic Kinect (noise, edge effects)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from kinect2hull.freespace import FreeSpace, free_depth_image
from kinect2hull.ingest import cloud_from_depth
from kinect2hull.rooms import _box
from kinect2hull.synth import Scene, SynthConfig, render, table_and_floor


def object_before_panel(obj, eye_m, target_m) -> tuple[np.ndarray, FreeSpace]:
    """(the (n, 3) world points of `obj` (a `synth` object, id 0) in the rendered
    frame, the frame's FreeSpace). A 1.2 m panel stands 0.35 m behind the origin."""
    table, floor = table_and_floor((1.4, 1.2), (0.0, 0.0))
    panel = _box("panel", (-0.35, 0.0, 0.3), (0.02, 1.2, 0.6))
    scene = Scene(objects=[obj], table=table, floor=floor, structures=[panel])
    cfg = replace(SynthConfig(), eye_m=eye_m, target_m=target_m)
    r = render(scene, cfg, np.random.default_rng(0))
    cloud = cloud_from_depth(r.depth_raw, r.camera)
    lo, hi = obj.mesh.bounds
    sel = r.hit_id.reshape(-1)[cloud.pixel_index] == 0
    sel &= np.all((cloud.points_world > lo - 0.01) & (cloud.points_world < hi + 0.01), 1)
    depth = np.nan_to_num(cloud.depth_m.astype(np.float32))
    space = FreeSpace(free_depth_image(depth, 2), r.camera, 0.006, 3.0, raw=depth)
    return cloud.points_world[sel], space
