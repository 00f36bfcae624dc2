"""Live pipeline figures: self-filter accuracy and cost, stream throughput and latency,
ZeroMQ round trip.

    OMP_NUM_THREADS=1 python bench/live.py --json [--seconds 10] [--frames 12]

- self_filter_*: the synthetic Kinect renders the JACO's URDF link meshes (full
  detail) at `--frames` configurations (home, and hand-down poses beside and above the
  box and the bottle, seeded), with the Kinect noise model; the self-filter uses the
  model's capsules (padding 1 cm, scale 1). recall = arm pixels removed / arm pixels
  with depth; false_removal = object (box, bottle) pixels removed / object pixels;
  ms = median time of `self_filter_mask` on a 640x480 frame. `self_filter_mesh_*`: the
  same for the URDF-mesh filter (`live.meshfilter`: each link mesh's convex hull,
  padded 1 cm).
- fps, latency_*, dropped, arm_phantoms: `run_live` over processes (read/filter |
  segment | publish) on the moving box-bottle scene with the arm in view, frames
  pre-rendered and played at 30 Hz in real time (the simulator's rendering is not the
  pipeline's cost), `--seconds` long. fps = published hull sets per second; latency =
  frame captured (its due time) -> hull set published; dropped = frames late at the
  reader + frames replaced while segmentation was busy; object_updates = how the
  objects of the published sets were updated (reused, tracked, provisional, ...).
- pubsub_roundtrip_ms: median of 300 publish -> receive -> decode of a 30-hull set over
  tcp://127.0.0.1 (one process, two sockets).
- closed_loop_penetrations: `live.closed_loop` for `--closed-loop-s` simulated seconds
  (the moving box-bottle scene, the arm rendered at its current q at 30 Hz, live hulls
  after a 100 ms modelled latency, the sliding controller at 100 Hz under the scripted
  operator): cycles in which an arm capsule penetrates the true (moving) objects or
  the table; `closed_loop_arm_phantoms`: arm hulls in the sets it published.
The machine's load average is reported beside (other processes share the cores).
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import time

import numpy as np


def _self_filter(n_frames: int, seed: int) -> dict:
    from kinect2hull.live.scene import ARM_ID, LiveScene, LiveSceneConfig
    from kinect2hull.live.selffilter import RobotInView, self_filter_mask
    from kinect2hull.robots import get_robot
    from kinect2hull.sim.replay import start_configuration

    model = get_robot("jaco")
    robot = RobotInView.named("jaco")
    scene = LiveScene(LiveSceneConfig(scenario="box-bottle-static", arm_detail="full"),
                      robot=robot)  # fmt: skip
    rng = np.random.default_rng(seed)
    targets = [None]
    for obj in scene.scene.objects:
        c = np.asarray(obj.pose)[:3, 3]
        top = float(np.asarray(obj.mesh.vertices)[:, 2].max())
        for _ in range(max(n_frames // 2, 1)):
            off = rng.uniform([-0.12, -0.12, 0.04], [0.12, 0.12, 0.14])
            targets.append(np.array([c[0] + off[0], c[1] + off[1], top + off[2]]))
    qs = []
    for t in targets:
        if len(qs) >= n_frames:
            break
        if t is None:
            qs.append(model.configuration("home"))
            continue
        try:
            qs.append(start_configuration(model, t))
        except ValueError:
            continue
    from kinect2hull.live.meshfilter import MeshSelfFilter

    meshes = MeshSelfFilter(robot, "jaco")
    arm_n = arm_hit = obj_n = obj_hit = 0
    m_arm = m_obj = 0
    ms, mesh_ms = [], []
    n_obj = len(scene.scene.objects)
    for k, q in enumerate(qs):
        r = scene.render(0.0, q, np.random.default_rng([seed, k]))
        z = r.depth_raw / r.camera.depth_scale
        segs, rad = robot.capsules_world(q)
        self_filter_mask(z, r.camera, segs, rad)  # warm
        t0 = time.perf_counter()
        m = self_filter_mask(z, r.camera, segs, rad)
        ms.append(1e3 * (time.perf_counter() - t0))
        meshes.mask(z, r.camera, q)  # warm
        t0 = time.perf_counter()
        mm = meshes.mask(z, r.camera, q)
        mesh_ms.append(1e3 * (time.perf_counter() - t0))
        arm = (r.hit_id == ARM_ID) & (z > 0)
        obj = (r.hit_id >= 0) & (r.hit_id < n_obj) & (z > 0)
        arm_n += int(arm.sum())
        arm_hit += int((m & arm).sum())
        obj_n += int(obj.sum())
        obj_hit += int((m & obj).sum())
        m_arm += int((mm & arm).sum())
        m_obj += int((mm & obj).sum())
    return {
        "self_filter_recall": round(arm_hit / max(arm_n, 1), 5),
        "self_filter_false_removal": round(obj_hit / max(obj_n, 1), 5),
        "self_filter_ms": round(float(np.median(ms)), 3),
        "self_filter_mesh_recall": round(m_arm / max(arm_n, 1), 5),
        "self_filter_mesh_false_removal": round(m_obj / max(obj_n, 1), 5),
        "self_filter_mesh_ms": round(float(np.median(mesh_ms)), 3),
        "self_filter_frames": len(qs),
        "self_filter_arm_pixels": arm_n,
        "self_filter_object_pixels": obj_n,
        "arm_geometry": scene.arm_geometry,
    }


def _stream(seconds: float, rate: float, seed: int, geometry: str) -> dict:
    from kinect2hull.live.pipeline import LiveConfig
    from kinect2hull.live.run import SourceSpec, run_live
    from kinect2hull.live.selffilter import SelfFilterConfig

    spec = SourceSpec(kind="synthetic", scenario="box-bottle-moving", robot="jaco",
                      duration_s=seconds, rate=rate, prerender=True,
                      seed=seed)  # fmt: skip
    cfg = LiveConfig(seed=seed, selffilter=SelfFilterConfig(geometry=geometry))
    return run_live(spec, cfg, processes=True)


def _closed_loop(seconds: float, seed: int) -> dict:
    from kinect2hull.live.closed_loop import ClosedLoopConfig, run_closed_loop
    from kinect2hull.live.pipeline import LiveConfig

    run = run_closed_loop(ClosedLoopConfig(max_time_s=seconds), LiveConfig(seed=seed),
                          seed)  # fmt: skip
    return run.metrics


def _roundtrip() -> float:
    from kinect2hull.hulls import hull_from_points
    from kinect2hull.stream import Publisher, Subscriber

    rng = np.random.default_rng(0)
    hulls = [
        hull_from_points(rng.normal(size=(40, 3)) * 0.03 + [0.4, 0, 0.1], f"obj{i}-p0", i)
        for i in range(30)
    ]
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    addr = f"tcp://127.0.0.1:{port}"
    with Publisher(addr, hwm=100) as pub, Subscriber(addr, hwm=100) as sub:
        for _ in range(100):  # slow joiner
            pub.publish([], 0.0)
            if sub.recv(0.05) is not None:
                break
        while sub.recv(0.2) is not None:
            pass
        ts = []
        for _ in range(300):
            t0 = time.perf_counter()
            pub.publish(hulls, time.time())
            m = sub.recv(2.0)
            if m is None:
                continue
            m.hulls()
            ts.append(1e3 * (time.perf_counter() - t0))
    return round(float(np.median(ts)), 4)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--frames", type=int, default=12)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--closed-loop-s", type=float, default=20.0)
    ap.add_argument("--self-filter", choices=("capsules", "meshes"), default="capsules",
                    help="self-filter geometry of the stream (fps, latency, phantoms)")
    args = ap.parse_args()
    load0 = os.getloadavg()[0]
    out = _self_filter(args.frames, args.seed)
    paced = _stream(args.seconds, 1.0, args.seed, args.self_filter)
    cl = _closed_loop(args.closed_loop_s, args.seed)
    out.update(
        {
            "fps": paced["fps"],
            "latency_median_ms": paced["latency_median_ms"],
            "latency_p99_ms": paced["latency_p99_ms"],
            "dropped": paced["dropped"],
            "dropped_late": paced["dropped_late"],
            "dropped_segment_busy": paced["dropped_segment_busy"],
            "frames_in": paced["frames_in"] + paced["dropped_late"],
            "published": paced["published"],
            "stage_median_ms": paced["stage_median_ms"],
            "object_updates": paced["object_updates"],
            "arm_phantoms": paced["arm_phantoms"],
            "closed_loop_penetrations": cl["closed_loop_penetrations"],
            "closed_loop_arm_phantoms": cl["arm_phantoms"],
            "closed_loop_min_clearance_m": cl["min_true_clearance_m"],
            "closed_loop_simulated_s": cl["simulated_s"],
            "closed_loop_phases": cl["phases"],
            "pubsub_roundtrip_ms": _roundtrip(),
            "stream_self_filter": args.self_filter,
            "load_average_1min": [round(load0, 2), round(os.getloadavg()[0], 2)],
            "cpu_count": os.cpu_count(),
        }
    )
    if args.json:
        print(json.dumps(out, indent=2, sort_keys=True))
    else:
        for k, v in sorted(out.items()):
            print(f"{k:>28}: {v}")


if __name__ == "__main__":
    main()
