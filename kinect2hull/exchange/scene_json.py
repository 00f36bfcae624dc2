"""Ground-truth `scene.json` (schema "kinect2hull.scene/1") written by `synth`.

```
{"schema": "kinect2hull.scene/1", "frame": "world", "units": "m",
 "support_plane": [a, b, c, d], "camera_to_world": 4x4,
 "objects": [{"name", "kind", "pose": 4x4 object->world, ...parameters,
              "mesh": {"vertices": [[x, y, z], ...], "faces": [[i, j, k], ...]}}],
 "table": {...same fields...}}
```
Meshes are exact, closed, outward-oriented, in the world frame.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import DataError
from .atomic import read_json_document, write_json_atomic

SCHEMA = "kinect2hull.scene/1"


@dataclass(frozen=True)
class GroundTruthObject:
    """A ground-truth object read from scene.json (mesh in the world frame, metres)."""

    name: str
    kind: str
    pose: np.ndarray
    vertices: np.ndarray
    faces: np.ndarray
    params: dict


def _obj_dict(
    name: str, kind: str, pose: np.ndarray, params: dict, vertices, faces
) -> dict:
    d = {"name": name, "kind": kind, "pose": np.round(pose, 12).tolist()}
    d.update(params)
    d["mesh"] = {
        "vertices": np.round(np.asarray(vertices, dtype=np.float64), 9).tolist(),
        "faces": np.asarray(faces, dtype=np.int64).tolist(),
    }
    return d


def write_scene(path: str | Path, scene: Any, camera2world: np.ndarray) -> Path:
    """Write a `kinect2hull.synth.Scene` as scene.json atomically."""
    doc = {
        "schema": SCHEMA,
        "frame": "world",
        "units": "m",
        "support_plane": np.asarray(scene.support_plane, dtype=np.float64).tolist(),
        "camera_to_world": np.round(camera2world, 12).tolist(),
        "objects": [
            _obj_dict(o.name, o.kind, o.pose, o.params, o.mesh.vertices, o.mesh.faces)
            for o in scene.objects
        ],
        "table": _obj_dict(
            scene.table.name,
            scene.table.kind,
            scene.table.pose,
            scene.table.params,
            scene.table.mesh.vertices,
            scene.table.mesh.faces,
        ),
    }
    return write_json_atomic(path, doc)


def read_scene(path: str | Path) -> tuple[list[GroundTruthObject], dict[str, Any]]:
    """Read scene.json: (objects, the rest of the document without the objects)."""
    path = Path(path)
    doc = read_json_document(path, SCHEMA)
    objs = []
    for i, o in enumerate(doc.get("objects", [])):
        try:
            objs.append(
                GroundTruthObject(
                    name=str(o["name"]),
                    kind=str(o.get("kind", "mesh")),
                    pose=np.asarray(o.get("pose", np.eye(4)), dtype=np.float64),
                    vertices=np.asarray(o["mesh"]["vertices"], dtype=np.float64).reshape(
                        -1, 3
                    ),
                    faces=np.asarray(o["mesh"]["faces"], dtype=np.int64).reshape(-1, 3),
                    params={
                        k: v
                        for k, v in o.items()
                        if k not in ("name", "kind", "pose", "mesh")
                    },
                )
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise DataError(f"{path}: object {i} is malformed ({exc})") from None
    rest = {k: v for k, v in doc.items() if k != "objects"}
    return objs, rest
