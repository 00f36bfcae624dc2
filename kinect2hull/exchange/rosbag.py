"""Depth frames from ROS bags (ROS 1 `.bag`, ROS 2 `.db3`/`.mcap` folders or files), read
with `rosbags` (pure Python, no ROS install).

Per depth message on `topic` (sensor_msgs/Image 16UC1/mono16 millimetres or 32FC1
metres; sensor_msgs/CompressedImage "compressedDepth" PNG of either):

- intrinsics from the sensor_msgs/CameraInfo on `info_topic` (default: `camera_info`
  beside the image topic) with the same frame id and a stamp within `sync_tol_s`;
- `camera_to_world` from /tf and /tf_static between `world_frame` (default: the root of
  the image frame's tree) and the image's `header.frame_id` at its `header.stamp`,
  interpolated as tf2 does, never extrapolated;
- colour, if `color_topic` is given, from the image with a stamp within `sync_tol_s`
  (same size as the depth image: a registered colour stream).

A frame without its CameraInfo or transform is reported (`BagFrameError` with one line
saying what is missing), never guessed. Missing colour is a warning on the frame.
Frames become frame folders (`write_frame_folder`: `depth.pgm`, `color.ppm`,
`camera.json`), which every command reads as it reads recorded frames.
"""

from __future__ import annotations

import struct
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..camera import Camera
from ..errors import ConfigError, DataError
from ..tftree import TfTree

#: A CameraInfo / colour image belongs to a depth image when their header stamps differ
#: by at most this. Drivers stamp a frame's image and CameraInfo identically; 1 ms also
#: absorbs stamps rounded to microseconds, and is far below a 30 Hz frame period.
SYNC_TOL_S = 1e-3

#: 32FC1 metres are stored in the frame folder as uint16 at this many units per metre
#: (0.1 mm steps, far below Kinect's 3 mm quantisation at 1 m; up to 6.55 m, beyond
#: every depth the filters keep).
FLOAT_DEPTH_SCALE = 10000.0

DEPTH_TYPES = ("sensor_msgs/msg/Image", "sensor_msgs/msg/CompressedImage")
_TF_TYPE = "tf2_msgs/msg/TFMessage"


@dataclass(frozen=True)
class BagSelection:
    """Which topics and frames of a bag make the depth frames."""

    topic: str
    """Depth image topic (Image or CompressedImage compressedDepth)."""
    info_topic: str | None = None
    """CameraInfo topic; default: `camera_info` beside `topic`."""
    color_topic: str | None = None
    """Colour image topic (registered to depth); None: no colour."""
    world_frame: str | None = None
    """TF frame the hulls are expressed in; None: the root of the image frame's tree."""
    sync_tol_s: float = SYNC_TOL_S
    """Largest stamp difference between a depth image and its CameraInfo / colour."""


@dataclass(frozen=True)
class BagFrame:
    """One depth frame of a bag, ready for the pipeline.

    index : position of the message on the depth topic (0-based, bag order).
    stamp_ns : header stamp, nanoseconds. frame_id : the image's TF frame.
    depth_raw : (h, w) uint16, `camera.depth_scale` units per metre.
    camera : intrinsics from CameraInfo and camera2world from TF.
    color : (h, w, 3) uint8 RGB or None. warnings : what was degraded.
    """

    index: int
    stamp_ns: int
    frame_id: str
    depth_raw: np.ndarray
    camera: Camera
    color: np.ndarray | None = None
    world_frame: str = ""
    warnings: tuple[str, ...] = ()


@dataclass(frozen=True)
class BagFrameError:
    """A depth message that could not become a frame, and why (one line)."""

    index: int
    stamp_ns: int
    error: str


def _require_rosbags():
    try:
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore
    except ImportError:  # pragma: no cover - a dependency, but say how to get it
        raise ConfigError("reading ROS bags needs rosbags: pip install rosbags") from None
    return AnyReader, Stores, get_typestore


def is_bag(path: str | Path) -> bool:
    """True for a ROS 1 .bag file, a ROS 2 bag folder (metadata.yaml) or .mcap/.db3."""
    p = Path(path)
    if p.is_file():
        return p.suffix.lower() in (".bag", ".mcap", ".db3")
    return p.is_dir() and (p / "metadata.yaml").is_file()


def _bag_paths(path: Path) -> list[Path]:
    if path.is_file() and path.suffix.lower() in (".mcap", ".db3"):
        # a bare ROS 2 storage file: rosbags reads the folder holding metadata.yaml
        if (path.parent / "metadata.yaml").is_file():
            return [path.parent]
        raise DataError(f"{path}: a ROS 2 storage file needs its metadata.yaml beside it")
    return [path]


def _stamp_ns(header) -> int:
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


def decode_depth(msg, msgtype: str, where: str) -> tuple[np.ndarray, float]:
    """(h, w) uint16 depth and its units per metre from an Image or compressedDepth
    CompressedImage message; DataError naming `where` for other encodings."""
    if msgtype.endswith("CompressedImage"):
        return _decode_compressed_depth(msg, where)
    enc = str(msg.encoding).lower()
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    data = np.asarray(msg.data, dtype=np.uint8)
    if enc in ("16uc1", "mono16"):
        dt, scale = np.dtype(">u2" if msg.is_bigendian else "<u2"), 1000.0
    elif enc == "32fc1":
        dt, scale = np.dtype(">f4" if msg.is_bigendian else "<f4"), 0.0
    else:
        raise DataError(
            f"{where}: depth encoding {msg.encoding!r} (expected 16UC1 or 32FC1)"
        )
    if step < w * dt.itemsize or data.size < step * h:
        raise DataError(
            f"{where}: image data holds {data.size} bytes, expected {step * h}"
        )
    rows = data[: step * h].reshape(h, step)[:, : w * dt.itemsize]
    img = np.ascontiguousarray(rows).view(dt).reshape(h, w)
    if scale:
        return img.astype(np.uint16), scale
    return _metres_to_raw(img.astype(np.float64), where)


def _metres_to_raw(z: np.ndarray, where: str) -> tuple[np.ndarray, float]:
    z = np.where(np.isfinite(z) & (z > 0), z, 0.0)
    raw = np.rint(z * FLOAT_DEPTH_SCALE)
    raw[raw > 65535] = 0  # beyond 6.55 m: no measurement (the filters drop it anyway)
    return raw.astype(np.uint16), FLOAT_DEPTH_SCALE


def _decode_compressed_depth(msg, where: str) -> tuple[np.ndarray, float]:
    import cv2

    fmt = str(msg.format).lower()
    if "compresseddepth" not in fmt:
        raise DataError(
            f"{where}: CompressedImage format {msg.format!r} is not compressedDepth"
        )
    data = np.asarray(msg.data, dtype=np.uint8)
    if data.size <= 12:
        raise DataError(f"{where}: compressedDepth message too short ({data.size} bytes)")
    # image_transport's compressed_depth ConfigHeader: int32 format, float32 quant A, B
    _, quant_a, quant_b = struct.unpack("<iff", data[:12].tobytes())
    img = cv2.imdecode(data[12:], cv2.IMREAD_UNCHANGED)
    if img is None or img.ndim != 2 or img.dtype != np.uint16:
        raise DataError(f"{where}: compressedDepth payload is not a 16-bit PNG")
    if fmt.startswith("16uc1") or fmt.startswith("mono16"):
        return img, 1000.0
    if fmt.startswith("32fc1"):  # inverse-depth quantisation: z = A / (v - B)
        v = img.astype(np.float64)
        with np.errstate(divide="ignore", invalid="ignore"):
            z = np.where(v > 0, quant_a / (v - quant_b), 0.0)
        return _metres_to_raw(z, where)
    raise DataError(f"{where}: compressedDepth format {msg.format!r} (16UC1 or 32FC1)")


def decode_color(msg, msgtype: str, where: str) -> np.ndarray:
    """(h, w, 3) uint8 RGB of an Image (rgb8, bgr8, rgba8, bgra8, mono8) or a
    CompressedImage (JPEG/PNG)."""
    import cv2

    if msgtype.endswith("CompressedImage"):
        img = cv2.imdecode(np.asarray(msg.data, dtype=np.uint8), cv2.IMREAD_COLOR)
        if img is None:
            raise DataError(f"{where}: cannot decode compressed colour image")
        return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
    enc = str(msg.encoding).lower()
    ch = {"rgb8": 3, "bgr8": 3, "rgba8": 4, "bgra8": 4, "mono8": 1}.get(enc)
    if ch is None:
        raise DataError(f"{where}: colour encoding {msg.encoding!r} not supported")
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    data = np.asarray(msg.data, dtype=np.uint8)
    if data.size < step * h:
        raise DataError(
            f"{where}: colour data holds {data.size} bytes, expected {step * h}"
        )
    img = data[: step * h].reshape(h, step)[:, : w * ch].reshape(h, w, ch)
    if ch == 1:
        return np.repeat(img, 3, axis=2)
    return np.ascontiguousarray(
        img[..., [2, 1, 0]] if enc.startswith("bgr") else img[..., :3]
    )


def _info_topic(topic: str) -> str:
    parts = topic.rstrip("/").split("/")
    if parts[-1] == "compressedDepth" and len(parts) > 2:  # .../image_raw/compressedDepth
        parts = parts[:-1]
    return "/".join(parts[:-1] + ["camera_info"])


@dataclass
class _Info:
    stamp_ns: int
    frame_id: str
    width: int
    height: int
    k: np.ndarray
    distorted: bool


@dataclass
class _BagIndex:
    infos: list[_Info] = field(default_factory=list)
    tf: TfTree = field(default_factory=TfTree)


def _read_info(msg) -> _Info:
    # ROS 2 names the fields k, d; ROS 1 K, D
    k = np.asarray(msg.k if hasattr(msg, "k") else msg.K, dtype=np.float64)
    d = np.asarray(msg.d if hasattr(msg, "d") else msg.D, dtype=np.float64)
    return _Info(
        _stamp_ns(msg.header),
        str(msg.header.frame_id).lstrip("/"),
        int(msg.width),
        int(msg.height),
        k.reshape(-1),
        bool(np.any(d != 0)),
    )


def _add_tf(tree: TfTree, msg, static: bool) -> None:
    for t in msg.transforms:
        tr, rot = t.transform.translation, t.transform.rotation
        tree.add(
            t.header.frame_id,
            t.child_frame_id,
            _stamp_ns(t.header),
            np.array([tr.x, tr.y, tr.z]),
            np.array([rot.x, rot.y, rot.z, rot.w]),
            static=static,
        )


def _connections(reader, topic: str, types: tuple[str, ...], where: str, what: str):
    conns = [c for c in reader.connections if c.topic == topic]
    if not conns:
        have = sorted({c.topic for c in reader.connections if c.msgtype in types})
        raise ConfigError(
            f"{where}: no {what} topic {topic!r} (topics of that type: "
            f"{', '.join(have) or 'none'})"
        )
    bad = [c.msgtype for c in conns if c.msgtype not in types]
    if bad:
        raise ConfigError(
            f"{where}: topic {topic!r} is {bad[0]}, not {' or '.join(types)}"
        )
    return conns


class _Matcher:
    """Nearest-stamp lookup in a sorted list of stamps, within a tolerance."""

    def __init__(self, stamps: list[int], tol_ns: int) -> None:
        self.stamps = np.asarray(stamps, dtype=np.int64)
        self.order = np.argsort(self.stamps, kind="stable")
        self.sorted = self.stamps[self.order]
        self.tol = tol_ns

    def find(self, t: int) -> int | None:
        if not len(self.sorted):
            return None
        j = int(np.searchsorted(self.sorted, t))
        cands = [i for i in (j - 1, j) if 0 <= i < len(self.sorted)]
        best = min(cands, key=lambda i: abs(int(self.sorted[i]) - t))
        return (
            int(self.order[best]) if abs(int(self.sorted[best]) - t) <= self.tol else None
        )


def read_bag_frames(
    bag: str | Path,
    sel: BagSelection,
    index: int | None = None,
    time_s: float | None = None,
) -> Iterator[BagFrame | BagFrameError]:
    """Every depth frame of `bag` on `sel.topic` (or only message `index`, or the first
    one at or after `time_s` seconds from the bag's start), in bag order."""
    AnyReader, Stores, get_typestore = _require_rosbags()
    path = Path(bag)
    where = str(path)
    if not path.exists():
        raise DataError(f"{path}: bag not found")
    tol_ns = int(round(sel.sync_tol_s * 1e9))
    try:
        reader = AnyReader(
            _bag_paths(path), default_typestore=get_typestore(Stores.ROS2_HUMBLE)
        )
        reader.open()
    except Exception as exc:  # rosbags raises its own types per format
        raise DataError(
            f"{path}: cannot open bag ({type(exc).__name__}: {exc})"
        ) from None
    try:
        depth_conns = _connections(reader, sel.topic, DEPTH_TYPES, where, "depth")
        info_topic = sel.info_topic or _info_topic(sel.topic)
        info_conns = _connections(
            reader, info_topic, ("sensor_msgs/msg/CameraInfo",), where, "CameraInfo"
        )
        tf_conns = [
            c
            for c in reader.connections
            if c.topic in ("/tf", "/tf_static") and c.msgtype == _TF_TYPE
        ]
        idx = _BagIndex()
        for conn, _, raw in reader.messages(connections=info_conns + tf_conns):
            msg = reader.deserialize(raw, conn.msgtype)
            if conn.msgtype == _TF_TYPE:
                _add_tf(idx.tf, msg, static=conn.topic == "/tf_static")
            else:
                idx.infos.append(_read_info(msg))
        infos = _Matcher([i.stamp_ns for i in idx.infos], tol_ns)
        colors: dict[int, tuple] = {}
        if sel.color_topic:
            color_conns = _connections(
                reader, sel.color_topic, DEPTH_TYPES, where, "colour"
            )
            colors = _colour_index(reader, color_conns)
        cmatch = _Matcher(list(colors), tol_ns)
        ckeys = list(colors)
        start = (
            reader.start_time + int(round(time_s * 1e9)) if time_s is not None else None
        )
        for n, (conn, t_bag, raw) in enumerate(reader.messages(connections=depth_conns)):
            if index is not None and n != index:
                continue
            if start is not None and t_bag < start:
                continue
            msg = reader.deserialize(raw, conn.msgtype)
            colour = (colors, ckeys, cmatch)
            yield _frame(n, msg, conn.msgtype, idx, infos, sel, where, colour)
            if index is not None or start is not None:
                return
        if index is not None:
            raise DataError(f"{where}: topic {sel.topic} has no message {index}")
        if start is not None:
            raise DataError(
                f"{where}: topic {sel.topic} has no message at or after {time_s} s"
            )
    finally:
        reader.close()


def _colour_index(reader, conns) -> dict[int, tuple]:
    """stamp -> (connection, raw bytes) of every colour message (decoded on use)."""
    out: dict[int, tuple] = {}
    for conn, _, raw in reader.messages(connections=conns):
        msg = reader.deserialize(raw, conn.msgtype)
        out[_stamp_ns(msg.header)] = (conn.msgtype, msg)
    return out


def _frame(n, msg, msgtype, idx, infos, sel, where, colour):
    colors, ckeys, cmatch = colour
    stamp = _stamp_ns(msg.header)
    fid = str(msg.header.frame_id).lstrip("/")
    here = f"{where}: {sel.topic}[{n}] (t = {stamp * 1e-9:.9f} s)"
    try:
        depth, scale = decode_depth(msg, msgtype, here)
        j = infos.find(stamp)
        if j is None:
            raise DataError(
                f"{here}: no CameraInfo within {sel.sync_tol_s * 1e3:g} ms of the image"
            )
        info = idx.infos[j]
        if info.frame_id and info.frame_id != fid:
            raise DataError(
                f"{here}: CameraInfo frame {info.frame_id!r} != image {fid!r}"
            )
        h, w = depth.shape
        if (info.width, info.height) != (w, h):
            raise DataError(
                f"{here}: CameraInfo is {info.width}x{info.height}, image is {w}x{h}"
            )
        world = sel.world_frame.lstrip("/") if sel.world_frame else None
        if world is None or world != fid:
            if fid not in idx.tf.frames:
                raise DataError(
                    f"{here}: image frame {fid!r} is not in /tf or /tf_static (pass "
                    f"--world-frame {fid} to keep camera coordinates)"
                )
            world = world or idx.tf.root(fid)
            c2w = idx.tf.lookup(world, fid, stamp)
        else:
            c2w = np.eye(4)
        warnings = []
        if info.distorted:
            warnings.append("CameraInfo has non-zero distortion; treated as rectified")
        k = info.k
        cam = Camera(w, h, k[0], k[4], k[2], k[5], depth_scale=scale, camera2world=c2w)
        color = None
        if sel.color_topic:
            c = cmatch.find(stamp)
            if c is None:
                warnings.append(f"no colour image on {sel.color_topic} at this stamp")
            else:
                ctype, cmsg = colors[ckeys[c]]
                color = decode_color(cmsg, ctype, f"{where}: {sel.color_topic}")
                if color.shape[:2] != depth.shape:
                    warnings.append(
                        f"colour is {color.shape[1]}x{color.shape[0]}, depth {w}x{h}: "
                        "not registered, colour dropped"
                    )
                    color = None
        return BagFrame(n, stamp, fid, depth, cam, color, world, tuple(warnings))
    except (DataError, ConfigError) as exc:
        return BagFrameError(n, stamp, str(exc).splitlines()[0])


def write_frame_folder(frame: BagFrame, folder: str | Path) -> list[Path]:
    """Write `frame` as a frame folder: depth.pgm (uint16), color.ppm, camera.json."""
    from .atomic import write_bytes_atomic, write_json_atomic
    from .camera_json import camera_to_dict

    folder = Path(folder)
    h, w = frame.depth_raw.shape
    out = [
        write_bytes_atomic(
            folder / "depth.pgm",
            b"P5\n%d %d\n65535\n" % (w, h) + frame.depth_raw.astype(">u2").tobytes(),
        )
    ]
    if frame.color is not None:
        out.append(
            write_bytes_atomic(
                folder / "color.ppm",
                b"P6\n%d %d\n255\n" % (w, h)
                + np.ascontiguousarray(frame.color).tobytes(),
            )
        )
    cam = frame.camera
    doc = camera_to_dict(cam)
    # every bit of the TF-derived pose (camera_to_dict rounds it to 12 decimals)
    doc["camera_to_world"] = np.asarray(cam.camera2world).tolist()
    out.append(write_json_atomic(folder / "camera.json", doc))
    return out


def frame_record(frame: BagFrame | BagFrameError) -> dict:
    """What the bag said about one frame (for manifests and the batch's bag index)."""
    if isinstance(frame, BagFrameError):
        return {"index": frame.index, "stamp_ns": frame.stamp_ns, "status": "failed",
                "error": frame.error}  # fmt: skip
    rec = {"index": frame.index, "stamp_ns": frame.stamp_ns, "status": "ok",
           "frame_id": frame.frame_id, "world_frame": frame.world_frame,
           "color": frame.color is not None}  # fmt: skip
    if frame.warnings:
        rec["warnings"] = list(frame.warnings)
    return rec
