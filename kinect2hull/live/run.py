"""`kinect2hull live`: build the source and the robot, run the pipeline, publish.

`SourceSpec` is plain data, so the read/filter process can build the source itself
(`build_source`, `build_robot` are module-level and picklable). `run_live` runs the
pipeline inline or over processes, publishes every hull set (ZeroMQ), records it
(`--out`), and returns the run's statistics: frames in, published, dropped (late at
the reader, or the segment stage busy), throughput, latency frame -> published,
per-stage median timings, how the objects of the published sets were updated
(`object_updates`: reused, tracked, segmented, provisional, refined, ...), and for
synthetic frames with the arm in view the number of published hulls that are the arm
itself (`arm_phantoms`).
"""

from __future__ import annotations

import functools
import logging
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from ..errors import ConfigError
from .pipeline import LiveConfig, LiveResult, run_inline, run_processes

log = logging.getLogger("kinect2hull")

PHANTOM_NEAR_ARM_M = 0.03  # a hull vertex this close to the arm's capsules is "on" it
PHANTOM_TRUE_BOX_M = 0.02  # ... unless it is this close to a true object's box
OBJECT_COUNTS = ("reused", "tracked", "segmented", "provisional", "refined", "refreshed",
                 "track_failed", "occluded_kept")  # summed over the published sets


@dataclass(frozen=True)
class SourceSpec:
    """What to read: "recorded" (path), "synthetic" (scenario) or "camera" (path =
    camera kind). Times in seconds, q in radians."""

    kind: str
    path: str | None = None
    scenario: str = "box-bottle-moving"
    rate: float = 1.0
    fps: float = 30.0
    duration_s: float = 10.0
    max_frames: int | None = None
    q: tuple[float, ...] | None = None
    robot: str | None = None
    base_xyz: tuple[float, float, float] | None = None
    camera_json: str | None = None
    seed: int = 0
    prerender: bool = False
    arm_detail: str = "hull"
    robots_dir: str | None = None


def build_robot(spec: SourceSpec):
    """The RobotInView of the spec, or None without --robot."""
    if spec.robot is None:
        return None
    from .selffilter import RobotInView

    base = None
    if spec.base_xyz is not None:
        base = np.eye(4)
        base[:3, 3] = spec.base_xyz
    return RobotInView.named(spec.robot, base)


def build_source(spec: SourceSpec):
    """The frame source of the spec (see live.sources)."""
    from .sources import CameraSource, RecordedSource, SyntheticSource

    cam = None
    if spec.camera_json:
        from ..exchange.camera_json import read_camera

        cam = read_camera(spec.camera_json)
    if spec.kind == "recorded":
        src = RecordedSource(spec.path, rate=spec.rate, fps=spec.fps,
                             max_frames=spec.max_frames, camera_override=cam)  # fmt: skip
        if spec.q is not None and src.joints is None:
            from .sources import JointStream

            src.joints = JointStream(np.zeros(1), np.array([spec.q]), "--q")
        return src
    if spec.kind == "synthetic":
        from .scene import LiveScene, LiveSceneConfig

        robot = build_robot(spec)
        scfg = LiveSceneConfig(scenario=spec.scenario, arm_detail=spec.arm_detail,
                               robots_dir=spec.robots_dir)  # fmt: skip
        scene = LiveScene(scfg, robot=robot, robot_name=spec.robot or "jaco")
        q = spec.q
        if robot is not None and q is None:
            q = tuple(robot.model.configuration("home"))
        dur = spec.duration_s
        if spec.max_frames is not None:
            dur = min(dur, spec.max_frames / spec.fps)
        return SyntheticSource(scene, fps=spec.fps, duration_s=dur,
                               q=None if q is None else np.array(q), seed=spec.seed,
                               rate=spec.rate, prerender=spec.prerender)  # fmt: skip
    if spec.kind == "camera":
        return CameraSource(spec.path, camera=cam, max_frames=spec.max_frames)
    raise ConfigError(f"source kind {spec.kind!r}: expected recorded|synthetic|camera")


def check_spec(spec: SourceSpec) -> None:
    """Fail early, in the calling process, on what can be known before streaming: the
    recording's layout, a missing camera package, a robot without joint states."""
    if spec.kind in ("recorded", "camera"):
        src = build_source(spec)
        if spec.robot is not None and getattr(src, "joints", None) is None:
            raise ConfigError(
                f"{spec.path}: the robot self-filter needs joint states: give --q, or "
                "put a joint_states.csv (t,q1,...,qn) beside the recording"
            )


def arm_phantoms(hulls: list, robot, q, truth_boxes=None) -> int:
    """Hulls lying on the arm: most vertices within PHANTOM_NEAR_ARM_M of a capsule
    surface, and, when `truth_boxes` ((m, 2, 3) [min; max] of the true objects) are
    given, most vertices outside every true object's box grown by PHANTOM_TRUE_BOX_M
    (without them an object part within 3 cm of the gripper counts too: the figure
    then errs toward more phantoms)."""
    return len(phantom_ids(hulls, robot, q, truth_boxes))


def phantom_ids(hulls: list, robot, q, truth_boxes=None) -> list[str]:
    """Ids of the hulls `arm_phantoms` counts."""
    if robot is None or q is None or not hulls:
        return []
    from ..robots.capsules import distance_to_segments

    segs, rad = robot.capsules_world(q)
    out = []
    for h in hulls:
        d = distance_to_segments(h.vertices, segs[:, 0], segs[:, 1]) - rad[None, :]
        if np.mean(d.min(axis=1) <= PHANTOM_NEAR_ARM_M) <= 0.5:
            continue
        if truth_boxes is not None and len(truth_boxes):
            lo = truth_boxes[:, 0][None] - PHANTOM_TRUE_BOX_M
            hi = truth_boxes[:, 1][None] + PHANTOM_TRUE_BOX_M
            v = h.vertices[:, None, :]
            inside = np.all((v >= lo) & (v <= hi), axis=2).any(axis=1)
            if np.mean(inside) > 0.5:
                continue
        out.append(h.id)
    return out


def _median(xs) -> float | None:
    return round(float(np.median(xs)), 3) if len(xs) else None


def run_live(
    spec: SourceSpec,
    cfg: LiveConfig,
    publish: str | None = None,
    out_dir: str | Path | None = None,
    processes: bool = True,
    timeout_s: float = 3600.0,
    on_result=None,
) -> dict:
    """Run the live pipeline on `spec`; returns the summary (also OUT/summary.json)."""
    from ..stream import Publisher, encode

    check_spec(spec)
    pub = Publisher(publish) if publish else None
    rec = None
    if out_dir is not None:
        from .record import Recorder

        rec = Recorder(out_dir)
    robot_here = build_robot(spec)
    lat, wall_pub, timings = [], [], {}
    objects = dict.fromkeys(OBJECT_COUNTS, 0)
    phantoms = [0]
    seqs = []

    def publish_one(res: LiveResult) -> None:
        now = time.time()
        kw = dict(source_stamp=res.stamp_s, support_plane=res.plane)
        if pub is not None:
            parts = pub.publish(res.hulls, res.wall_s, publish_stamp=now, **kw)
        else:
            parts = encode(res.hulls, len(seqs), res.wall_s, publish_stamp=now, **kw)
        if rec is not None:
            rec.add(parts, res, now)
        lat.append(1e3 * (now - res.wall_s))
        wall_pub.append(now)
        seqs.append(res.seq)
        for k, v in res.timings_ms.items():
            timings.setdefault(k, []).append(v)
        for k in OBJECT_COUNTS:
            objects[k] += int(res.counts.get(k, 0))
        if spec.kind == "synthetic" and robot_here is not None:
            phantoms[0] += arm_phantoms(res.hulls, robot_here, res.q)
        if on_result is not None:
            on_result(res)

    t0 = time.time()
    try:
        if processes:
            stats = run_processes(
                functools.partial(build_source, spec),
                functools.partial(build_robot, spec) if spec.robot else None,
                cfg, publish_one, timeout_s,
            )  # fmt: skip
        else:
            stats = run_inline(build_source(spec), robot_here, cfg, publish_one)
    finally:
        if pub is not None:
            pub.close()
    elapsed = time.time() - t0
    span = wall_pub[-1] - wall_pub[0] if len(wall_pub) > 1 else 0.0
    summary = {
        "source": asdict(spec),
        "mode": "processes" if processes else "inline",
        "publish": publish,
        "frames_in": stats.frames_in,
        "published": stats.published,
        "dropped": stats.dropped,
        "dropped_late": stats.dropped_late,
        "dropped_segment_busy": stats.dropped_segment_busy,
        "fps": round((len(wall_pub) - 1) / span, 2) if span > 0 else None,
        "latency_median_ms": _median(lat),
        "latency_p99_ms": round(float(np.percentile(lat, 99)), 3) if lat else None,
        "stage_median_ms": {k: _median(v) for k, v in sorted(timings.items())},
        "object_updates": objects,
        "arm_phantoms": phantoms[0] if spec.robot else None,
        "elapsed_s": round(elapsed, 3),
        "errors": stats.errors,
    }
    if rec is not None:
        summary["outputs"] = [str(p) for p in rec.close(summary)]
    return summary
