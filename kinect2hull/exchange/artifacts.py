"""Intermediate artifacts between stages: `cloud.npz` (ingest) and `objects.npz` (filter).

Both are plain NumPy archives (no pickles), written atomically; the camera travels
inside as its camera.json text so every artifact is self-contained.
"""

from __future__ import annotations

import io
import json
import zipfile
from pathlib import Path

import numpy as np

from ..camera import Camera
from ..errors import DataError
from ..ingest import Cloud
from .atomic import write_atomic
from .camera_json import camera_from_dict, camera_to_dict

CLOUD_KIND = "kinect2hull.cloud/1"
OBJECTS_KIND = "kinect2hull.objects/1"


def _save_npz(path: str | Path, arrays: dict[str, np.ndarray]) -> Path:
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    data = buf.getvalue()
    return write_atomic(path, lambda p: p.write_bytes(data))


def _load_npz(path: str | Path, kind: str) -> dict[str, np.ndarray]:
    path = Path(path)
    if not path.is_file():
        raise DataError(f"{path}: file not found")
    if not zipfile.is_zipfile(path):  # np.load's own message talks about pickles
        raise DataError(
            f"{path}: not a .npz artifact (expected the {kind} file a stage "
            "command writes)"
        )
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise DataError(f"{path}: not a readable .npz artifact ({exc})") from None
    got = str(arrays.get("kind", np.array("")))
    if got != kind:
        raise DataError(
            f"{path}: expected a {kind} artifact, got {got or 'something else'!r}"
        )
    return arrays


def _camera_arr(cam: Camera) -> np.ndarray:
    return np.array(json.dumps(camera_to_dict(cam), sort_keys=True))


def _camera_of(arrays: dict[str, np.ndarray], path: Path) -> Camera:
    try:
        return camera_from_dict(json.loads(str(arrays["camera"])), where=f"{path} camera")
    except (KeyError, json.JSONDecodeError) as exc:
        raise DataError(f"{path}: camera record missing or broken ({exc})") from None


def write_cloud(path: str | Path, cloud: Cloud) -> Path:
    """Write an ingested Cloud as cloud.npz."""
    arrays = {
        "kind": np.array(CLOUD_KIND),
        "points_world": cloud.points_world,
        "pixel_index": cloud.pixel_index,
        "camera": _camera_arr(cloud.camera),
    }
    if cloud.colors is not None:
        arrays["colors"] = cloud.colors
    if cloud.depth_m is not None:
        arrays["depth_m"] = cloud.depth_m
    return _save_npz(path, arrays)


def read_cloud_artifact(path: str | Path) -> Cloud:
    """Read cloud.npz back into a Cloud."""
    path = Path(path)
    a = _load_npz(path, CLOUD_KIND)
    try:
        return Cloud(
            points_world=a["points_world"].astype(np.float64),
            pixel_index=a["pixel_index"].astype(np.int64),
            colors=a.get("colors"),
            depth_m=a.get("depth_m"),
            camera=_camera_of(a, path),
        )
    except KeyError as exc:
        raise DataError(f"{path}: missing array {exc}") from None


def write_objects(
    path: str | Path,
    cloud: Cloud,
    objects: list[np.ndarray],
    support_plane: np.ndarray | None,
    planes: tuple = (),
) -> Path:
    """Write filtered objects as objects.npz: the object points with their object label
    and pixel index, the support plane, the camera and the depth image (for the
    free-space test of the segmenter), and the frame's planar obstacles (`planes`,
    hulls.json's plane entries as JSON text; read back by `read_object_planes`)."""
    idx = np.concatenate(objects) if objects else np.zeros(0, np.int64)
    labels = np.concatenate(
        [np.zeros(0, np.int64)]
        + [np.full(len(o), k, np.int64) for k, o in enumerate(objects)]
    )
    arrays = {
        "kind": np.array(OBJECTS_KIND),
        "points_world": cloud.points_world[idx],
        "pixel_index": cloud.pixel_index[idx],
        "object": labels,
        "camera": _camera_arr(cloud.camera),
        "support_plane": np.full(4, np.nan) if support_plane is None else support_plane,
    }
    if cloud.depth_m is not None:
        arrays["depth_m"] = cloud.depth_m
    if cloud.colors is not None:
        arrays["colors"] = cloud.colors[idx]
    if planes:
        from .hulls_json import plane_to_dict

        arrays["planes_json"] = np.array(json.dumps([plane_to_dict(p) for p in planes]))
    return _save_npz(path, arrays)


def read_object_planes(path: str | Path) -> tuple:
    """The planar obstacles (`hulls.PlanarObstacle`) stored in objects.npz; () for a
    file without them (written before planes were carried, or a scene with none)."""
    from .hulls_json import plane_from_dict

    a = _load_npz(path, OBJECTS_KIND)
    if "planes_json" not in a:
        return ()
    try:
        doc = json.loads(str(a["planes_json"]))
    except ValueError as exc:
        raise DataError(f"{path}: planes_json is not JSON ({exc})") from None
    if not isinstance(doc, list):
        raise DataError(f"{path}: planes_json must be a list of planes")
    return tuple(plane_from_dict(d, f"{path}: planes_json") for d in doc)


def read_objects(path: str | Path) -> tuple[Cloud, list[np.ndarray], np.ndarray | None]:
    """Read objects.npz: (Cloud of the object points, index arrays per object into that
    cloud, support plane or None)."""
    path = Path(path)
    a = _load_npz(path, OBJECTS_KIND)
    try:
        cloud = Cloud(
            points_world=a["points_world"].astype(np.float64),
            pixel_index=a["pixel_index"].astype(np.int64),
            colors=a.get("colors"),
            depth_m=a.get("depth_m"),
            camera=_camera_of(a, path),
        )
        labels = a["object"].astype(np.int64)
        plane = a["support_plane"].astype(np.float64)
    except KeyError as exc:
        raise DataError(f"{path}: missing array {exc}") from None
    n_obj = int(labels.max()) + 1 if len(labels) else 0
    objects = [np.flatnonzero(labels == k) for k in range(n_obj)]
    return cloud, objects, None if np.isnan(plane).any() else plane
