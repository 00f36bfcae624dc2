"""Live pipeline: incremental hulls vs full recomputation, plane tracking, sources,
missing camera packages, the `live` command end to end (inline and processes)."""

from __future__ import annotations

import importlib.util
import json
import socket
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest

from kinect2hull.config import FilterConfig
from kinect2hull.errors import ConfigError
from kinect2hull.live.incremental import IncrementalConfig
from kinect2hull.live.pipeline import LiveConfig, run_inline
from kinect2hull.live.plane import PlaneState, PlaneTrackConfig, track_plane
from kinect2hull.live.rigid import RigidConfig
from kinect2hull.live.scene import LiveScene, LiveSceneConfig
from kinect2hull.live.sources import CameraSource, RecordedSource, SyntheticSource


@pytest.fixture(scope="module")
def static_scene():
    return LiveScene(LiveSceneConfig(scenario="box-bottle-static", noise=False))


def _run(source, cfg, robot=None):
    out = []
    stats = run_inline(source, robot, cfg, out.append)
    return out, stats


def _same(a, b) -> bool:
    return [h.id for h in a] == [h.id for h in b] and all(
        np.array_equal(x.vertices, y.vertices) and np.array_equal(x.planes, y.planes)
        for x, y in zip(a, b, strict=True)
    )


def test_incremental_equals_full_recomputation_on_static_frames(static_scene):
    src = SyntheticSource(static_scene, fps=30, duration_s=4 / 30, rate=0)
    inc, stats = _run(src, LiveConfig())
    full, _ = _run(src, LiveConfig(incremental=IncrementalConfig(full=True)))
    assert stats.published == 4 and stats.dropped == 0
    assert len(inc[0].hulls) >= 2
    for a, b in zip(inc, full, strict=True):
        assert _same(a.hulls, b.hulls)
    assert [r.counts["segmented"] for r in inc] == [2, 0, 0, 0]
    assert all(r.counts["segmented"] == 2 for r in full)


@pytest.mark.parametrize("rigid", [False, True])
def test_noise_alone_does_not_resegment_and_motion_does(rigid):
    scene = LiveScene(LiveSceneConfig(start_s=0.0, speed_m_s=0.05,
                                      displacement_m=(0.0, -0.08, 0.0)))  # fmt: skip
    # 0.05 m/s at 5 frames/s: 1 cm per frame, beyond the 4 mm shift threshold
    src = SyntheticSource(scene, fps=5, duration_s=1.0, rate=0, seed=4)
    icfg = IncrementalConfig(rigid=RigidConfig(enabled=rigid))
    res, _ = _run(src, LiveConfig(incremental=icfg))
    moving_ids = {h.id for h in res[0].hulls if h.object == 1}
    box_ids = {h.id for h in res[0].hulls if h.object == 0}
    assert box_ids and moving_ids
    for r in res[1:]:
        assert r.counts["reused"] >= 1  # the box: noise alone never re-segments it
        # the bottle moved 1 cm since its key frame: tracked (a pure translation), or
        # re-segmented without rigid tracking
        assert r.counts["tracked" if rigid else "segmented"] == 1
        assert r.counts["segmented" if rigid else "tracked"] == 0
        assert box_ids <= {h.id for h in r.hulls}  # ids stay (tracked)
        if rigid:
            assert moving_ids == {h.id for h in r.hulls if h.object == 1}
    # the published bottle hull follows the bottle
    y0 = np.mean([h.centroid[1] for h in res[0].hulls if h.object == 1])
    y1 = np.mean([h.centroid[1] for h in res[-1].hulls if h.object == 1])
    assert y1 - y0 == pytest.approx(scene.displacement(0.8)[1], abs=0.01)


def test_plane_is_tracked_and_refitted_when_its_inliers_drop():
    rng = np.random.default_rng(0)
    xy = rng.uniform(-0.5, 0.5, (4000, 2))
    table = np.column_stack([xy, rng.normal(0.0, 0.002, 4000)])
    fcfg = FilterConfig()
    view = np.array([1.0, 0.0, 1.0])
    p, st, refit = track_plane(table, PlaneState(), fcfg, PlaneTrackConfig(), rng, view)
    assert refit and st.fits == 1
    np.testing.assert_allclose(np.abs(p[:3]), [0, 0, 1], atol=0.01)
    p2, st, refit = track_plane(table[:3500], st, fcfg, PlaneTrackConfig(), rng, view)
    assert not refit and st.fits == 1 and np.array_equal(p, p2)
    moved = table + [0.0, 0.0, 0.05]  # the table moved: no inliers left
    p3, st, refit = track_plane(moved, st, fcfg, PlaneTrackConfig(), rng, view)
    assert refit and st.fits == 2 and p3[3] == pytest.approx(-0.05, abs=0.003)


def _sequence(tmp_path, n=3):
    from kinect2hull.exchange.camera_json import write_camera
    from kinect2hull.exchange.images import write_depth_png

    scene = LiveScene(LiveSceneConfig(scenario="box-bottle-static"))
    rng = np.random.default_rng(0)
    seq = tmp_path / "seq"
    for k in range(n):
        r = scene.render(0.0, None, rng)
        write_depth_png(seq / f"frame_{k:03d}" / "depth.png", r.depth_raw)
        write_camera(seq / f"frame_{k:03d}" / "camera.json", r.camera)
    return seq


def test_recorded_source_timestamps_and_joint_states(tmp_path):
    seq = _sequence(tmp_path)
    (seq / "joint_states.csv").write_text("t,q1,q2\n0.0,0.0,1.0\n0.1,1.0,1.0\n")
    frames = list(RecordedSource(seq, rate=0, fps=20.0))
    assert [f.seq for f in frames] == [0, 1, 2]
    np.testing.assert_allclose([f.stamp_s for f in frames], [0.0, 0.05, 0.1])
    np.testing.assert_allclose(frames[1].q, [0.5, 1.0])
    assert frames[0].depth_raw.dtype == np.uint16
    with pytest.raises(ConfigError, match="rate"):
        RecordedSource(seq, rate=-1)


@pytest.mark.parametrize(
    "kind,package", [("realsense", "pyrealsense2"), ("kinect1", "freenect")]
)
def test_missing_camera_package_is_a_clear_error(kind, package):
    if importlib.util.find_spec(package) is not None:
        pytest.skip(f"{package} is installed")
    with pytest.raises(ConfigError, match=f"needs the Python package '{package}'"):
        CameraSource(kind)
    with pytest.raises(ConfigError, match="known cameras"):
        CameraSource("webcam")


def _cli(*args, timeout=240):
    return subprocess.run(
        [sys.executable, "-m", "kinect2hull", *args], capture_output=True, text=True,
        timeout=timeout,
    )  # fmt: skip


def test_live_cli_missing_camera_package():
    if importlib.util.find_spec("pyrealsense2") is not None:
        pytest.skip("pyrealsense2 is installed")
    r = _cli("live", "camera:realsense", "--inline")
    assert r.returncode == 2
    assert "pyrealsense2" in r.stderr and "Traceback" not in r.stderr


def test_live_records_and_publishes_every_frame(tmp_path):
    from kinect2hull.live.record import read_stream
    from kinect2hull.live.run import SourceSpec, run_live
    from kinect2hull.stream import Subscriber, decode

    seq = _sequence(tmp_path)
    out = tmp_path / "out"
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    addr = f"tcp://127.0.0.1:{port}"
    got = []
    with Subscriber(addr, hwm=100) as sub:
        spec = SourceSpec(kind="recorded", path=str(seq), rate=0)
        summary = run_live(spec, LiveConfig(), publish=addr, out_dir=out,
                           processes=False,
                           on_result=lambda r: got.append(sub.latest()))  # fmt: skip
    assert summary["published"] == 3 and summary["dropped"] == 0
    msgs = [decode(p) for p in read_stream(out / "stream.k2hs")]
    assert [m.seq for m in msgs] == [0, 1, 2]
    assert all(m.n_hulls >= 2 for m in msgs)
    assert [m.ids for m in msgs[1:]] == [msgs[0].ids] * 2  # unchanged objects keep ids
    rows = (out / "frames.csv").read_text().splitlines()
    assert len(rows) == 4 and (out / "hulls.json").is_file()
    saved = json.loads((out / "summary.json").read_text())
    assert saved["published"] == 3


@pytest.mark.parametrize("fused", [True, False])
def test_live_processes_account_for_every_frame(tmp_path, fused):
    from kinect2hull.live.run import SourceSpec, run_live

    seq = _sequence(tmp_path, n=4)
    spec = SourceSpec(kind="recorded", path=str(seq), rate=0)
    # a queue of one frame and no waiting: frames are published or counted as dropped
    cfg = replace(LiveConfig(), queue_size=1, fused_segment=fused)
    s = run_live(spec, cfg, processes=True, timeout_s=300)
    assert s["errors"] == []
    assert s["frames_in"] == 4
    assert s["published"] + s["dropped_segment_busy"] == 4 and s["published"] >= 1
    if fused:  # the segment stage runs in the reader: it takes every frame
        assert s["published"] == 4
    # the first frame's objects were new: provisional hulls, refined in the worker
    # (or not yet, when the stream ended first), never segmented on the frame path
    u = s["object_updates"]
    assert u["provisional"] >= 2 and u["segmented"] == 0


def test_closed_loop_short_run(tmp_path):
    """The closed loop for 1 simulated second at 10 frames/s: the arm in the camera,
    live hulls, the sliding controller; outputs written, nothing penetrated, no hull of
    the arm itself."""
    from kinect2hull.live.closed_loop import ClosedLoopConfig, run_closed_loop
    from kinect2hull.live.record import write_closed_loop

    cfg = ClosedLoopConfig(fps=10.0, max_time_s=1.0, phases="first")
    run = run_closed_loop(cfg, LiveConfig(), seed=0)
    m = run.metrics
    assert m["cycles"] == 100 and m["published_sets"] >= 9
    assert m["closed_loop_penetrations"] == 0 and m["arm_phantoms"] == 0
    assert all(r["hull_age_s"] <= 0.1 + 0.1 + 1e-9 for r in run.rows[20:])
    written = write_closed_loop(tmp_path / "cl", run, gif=False)  # GIF: test_live_gif
    assert {p.name for p in written} == {"trajectory.csv", "metrics.json", "replay.png"}
    rows = (tmp_path / "cl" / "trajectory.csv").read_text().splitlines()
    assert len(rows) == 101


def test_closed_loop_needs_its_options():
    r = _cli("live", "--synthetic", "box-bottle-moving", "--robot", "jaco",
             "--replay", "sliding")  # fmt: skip
    assert r.returncode == 2 and "-o OUT" in r.stderr


def test_object_hidden_by_the_robot_keeps_its_hulls(static_scene):
    """Pixels of the box covered by the robot mask (the arm in front): the box keeps
    the hulls it had instead of shrinking to its visible part."""
    from kinect2hull.live.incremental import IncrementalState, update
    from kinect2hull.live.pipeline import PrepareState, prepare
    from kinect2hull.live.sources import Frame

    cfg = LiveConfig()
    r = static_scene.render(0.0, None, np.random.default_rng(0))
    f0 = Frame(0, 0.0, 0.0, r.depth_raw, r.camera)
    p0, ps = prepare(f0, None, PrepareState(), cfg)
    args = (r.camera, p0.depth_m.astype(float), p0.plane)
    fh0, st = update(IncrementalState(), p0.objects, *args, None, cfg.segment,
                     cfg.incremental, 0)  # fmt: skip
    box = r.hit_id == 0
    cols = np.nonzero(box.any(axis=0))[0]
    hide = box & (np.arange(r.camera.width)[None, :] < np.median(cols))
    raw = r.depth_raw.copy()
    raw[hide] = 0
    p1, _ = prepare(Frame(1, 1 / 30, 0.0, raw, r.camera), None, ps, cfg)
    fh1, st = update(st, p1.objects, *args, hide, cfg.segment, cfg.incremental, 0)
    assert fh1.counts["occluded_kept"] == 1 and fh1.counts["segmented"] == 0
    assert _same(fh0.hulls, fh1.hulls)
    # without the mask the shrunken box is re-segmented
    fh2, _ = update(st, p1.objects, *args, None, cfg.segment, cfg.incremental, 0)
    assert fh2.counts["segmented"] == 1
