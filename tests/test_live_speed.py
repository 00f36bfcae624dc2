"""The live stage-1 shortcuts give the results of the plain filters: the compiled front
end (depth -> metres, range clip, flying pixels) pixel for pixel, and the object filter
on the objects' image window the same objects as on the full image."""

from __future__ import annotations

import numpy as np
import pytest

from kinect2hull.config import FilterConfig
from kinect2hull.filters import flying_pixel_mask, range_mask
from kinect2hull.ingest import depth_to_m
from kinect2hull.live._front_kernel import front_mask
from kinect2hull.live.pipeline import LiveConfig, PrepareState, prepare
from kinect2hull.live.scene import LiveScene, LiveSceneConfig
from kinect2hull.live.selffilter import RobotInView
from kinect2hull.live.sources import Frame


@pytest.fixture(scope="module")
def renders():
    robot = RobotInView.named("jaco")
    scene = LiveScene(LiveSceneConfig(start_s=0.0), robot=robot)
    q = robot.model.configuration("home")
    out = [scene.render(t, q, np.random.default_rng([5, k]))
           for k, t in enumerate((0.0, 0.7, 1.4))]  # fmt: skip
    return out, robot, q


def _reference(raw, cam, fcfg):
    z = depth_to_m(raw, cam)
    good = range_mask(z, fcfg.min_depth_m, fcfg.max_depth_m)
    fly = flying_pixel_mask(np.where(good, z, 0.0), cam.fx, k_sigma=fcfg.flying_k_sigma,
                            radius_px=fcfg.flying_radius_px,
                            max_slope_deg=fcfg.flying_max_slope_deg)  # fmt: skip
    return z, good & ~fly, fly


@pytest.mark.parametrize("radius", [1, 2, 3])
def test_compiled_front_end_equals_the_numpy_filters(renders, radius):
    frames, _, _ = renders
    fcfg = FilterConfig(flying_radius_px=radius)
    flagged = 0
    for r in frames:
        raw = r.depth_raw.copy()
        raw[::37, ::41] = 65535  # beyond the truncation depth
        raw[5:9, 300:310] = 150  # nearer than the range clip
        z_ref, good_ref, fly = _reference(raw, r.camera, fcfg)
        z, good = front_mask(raw, r.camera, fcfg)
        np.testing.assert_array_equal(z, z_ref)
        np.testing.assert_array_equal(good, good_ref)
        flagged += int(fly.sum())
    assert flagged > 100  # the scenes do have flying pixels to find


def test_front_end_on_float_depth_with_nan(renders):
    frames, _, _ = renders
    r = frames[0]
    cam = r.camera
    raw = r.depth_raw.astype(np.float32)
    raw[100:110, 200:210] = np.nan
    raw[200, :50] = np.inf
    fcfg = FilterConfig()
    z_ref, good_ref, _ = _reference(raw, cam, fcfg)
    z, good = front_mask(raw, cam, fcfg)
    np.testing.assert_array_equal(z, z_ref)
    np.testing.assert_array_equal(good, good_ref)


def test_shortcuts_give_the_same_objects(renders):
    frames, robot, q = renders
    fast = LiveConfig()
    plain = LiveConfig(compiled_front=False, crop=False)
    ps_a, ps_b = PrepareState(), PrepareState()
    for k, r in enumerate(frames):
        f = Frame(k, k / 30, 0.0, r.depth_raw, r.camera, q=q)
        a, ps_a = prepare(f, robot, ps_a, fast)
        b, ps_b = prepare(f, robot, ps_b, plain)
        assert len(a.objects) == len(b.objects) >= 2
        for (pa, ia), (pb, ib) in zip(a.objects, b.objects, strict=True):
            np.testing.assert_array_equal(ia, ib)
            np.testing.assert_array_equal(pa, pb)
        np.testing.assert_array_equal(a.depth_m, b.depth_m)


def test_static_frames_skip_the_filter_and_a_new_object_does_not():
    """Noise alone: the object filter is skipped and the hulls are those of running it
    on every frame; a new 3 cm object on the table is found on the frame it appears."""
    from kinect2hull.live.incremental import IncrementalState
    from kinect2hull.live.pipeline import segment
    from kinect2hull.live.static import StaticConfig

    scene = LiveScene(LiveSceneConfig(scenario="box-bottle-static"))
    renders = [scene.render(k / 30, None, np.random.default_rng([11, k]))
               for k in range(5)]  # fmt: skip
    cam = renders[0].camera
    fast, plain = LiveConfig(), LiveConfig(static=StaticConfig(enabled=False))
    out = {}
    for name, cfg in (("fast", fast), ("plain", plain)):
        ps, ss, res = PrepareState(), IncrementalState(), []
        for k, r in enumerate(renders):
            p, ps = prepare(Frame(k, k / 30, 0.0, r.depth_raw, cam), None, ps, cfg)
            o, ss = segment(p, ss, cfg)
            res.append((p, o))
        out[name] = res
    assert [p.counts["filter_skipped"] for p, _ in out["fast"]] == [False] + [True] * 4
    assert not any(p.counts["filter_skipped"] for p, _ in out["plain"])
    for (_, a), (_, b) in zip(out["fast"], out["plain"], strict=True):
        assert [h.id for h in a.hulls] == [h.id for h in b.hulls]
        for x, y in zip(a.hulls, b.hulls, strict=True):
            np.testing.assert_array_equal(x.vertices, y.vertices)
    # a small box (~12 x 12 px) appears on the table, away from the objects
    p0, _ = out["fast"][-1]
    ps_fast = PrepareState()
    for k, r in enumerate(renders[:2]):
        _, ps_fast = prepare(Frame(k, k / 30, 0.0, r.depth_raw, cam), None, ps_fast, fast)
    raw = renders[2].depth_raw.copy()
    table = renders[2].hit_id == len(scene.scene.objects)  # the table's pixels
    v, u = np.nonzero(table)
    c = len(v) // 2
    patch = (slice(v[c] - 6, v[c] + 6), slice(u[c] - 6, u[c] + 6))
    assert table[patch].all()
    raw[patch] = (raw[patch] - 30).astype(raw.dtype)  # 3 cm nearer the camera
    p_new, _ = prepare(Frame(2, 2 / 30, 0.0, raw, cam), None, ps_fast, fast)
    assert not p_new.counts["filter_skipped"]
    assert len(p_new.objects) == len(p0.objects) + 1
