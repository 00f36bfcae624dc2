"""Rigid tracking of a pushed object (live.rigid, live.incremental): the tracked hulls
match a re-segmentation at the new place; shape changes are not tracked."""

from __future__ import annotations

import numpy as np
import pytest

from kinect2hull.live.incremental import IncrementalConfig, IncrementalState, update
from kinect2hull.live.pipeline import LiveConfig, PrepareState, prepare
from kinect2hull.live.rigid import RigidConfig, kabsch, key_cloud, register
from kinect2hull.live.scene import LiveScene, LiveSceneConfig
from kinect2hull.live.sources import Frame

PUSH_M = (0.01, -0.035, 0.0)


@pytest.fixture(scope="module")
def frames():
    """Frame 0 and the frame after the bottle was pushed by PUSH_M (noisy Kinect)."""
    scene = LiveScene(LiveSceneConfig(start_s=0.0, speed_m_s=0.05, displacement_m=PUSH_M))
    cfg = LiveConfig()
    out = []
    ps = PrepareState()
    for k, t in enumerate((0.0, 2.0)):
        r = scene.render(t, None, np.random.default_rng([7, k]))
        p, ps = prepare(Frame(k, t, 0.0, r.depth_raw, r.camera), None, ps, cfg)
        out.append(p)
    return out, np.linalg.norm(PUSH_M)


def _update(state, p, icfg):
    cfg = LiveConfig()
    return update(state, p.objects, p.camera, p.depth_m.astype(float), p.plane, None,
                  cfg.segment, icfg, 0)  # fmt: skip


def _object_hulls(hulls, obj):
    return [h for h in hulls if h.object == obj]


def test_tracked_hulls_of_a_pushed_object_match_its_resegmentation(frames):
    (p0, p1), _ = frames
    icfg = IncrementalConfig()
    fh0, st = _update(IncrementalState(), p0, icfg)
    fh1, _ = _update(st, p1, icfg)
    assert fh1.counts["tracked"] == 1 and fh1.counts["segmented"] == 0
    assert fh1.counts["reused"] == 1  # the box did not move
    full, _ = _update(IncrementalState(), p1, IncrementalConfig(full=True))
    moving = {h.object for h in fh1.hulls} - {
        h.object for h in fh1.hulls if any(h is g for g in fh0.hulls)
    }
    assert len(moving) == 1
    (obj,) = moving
    tracked = _object_hulls(fh1.hulls, obj)
    before = _object_hulls(fh0.hulls, obj)
    # ids are kept, and the hulls moved by the push
    assert [h.id for h in tracked] == [h.id for h in before]
    shift = np.mean([h.centroid for h in tracked], 0) - np.mean(
        [h.centroid for h in before], 0
    )
    np.testing.assert_allclose(shift, PUSH_M, atol=0.004)
    # the re-segmented object at the new place (nearest centroid among full's objects)
    cen = np.mean(np.vstack([h.vertices for h in tracked]), 0)
    objs = {h.object for h in full.hulls}
    best = min(objs, key=lambda o: np.linalg.norm(
        np.mean(np.vstack([h.vertices for h in _object_hulls(full.hulls, o)]), 0) - cen))
    ref = _object_hulls(full.hulls, best)
    vt = np.vstack([h.vertices for h in tracked])
    vr = np.vstack([h.vertices for h in ref])
    # the completed back side depends on the view (here up to 1.5 cm between the two
    # frames' own segmentations); hulls left where they were would be 3.5 cm off
    np.testing.assert_allclose(vt.min(0), vr.min(0), atol=0.02)
    np.testing.assert_allclose(vt.max(0), vr.max(0), atol=0.02)
    v0 = np.vstack([h.vertices for h in before])
    assert np.max(np.abs(v0.max(0) - vr.max(0))) > 0.03  # (so the test can fail)
    vol_t, vol_r = sum(h.volume_m3 for h in tracked), sum(h.volume_m3 for h in ref)
    assert vol_t == pytest.approx(vol_r, rel=0.15)


def test_registration_recovers_a_motion_and_rejects_other_shapes(frames):
    (p0, p1), push = frames
    cam = p0.camera
    rc = RigidConfig()
    sizes = [len(o[0]) for o in p0.objects]
    a, b = (o[0] for o in p0.objects[:2])
    key = key_cloud(a, cam.center_world, cam.fx, rc)
    # a pure motion of the key points themselves (with a small turn) is recovered
    ang = np.deg2rad(5.0)
    t = np.eye(4)
    t[:3, :3] = [[np.cos(ang), -np.sin(ang), 0], [np.sin(ang), np.cos(ang), 0], [0, 0, 1]]
    t[:3, 3] = [0.02, -0.01, 0.0]
    c = a.mean(0)
    t[:3, 3] += c - t[:3, :3] @ c  # turn about the object's centre
    moved = a @ t[:3, :3].T + t[:3, 3]
    reg = register(key, moved, np.eye(4), rc)
    assert reg.ok, reg
    back = key.points @ reg.transform[:3, :3].T + reg.transform[:3, 3]
    truth = key.points @ t[:3, :3].T + t[:3, 3]
    assert np.max(np.linalg.norm(back - truth, axis=1)) < 0.004
    # another object's points, or the object merged with a neighbour, are not tracked
    assert not register(key, b, np.eye(4), rc).ok
    merged = np.vstack([a, b[: len(b) // 2]])
    assert not register(key, merged, np.eye(4), rc).ok
    # half of the object gone (cut across): not tracked either
    half = a[a[:, 0] < np.median(a[:, 0])]
    assert not register(key, half, np.eye(4), rc).ok
    assert min(sizes) > 200


def test_kabsch_is_exact_on_noise_free_points():
    rng = np.random.default_rng(3)
    p = rng.normal(size=(50, 3))
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    q *= np.sign(np.linalg.det(q))
    t = np.eye(4)
    t[:3, :3], t[:3, 3] = q, [0.1, -0.2, 0.3]
    np.testing.assert_allclose(kabsch(p, p @ q.T + t[:3, 3]), t, atol=1e-9)


def test_provisional_hull_contains_the_object(frames):
    """The provisional hull (points + their shadow down to the table) holds the true
    object (mesh vertices above the table), so it is safe to publish meanwhile."""
    from kinect2hull.live.refine import provisional_hulls

    (p0, _), _ = frames
    scene = LiveScene(LiveSceneConfig(start_s=0.0, speed_m_s=0.05, displacement_m=PUSH_M))
    meshes = scene.object_meshes(0.0)
    for pts, _ in p0.objects:
        (h,) = provisional_hulls(pts, 0, p0.camera.center_world, p0.plane)
        assert h.meta["completion"] == "provisional"
        assert h.contains(pts, 1e-6).all()
        # the object this cluster is: the mesh whose vertices are nearest
        d = [np.linalg.norm(np.asarray(m.vertices).mean(0)[:2] - pts.mean(0)[:2])
             for m in meshes]  # fmt: skip
        v = np.asarray(meshes[int(np.argmin(d))].vertices)
        v = v[v[:, 2] > 0.005]
        assert np.mean(h.contains(v, 0.01)) >= 0.95


def test_background_segmentation_lands_and_equals_the_direct_one(frames):
    """With a Refiner, a new object is published at once with a provisional hull; the
    full segmentation lands a few frames later and is what segmenting at once gives."""
    import time

    from kinect2hull.live.refine import Refiner

    (p0, _), _ = frames
    icfg = IncrementalConfig()
    direct, _ = _update(IncrementalState(), p0, icfg)
    ref = Refiner()
    try:
        fh, st = _update_r(IncrementalState(), p0, icfg, ref)
        assert fh.counts["provisional"] == len(p0.objects) and fh.counts["segmented"] == 0
        assert all(h.meta["completion"] == "provisional" for h in fh.hulls)
        refined = 0
        for _ in range(300):  # at most 30 s on a loaded machine
            fh, st = _update_r(st, p0, icfg, ref)
            refined += fh.counts["refined"]
            if refined == len(p0.objects):
                break
            time.sleep(0.1)
        assert refined == len(p0.objects) and ref.pending() == 0 and not ref.failed
        assert [h.id for h in fh.hulls] == [h.id for h in direct.hulls]
        for a, b in zip(fh.hulls, direct.hulls, strict=True):
            np.testing.assert_allclose(a.vertices, b.vertices, atol=1e-9)
    finally:
        ref.close()


def _update_r(state, p, icfg, refiner):
    cfg = LiveConfig()
    return update(state, p.objects, p.camera, p.depth_m.astype(float), p.plane, None,
                  cfg.segment, icfg, 0, refiner)  # fmt: skip


def test_latest_frame_wins_and_every_drop_is_counted():
    import queue

    from kinect2hull.live.pipeline import _put_latest

    q = queue.Queue(maxsize=1)
    assert _put_latest(q, 1) == 0
    assert _put_latest(q, 2) == 1  # frame 1 was waiting: dropped, 2 waits now
    assert _put_latest(q, 3) == 1
    assert q.get_nowait() == 3 and q.empty()
