"""Write frame folders as a ROS bag with `rosbags`' own writers (ROS 1 `.bag`, ROS 2
MCAP or SQLite), as a depth camera driver and robot_state_publisher would record them:

- `/camera/depth/image_raw` sensor_msgs/Image (16UC1 millimetres or 32FC1 metres), or
  `/camera/depth/image_raw/compressedDepth` sensor_msgs/CompressedImage (PNG);
- `/camera/depth/camera_info` sensor_msgs/CameraInfo, same stamp and frame;
- `/camera/color/image_raw` rgb8 when the frame has colour;
- `/tf` world -> camera_link at each image stamp (the camera pose) and `/tf_static`
  camera_link -> camera_depth_optical_frame (REP 103: x forward, y left, z up ->
  optical z forward, x right, y down).

Used to turn recorded sequences into bags (and by the tests and benchmarks that check
the bag reader against the frame folders). Stamps: frame k at `t0_s + k * period_s`.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..camera import Camera
from ..errors import ConfigError
from ..tftree import matrix_to_quat

#: camera_link -> optical frame rotation (REP 103 body axes to the optical convention)
LINK_FROM_OPTICAL = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
ENCODINGS = ("16UC1", "32FC1", "compressedDepth")
DEPTH_TOPIC = "/camera/depth/image_raw"
INFO_TOPIC = "/camera/depth/camera_info"
COLOR_TOPIC = "/camera/color/image_raw"
OPTICAL = "camera_depth_optical_frame"


def _ros1_typestore():
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    ts = get_typestore(Stores.ROS1_NOETIC)
    if "tf2_msgs/msg/TFMessage" not in ts.types:  # not in rosbags' noetic store
        ts.register(
            get_types_from_msg(
                "geometry_msgs/TransformStamped[] transforms", "tf2_msgs/msg/TFMessage"
            )
        )
    return ts


def write_bag(
    path: str | Path,
    frames: Sequence[tuple[np.ndarray, Camera, np.ndarray | None]],
    ros: int = 2,
    storage: str = "mcap",
    encoding: str = "16UC1",
    world_frame: str = "world",
    t0_s: float = 1_700_000_000.0,
    period_s: float = 1.0 / 30.0,
    omit: dict[str, set[int]] | None = None,
) -> Path:
    """Write (depth_raw uint16 mm, camera, colour or None) frames as a bag at `path`.

    ros : 1 (`path` is the .bag file) or 2 (`path` is the bag folder).
    storage : "mcap" or "sqlite3" (ROS 2). encoding : "16UC1", "32FC1" (metres =
    raw / depth_scale, float32) or "compressedDepth" (16UC1 PNG).
    omit : messages to leave out, {"info" | "tf" | "depth" | "color": frame indices}
        (to record the faulty bags a reader must report).
    """
    from rosbags.typesys import Stores, get_typestore

    if encoding not in ENCODINGS:
        raise ConfigError(f"encoding: expected one of {', '.join(ENCODINGS)}")
    path = Path(path)
    frames = list(frames)
    if encoding != "32FC1" and any(c.depth_scale != 1000.0 for _, c, _ in frames):
        raise ConfigError(
            f"encoding {encoding}: ROS 16UC1 depth is millimetres; these frames' "
            "depth_scale is not 1000 (write 32FC1 instead)"
        )
    if ros == 1:
        from rosbags.rosbag1 import Writer

        ts = _ros1_typestore()
        writer = Writer(path)
        ser = ts.serialize_ros1
    elif ros == 2:
        from rosbags.rosbag2 import StoragePlugin, Writer

        plug = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}.get(storage)
        if plug is None:
            raise ConfigError(f"storage: expected mcap or sqlite3, got {storage!r}")
        ts = get_typestore(Stores.ROS2_HUMBLE)
        writer = Writer(path, version=9, storage_plugin=plug)
        ser = ts.serialize_cdr
    else:
        raise ConfigError(f"ros: expected 1 or 2, got {ros!r}")
    T = ts.types  # noqa: N806
    Time, Header = T["builtin_interfaces/msg/Time"], T["std_msgs/msg/Header"]  # noqa: N806

    def header(t_ns: int, frame: str):
        stamp = Time(sec=t_ns // 1_000_000_000, nanosec=t_ns % 1_000_000_000)
        if ros == 1:
            return Header(seq=0, stamp=stamp, frame_id=frame)
        return Header(stamp=stamp, frame_id=frame)

    def tf_msg(t_ns: int, parent: str, child: str, a2b: np.ndarray):
        q = matrix_to_quat(a2b[:3, :3])
        tr = T["geometry_msgs/msg/Transform"](
            translation=T["geometry_msgs/msg/Vector3"](*a2b[:3, 3]),
            rotation=T["geometry_msgs/msg/Quaternion"](*q),
        )
        ts_ = T["geometry_msgs/msg/TransformStamped"](
            header=header(t_ns, parent), child_frame_id=child, transform=tr
        )
        return T["tf2_msgs/msg/TFMessage"](transforms=[ts_])

    link2optical = np.eye(4)
    link2optical[:3, :3] = LINK_FROM_OPTICAL
    topics = {
        "depth": (
            DEPTH_TOPIC + ("/compressedDepth" if encoding == "compressedDepth" else ""),
            "sensor_msgs/msg/CompressedImage"
            if encoding == "compressedDepth"
            else "sensor_msgs/msg/Image",
        ),
        "info": (INFO_TOPIC, "sensor_msgs/msg/CameraInfo"),
        "color": (COLOR_TOPIC, "sensor_msgs/msg/Image"),
        "tf": ("/tf", "tf2_msgs/msg/TFMessage"),
        "tf_static": ("/tf_static", "tf2_msgs/msg/TFMessage"),
    }
    with writer:
        conns = {
            k: writer.add_connection(t, m, typestore=ts) for k, (t, m) in topics.items()
        }
        t0 = int(round(t0_s * 1e9))

        skip = omit or {}

        def write(key, t_ns, msg, k=-1):
            if k not in skip.get(key, ()):
                writer.write(conns[key], t_ns, ser(msg, topics[key][1]))

        write("tf_static", t0, tf_msg(t0, "camera_link", OPTICAL, link2optical))
        for k, (depth, cam, color) in enumerate(frames):
            t = t0 + int(round(k * period_s * 1e9))
            link2world = cam.camera2world @ np.linalg.inv(link2optical)
            write("tf", t, tf_msg(t, world_frame, "camera_link", link2world), k)
            write("info", t, _camera_info(T, ros, header(t, OPTICAL), cam), k)
            write("depth", t, _depth_msg(T, header(t, OPTICAL), depth, cam, encoding), k)
            if color is not None:
                h, w = color.shape[:2]
                data = np.ascontiguousarray(color, dtype=np.uint8).reshape(-1)
                msg = T["sensor_msgs/msg/Image"](
                    header=header(t, OPTICAL), height=h, width=w, encoding="rgb8",
                    is_bigendian=0, step=3 * w, data=data,
                )  # fmt: skip
                write("color", t, msg, k)
    return path


def _camera_info(T, ros: int, hdr, cam: Camera):  # noqa: N803
    k = np.array([cam.fx, 0, cam.cx, 0, cam.fy, cam.cy, 0, 0, 1], dtype=np.float64)
    r = np.eye(3).reshape(-1)
    p = np.array([cam.fx, 0, cam.cx, 0, 0, cam.fy, cam.cy, 0, 0, 0, 1, 0], float)
    roi = T["sensor_msgs/msg/RegionOfInterest"](
        x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
    )
    fields = {"d": np.zeros(5), "k": k, "r": r, "p": p}
    if ros == 1:
        fields = {key.upper(): v for key, v in fields.items()}
    return T["sensor_msgs/msg/CameraInfo"](
        header=hdr, height=cam.height, width=cam.width, distortion_model="plumb_bob",
        binning_x=0, binning_y=0, roi=roi, **fields,
    )  # fmt: skip


def _depth_msg(T, hdr, depth: np.ndarray, cam: Camera, encoding: str):  # noqa: N803
    import struct

    import cv2

    h, w = depth.shape
    if encoding == "compressedDepth":
        ok, png = cv2.imencode(".png", np.asarray(depth, dtype=np.uint16))
        if not ok:  # pragma: no cover
            raise ConfigError("PNG encoding failed")
        data = np.frombuffer(struct.pack("<iff", 0, 0.0, 0.0) + png.tobytes(), np.uint8)
        return T["sensor_msgs/msg/CompressedImage"](
            header=hdr, format="16UC1; compressedDepth png", data=data
        )
    if encoding == "32FC1":
        z = (np.asarray(depth, dtype=np.float64) / cam.depth_scale).astype("<f4")
        data = np.frombuffer(z.tobytes(), np.uint8)
        return T["sensor_msgs/msg/Image"](
            header=hdr, height=h, width=w, encoding="32FC1", is_bigendian=0,
            step=4 * w, data=data,
        )  # fmt: skip
    data = np.frombuffer(np.asarray(depth, dtype="<u2").tobytes(), np.uint8)
    return T["sensor_msgs/msg/Image"](
        header=hdr, height=h, width=w, encoding="16UC1", is_bigendian=0, step=2 * w,
        data=data,
    )  # fmt: skip
