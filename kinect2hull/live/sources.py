"""Frame sources behind one interface: an iterator of timestamped `Frame`s.

- `RecordedSource`: a recorded sequence (frame folders, numbered pairs, TUM layout:
  `exchange.sequence.discover_frames`) played at its recorded timestamps, `rate` times
  real time (rate 0: as fast as it can be read). TUM frames carry their timestamps;
  the other layouts are taken at `fps`. A `joint_states.csv` in the folder (header
  `t,q1,...,qn`, seconds and radians) gives the joint state at each frame's timestamp
  by linear interpolation.
- `SyntheticSource`: the synthetic live scene (`live.scene`), rendered at `fps` with
  the arm at the joint state a callback returns at render time (the closed loop).
- `CameraSource`: real cameras, each through the library that exists for it, imported
  only when asked for: `realsense` (pyrealsense2), `kinect1` (freenect, libfreenect's
  Python wrapper), `azure-kinect` (Open3D's AzureKinectSensor), `o3d-realsense`
  (Open3D's RealSenseSensor). A missing package is one ConfigError naming it.

Every source yields frames in order with `seq` 0, 1, ...; `stamp_s` is the frame's own
time (recording or scene clock), `wall_s` the `time.time()` at which it was taken or
delivered (the origin of the frame -> hulls latency).
"""

from __future__ import annotations

import csv
import logging
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..camera import Camera
from ..errors import ConfigError, DataError

log = logging.getLogger("kinect2hull")

CAMERAS = {
    "realsense": "pyrealsense2",
    "kinect1": "freenect",
    "azure-kinect": "open3d",
    "o3d-realsense": "open3d",
}


@dataclass(frozen=True)
class Frame:
    """One timestamped depth frame.

    seq : int, 0, 1, ... in delivery order. stamp_s : float, the frame's own time (s).
    wall_s : float, time.time() when it was taken (played recordings: when it was
    due, even if handed out late, so latencies include the reader's lag).
    depth_raw : (h, w) uint16 raw depth (units per metre in camera.depth_scale).
    camera : Camera (intrinsics and camera2world). color : (h, w, 3) uint8 or None.
    q : (n,) joint values (rad) of the robot at stamp_s, or None.
    truth : ground truth of synthetic frames (hit_id (h, w) int64 and scene time), else
    None.
    """

    seq: int
    stamp_s: float
    wall_s: float
    depth_raw: np.ndarray
    camera: Camera
    color: np.ndarray | None = None
    q: np.ndarray | None = None
    truth: dict | None = None


class _Pacer:
    """Sends frames out at their timestamps / rate (rate 0: no waiting). A frame due
    more than `late_s` ago when its turn comes is late: the caller drops it (a live
    camera's driver would have), counted in `dropped_late`."""

    def __init__(self, rate: float, late_s: float = 0.05) -> None:
        if not (np.isfinite(rate) and rate >= 0):
            raise ConfigError(f"--rate: must be >= 0 (0: no waiting), got {rate}")
        self.rate = float(rate)
        self.late_s = float(late_s)
        self.dropped_late = 0
        self._t0_wall: float | None = None
        self._t0_stamp = 0.0

    def due(self, stamp_s: float) -> float | None:
        """Wall time the frame is due (None before the first frame or at rate 0)."""
        if self._t0_wall is None or self.rate == 0:
            return None
        return self._t0_wall + (stamp_s - self._t0_stamp) / self.rate

    def is_late(self, stamp_s: float) -> bool:
        d = self.due(stamp_s)
        if d is not None and time.time() > d + self.late_s:
            self.dropped_late += 1
            return True
        return False

    def wait(self, stamp_s: float) -> float:
        """Wait until the frame is due; returns its capture time: the due time when
        paced (also when handed out late, so that latencies include the reader's lag),
        else now."""
        now = time.time()
        if self._t0_wall is None:
            self._t0_wall, self._t0_stamp = now, stamp_s
            return now
        d = self.due(stamp_s)
        if d is None:
            return now
        if d > now:
            time.sleep(d - now)
        return d


def read_joint_table(path: str | Path) -> tuple[str, list[str], np.ndarray]:
    """A joint_states.csv: (name of its first column, that column's entries as text,
    (m, n) joint values in radians). The header is `t,q1,...,qn` (t in seconds) or,
    for `batch`, `frame_id,q1,...,qn`; DataError naming the file otherwise."""
    try:
        with open(path, newline="", encoding="utf-8") as f:
            rows = [r for r in csv.reader(f) if r]
        head = [c.strip() for c in rows[0]] if rows else []
        keys = [r[0].strip() for r in rows[1:]]
        q = np.array([[float(x) for x in r[1:]] for r in rows[1:]], dtype=float)
    except (OSError, ValueError, IndexError) as exc:
        raise DataError(f"{path}: unreadable joint states ({exc})") from None
    if len(head) < 2 or q.ndim != 2 or q.shape[1] != len(head) - 1 or len(q) == 0:
        raise DataError(
            f"{path}: expected a header t,q1,...,qn (or frame_id,q1,...,qn) and rows "
            "of as many values"
        )
    return head[0], keys, q


def frame_stamps(folder: Path, specs: list, fps: float) -> list[float]:
    """Each frame's time (s): TUM frames their timestamps, other layouts index / fps."""
    tum = (folder / "depth.txt").is_file() or any(folder.glob("assoc*.txt"))
    return [float(s.frame_id) if tum else i / fps for i, s in enumerate(specs)]


class JointStream:
    """Joint states (t_s (m,), q (m, n)) interpolated linearly at any time."""

    def __init__(self, t_s: np.ndarray, q: np.ndarray, where: str = "joint states"):
        t = np.asarray(t_s, dtype=np.float64).reshape(-1)
        qq = np.asarray(q, dtype=np.float64)
        if qq.ndim != 2 or len(qq) != len(t) or len(t) == 0:
            raise DataError(f"{where}: expected (m,) times and (m, n) joints")
        if np.any(np.diff(t) < 0) or not np.all(np.isfinite(qq)):
            raise DataError(f"{where}: times must increase and joints be finite")
        self.t, self.q = t, qq

    @classmethod
    def read_csv(cls, path: Path) -> JointStream:
        key, keys, q = read_joint_table(path)
        try:
            t = np.array([float(k) for k in keys], dtype=float)
        except ValueError:
            raise DataError(
                f"{path}: expected columns t,q1,...,qn (times in s), got {key!r} first"
            ) from None
        return cls(t, q, str(path))

    def at(self, t_s: float) -> np.ndarray:
        """(n,) joints at t_s (held constant outside the recorded span)."""
        return np.array([np.interp(t_s, self.t, col) for col in self.q.T])


class RecordedSource:
    """A recorded sequence played at its timestamps (see the module doc)."""

    def __init__(
        self,
        folder: str | Path,
        rate: float = 1.0,
        fps: float = 30.0,
        max_frames: int | None = None,
        read_color: bool = False,
        camera_override: Camera | None = None,
        loop: int = 1,
    ) -> None:
        from ..exchange.sequence import discover_frames

        self.folder = Path(folder)
        self.specs = discover_frames(self.folder)
        self.pacer = _Pacer(rate)
        if not (np.isfinite(fps) and fps > 0):
            raise ConfigError(f"--fps: must be > 0, got {fps}")
        self.stamps = frame_stamps(self.folder, self.specs, fps)
        self.max_frames = max_frames
        self.read_color = read_color
        self.camera_override = camera_override
        self.loop = max(int(loop), 1)
        js = self.folder / "joint_states.csv"
        self.joints = JointStream.read_csv(js) if js.is_file() else None
        self.name = f"recorded:{self.folder}"
        self._cams: dict[Any, Camera] = {}

    def _camera(self, spec) -> Camera:
        if self.camera_override is not None:
            return self.camera_override
        key = spec.camera if spec.camera is not None else "doc"
        if key not in self._cams:
            from ..exchange.camera_json import camera_from_dict, read_camera

            self._cams[key] = (
                read_camera(spec.camera)
                if spec.camera is not None
                else camera_from_dict(spec.camera_doc, f"{self.folder} default camera")
            )
        return self._cams[key]

    def __iter__(self) -> Iterator[Frame]:
        from ..exchange.images import read_color, read_depth_raw

        seq = 0
        span = (self.stamps[-1] - self.stamps[0]) + (
            self.stamps[1] - self.stamps[0] if len(self.stamps) > 1 else 1 / 30
        )
        for lap in range(self.loop):
            for spec, stamp in zip(self.specs, self.stamps, strict=True):
                if self.max_frames is not None and seq >= self.max_frames:
                    return
                t = stamp + lap * span
                if self.pacer.is_late(t):
                    continue
                depth = read_depth_raw(spec.depth)
                color = (
                    read_color(spec.color)
                    if self.read_color and spec.color is not None
                    else None
                )
                q = None if self.joints is None else self.joints.at(t)
                wall = self.pacer.wait(t)
                yield Frame(seq, t, wall, depth, self._camera(spec), color, q)
                seq += 1

    @property
    def dropped_late(self) -> int:
        return self.pacer.dropped_late

    def close(self) -> None:
        pass


class SyntheticSource:
    """The synthetic live scene at `fps` for `duration_s` (see live.scene).

    joint_state : callable (t_s) -> (n,) q of the arm at render time, or None for a
    fixed `q` (None: no arm in the joint state, only if the scene has no robot).
    prerender : render every frame first and then play them at fps, so that the
    renderer's cost (the simulator's, not the pipeline's) does not set the rate; only
    for a fixed q.
    """

    def __init__(
        self,
        scene: Any,
        fps: float = 30.0,
        duration_s: float = 10.0,
        q: np.ndarray | None = None,
        joint_state: Callable[[float], np.ndarray] | None = None,
        seed: int = 0,
        rate: float = 1.0,
        prerender: bool = False,
    ) -> None:
        if not (np.isfinite(fps) and fps > 0):
            raise ConfigError(f"--fps: must be > 0, got {fps}")
        self.scene = scene
        self.fps = float(fps)
        self.n_frames = max(int(round(duration_s * fps)), 1)
        self.q = None if q is None else np.asarray(q, dtype=np.float64)
        self.joint_state = joint_state
        self.seed = seed
        self.pacer = _Pacer(rate)
        self.name = f"synthetic:{scene.cfg.scenario}"
        self._frames: list[Frame] | None = None
        if prerender:
            if joint_state is not None:
                raise ConfigError("prerender needs a fixed q (no joint-state callback)")
            self._frames = list(self._render_all())

    def _q_at(self, t: float) -> np.ndarray | None:
        return self.joint_state(t) if self.joint_state is not None else self.q

    def _render(self, k: int, rng: np.random.Generator) -> Frame:
        t = k / self.fps
        q = self._q_at(t)
        r = self.scene.render(t, q, rng)
        truth = {"hit_id": r.hit_id, "t_s": t}
        return Frame(k, t, time.time(), r.depth_raw, r.camera, None, q, truth)

    def _render_all(self) -> Iterator[Frame]:
        rng = np.random.default_rng(self.seed)
        for k in range(self.n_frames):
            yield self._render(k, rng)

    def __iter__(self) -> Iterator[Frame]:
        if self._frames is not None:
            for f in self._frames:
                if self.pacer.is_late(f.stamp_s):
                    continue
                wall = self.pacer.wait(f.stamp_s)
                yield replace(f, wall_s=wall)
            return
        rng = np.random.default_rng(self.seed)
        for k in range(self.n_frames):
            if self.pacer.is_late(k / self.fps):
                continue
            self.pacer.wait(k / self.fps)
            yield self._render(k, rng)  # wall_s: when the frame is rendered

    @property
    def dropped_late(self) -> int:
        return self.pacer.dropped_late

    def close(self) -> None:
        pass


def _need(package: str, kind: str):
    import importlib

    try:
        return importlib.import_module(package)
    except ImportError:
        raise ConfigError(
            f"camera {kind!r} needs the Python package {package!r}, which is not "
            f"installed (pip install {package})"
        ) from None


def kinect_v1_camera(camera2world: np.ndarray | None = None) -> Camera:
    """Kinect v1 depth camera with the usual factory intrinsics (525 px, 640x480)."""
    return Camera(
        640, 480, 525.0, 525.0, 319.5, 239.5, 1000.0, 4.0,
        np.eye(4) if camera2world is None else camera2world,
    )  # fmt: skip


class CameraSource:
    """A real depth camera (see the module doc). `camera` overrides intrinsics/pose
    (camera_to_world of a camera.json); without it the pose is the identity."""

    def __init__(
        self, kind: str, camera: Camera | None = None, max_frames: int | None = None
    ) -> None:
        if kind not in CAMERAS:
            raise ConfigError(f"camera {kind!r}: known cameras {', '.join(CAMERAS)}")
        self.kind = kind
        self.module = _need(CAMERAS[kind], kind)
        if kind == "o3d-realsense" and not hasattr(self.module.t.io, "RealSenseSensor"):
            raise ConfigError(
                "camera 'o3d-realsense' needs an Open3D build with RealSense support "
                "(open3d.t.io.RealSenseSensor is missing)"
            )
        if kind == "azure-kinect" and not hasattr(self.module.io, "AzureKinectSensor"):
            raise ConfigError(
                "camera 'azure-kinect' needs an Open3D build with Azure Kinect support "
                "(open3d.io.AzureKinectSensor is missing)"
            )
        if kind == "azure-kinect" and camera is None:
            raise ConfigError("camera 'azure-kinect': give --camera camera.json")
        self.camera = camera
        self.max_frames = max_frames
        self.name = f"camera:{kind}"
        if camera is None:
            log.warning("%s: no --camera given: camera pose is the identity", self.name)

    def __iter__(self) -> Iterator[Frame]:
        grab = getattr(self, f"_frames_{self.kind.replace('-', '_')}")
        for seq, (stamp, depth, cam) in enumerate(grab()):
            if self.max_frames is not None and seq >= self.max_frames:
                return
            yield Frame(seq, stamp, time.time(), depth, cam)

    def _frames_realsense(self):
        rs = self.module
        pipe, cfg = rs.pipeline(), rs.config()
        cfg.enable_stream(rs.stream.depth, 640, 480, rs.format.z16, 30)
        profile = pipe.start(cfg)
        try:
            scale_m = profile.get_device().first_depth_sensor().get_depth_scale()
            intr = profile.get_stream(rs.stream.depth).as_video_stream_profile()
            intr = intr.get_intrinsics()
            cam = self.camera or Camera(
                intr.width, intr.height, intr.fx, intr.fy, intr.ppx, intr.ppy,
                1.0 / scale_m, 10.0,
            )  # fmt: skip
            while True:
                frames = pipe.wait_for_frames(5000)
                d = frames.get_depth_frame()
                yield d.get_timestamp() / 1000.0, np.asanyarray(d.get_data()).copy(), cam
        finally:
            pipe.stop()

    def _frames_kinect1(self):
        fn = self.module
        cam = self.camera or kinect_v1_camera()
        t0 = None
        while True:
            got = fn.sync_get_depth(0, fn.DEPTH_MM)
            if got is None:
                raise DataError("camera kinect1: no Kinect found (freenect)")
            depth, ts = got
            t0 = ts if t0 is None else t0
            yield (ts - t0) / 1e3, np.asarray(depth, dtype=np.uint16), cam
        # (sync_get_depth keeps the device open; freenect.sync_stop closes it)

    def _frames_azure_kinect(self):
        o3d = self.module
        sensor = o3d.io.AzureKinectSensor(o3d.io.AzureKinectSensorConfig())
        if not sensor.connect(0):
            raise DataError("camera azure-kinect: no device found (Open3D)")
        while True:
            rgbd = sensor.capture_frame(True)
            if rgbd is None:
                continue
            yield time.time(), np.asarray(rgbd.depth).astype(np.uint16), self.camera

    def _frames_o3d_realsense(self):
        o3d = self.module
        rs = o3d.t.io.RealSenseSensor()
        rs.init_sensor(o3d.t.io.RealSenseSensorConfig(), 0)
        rs.start_capture(False)
        try:
            cam = self.camera or kinect_v1_camera()
            while True:
                im = rs.capture_frame(True, True)
                depth = np.asarray(im.depth.to_legacy()).astype(np.uint16)
                yield time.time(), depth, cam
        finally:
            rs.stop_capture()

    def close(self) -> None:
        if self.kind == "kinect1":
            self.module.sync_stop()
