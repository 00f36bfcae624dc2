"""Ground-truth `scene.json` (schema "kinect2hull.scene/1") written by `synth`.

```
{"schema": "kinect2hull.scene/1", "frame": "world", "units": "m",
 "layout": "box-bottle" | "occluder" | ... | "random",
 "support_plane": [a, b, c, d], "camera_to_world": 4x4,
 "objects": [{"name", "kind", "pose": 4x4 object->world, ...parameters,
              "mesh": {"vertices": [[x, y, z], ...], "faces": [[i, j, k], ...]},
              "volume_m3": exact volume of the solid,
              "parts": [{"name", "kind", "pose", ...parameters, "mesh",
                         "volume_m3"}, ...],                    # multi-part only
              "part_boundaries": [{"parts": [i, j],             # multi-part only
                                   "contact": "face" | "line" | "point",
                                   "plane": [a, b, c, d],
                                   "polygon": [[x, y, z], ...]}]}],
 "table": {...object fields...}, "floor": {...}, "structures": [{...}, ...]}
```
Meshes are exact, closed, outward-oriented, in the world frame. A multi-part
object's "mesh" has the occupancy of the union of its parts (a boolean union where
parts share a face; the parts side by side where they touch along a line or at a
point). A part boundary's "plane" separates the parts (part i on the side
a x + b y + c z + d <= 0, part j on >= 0) and "polygon" is the true contact set on it
(a polygon, a segment of 2 points, or 1 point). Only a list under "parts" is a parts
list: a bottle's "parts" is (as before) its dict of z ranges {"body": [z0, z1], ...}.
"table", "floor" and "structures" (walls, panels) are the non-object surfaces the
camera can see: with the objects' parts they give the exact depth
(`read_scene_surfaces` + `synth.true_depth`).
Files written before "volume_m3", "parts", "floor" and "structures" existed still
read (those fields are then absent / empty).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import DataError
from .atomic import read_json_document, write_json_atomic

SCHEMA = "kinect2hull.scene/1"


_OWN_KEYS = ("name", "kind", "pose", "mesh", "volume_m3", "parts", "part_boundaries")


@dataclass(frozen=True)
class GroundTruthObject:
    """A ground-truth object read from scene.json (mesh in the world frame, metres).

    `parts` are the rigid parts of a multi-part object (empty for a single solid),
    `part_boundaries` their true contacts ({"parts": [i, j], "contact", "plane": (4,)
    array, "polygon": (k, 3) array}), `volume_m3` the exact volume (None in files
    that predate it)."""

    name: str
    kind: str
    pose: np.ndarray
    vertices: np.ndarray
    faces: np.ndarray
    params: dict
    volume_m3: float | None = None
    parts: tuple[GroundTruthObject, ...] = ()
    part_boundaries: tuple[dict, ...] = ()

    def surfaces(self) -> list[GroundTruthObject]:
        """The closed meshes that make up the object's surface (parts, or itself)."""
        return list(self.parts) if self.parts else [self]


def _obj_dict(o: Any) -> dict:
    """scene.json entry of a `synth.SceneObject` (parts and boundaries included)."""
    d = {"name": o.name, "kind": o.kind, "pose": np.round(o.pose, 12).tolist()}
    d.update(o.params)
    d["mesh"] = {
        "vertices": np.round(np.asarray(o.mesh.vertices, dtype=np.float64), 9).tolist(),
        "faces": np.asarray(o.mesh.faces, dtype=np.int64).tolist(),
    }
    d["volume_m3"] = round(float(o.volume), 12)
    if o.parts:
        d["parts"] = [_obj_dict(p) for p in o.parts]
        d["part_boundaries"] = [
            {
                "parts": [int(i) for i in b["parts"]],
                "contact": str(b["contact"]),
                "plane": np.round(np.asarray(b["plane"], float), 12).tolist(),
                "polygon": np.round(np.asarray(b["polygon"], float), 9).tolist(),
            }
            for b in o.boundaries
        ]
    return d


def write_scene(
    path: str | Path, scene: Any, camera2world: np.ndarray, layout: str = "box-bottle"
) -> Path:
    """Write a `kinect2hull.synth.Scene` as scene.json atomically."""
    doc = {
        "schema": SCHEMA,
        "frame": "world",
        "units": "m",
        "layout": layout,
        "support_plane": np.asarray(scene.support_plane, dtype=np.float64).tolist(),
        "camera_to_world": np.round(camera2world, 12).tolist(),
        "objects": [_obj_dict(o) for o in scene.objects],
        "table": _obj_dict(scene.table),
        "floor": _obj_dict(scene.floor),
        "structures": [_obj_dict(s) for s in scene.structures],
    }
    return write_json_atomic(path, doc)


def _read_obj(path: Path, what: str, o: Any) -> GroundTruthObject:
    try:
        # a bottle's "parts" is its dict of z ranges (a parameter), not a parts list
        plist = o.get("parts") if isinstance(o.get("parts"), list) else []
        parts = tuple(_read_obj(path, f"{what} part {j}", p) for j, p in enumerate(plist))
        bds = tuple(
            {
                "parts": [int(i) for i in b["parts"]],
                "contact": str(b.get("contact", "face")),
                "plane": np.asarray(b["plane"], dtype=np.float64).reshape(4),
                "polygon": np.asarray(b["polygon"], dtype=np.float64).reshape(-1, 3),
            }
            for b in o.get("part_boundaries", [])
        )
        vol = o.get("volume_m3")
        return GroundTruthObject(
            name=str(o["name"]),
            kind=str(o.get("kind", "mesh")),
            pose=np.asarray(o.get("pose", np.eye(4)), dtype=np.float64),
            vertices=np.asarray(o["mesh"]["vertices"], dtype=np.float64).reshape(-1, 3),
            faces=np.asarray(o["mesh"]["faces"], dtype=np.int64).reshape(-1, 3),
            params={
                k: v
                for k, v in o.items()
                if k not in _OWN_KEYS or (k == "parts" and not isinstance(v, list))
            },
            volume_m3=None if vol is None else float(vol),
            parts=parts,
            part_boundaries=bds,
        )
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        raise DataError(f"{path}: {what} is malformed ({exc})") from None


def read_scene(path: str | Path) -> tuple[list[GroundTruthObject], dict[str, Any]]:
    """Read scene.json: (objects, the rest of the document without the objects)."""
    path = Path(path)
    doc = read_json_document(path, SCHEMA)
    objs = [
        _read_obj(path, f"object {i}", o) for i, o in enumerate(doc.get("objects", []))
    ]
    rest = {k: v for k, v in doc.items() if k != "objects"}
    return objs, rest


def read_scene_surfaces(
    path: str | Path,
) -> tuple[list[GroundTruthObject], list[int], list[str]]:
    """Every ground-truth surface of scene.json for ray casting the exact depth.

    Returns (meshes, owner, role): the objects' parts (or the object's own mesh) in
    object order, then the table, the floor and the structures; owner[k] is the
    object index of mesh k (-1 for non-object surfaces) and role[k] one of
    "object", "table", "floor", "structure". Files without a floor give none.
    """
    path = Path(path)
    objs, rest = read_scene(path)
    meshes, owner, role = [], [], []
    for i, o in enumerate(objs):
        s = o.surfaces()
        meshes += s
        owner += [i] * len(s)
        role += ["object"] * len(s)
    extra = [("table", rest.get("table")), ("floor", rest.get("floor"))]
    extra += [("structure", s) for s in rest.get("structures", [])]
    for r, d in extra:
        if d is not None:
            meshes.append(_read_obj(path, r, d))
            owner.append(-1)
            role.append(r)
    return meshes, owner, role


def read_ground_truth(path: str | Path):
    """scene.json as `evaluate.evaluate_hulls` takes it: (objects, view, support plane).

    objects : list of `evaluate.TrueObject` (kind, parts and exact volume included);
    view : `evaluate.View`, the camera centre and every surface (objects' parts, table,
    floor, structures) for the seen-free test; support plane : (4,) array or None.
    """
    from ..evaluate import TrueObject, View

    objs, rest = read_scene(path)
    truth = [
        TrueObject(
            o.name,
            o.vertices,
            o.faces,
            kind=o.kind,
            parts=tuple((q.vertices, q.faces) for q in o.parts),
            volume_m3=o.volume_m3,
        )
        for o in objs
    ]
    meshes, _, _ = read_scene_surfaces(path)
    c2w = np.asarray(rest.get("camera_to_world", np.eye(4)), dtype=np.float64)
    view = View(c2w[:3, 3], [(m.vertices, m.faces) for m in meshes])
    plane = rest.get("support_plane")
    return truth, view, None if plane is None else np.asarray(plane, dtype=np.float64)
