"""bench/real_frames.py times each frame beside its fixed-rules peer (the segmentation
before the seen-free work) in the same run, for the time target of issue 12."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def rf():
    spec = importlib.util.spec_from_file_location(
        "real_frames", ROOT / "bench/real_frames.py"
    )
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_peer_summary_is_the_ratio_of_the_medians(rf):
    frames = [
        {
            "cpu_ms": 300.0,
            "ms": 310.0,
            "cpu_ms_fixed_rules": 100.0,
            "ms_fixed_rules": 110.0,
        },
        {
            "cpu_ms": 100.0,
            "ms": 120.0,
            "cpu_ms_fixed_rules": 200.0,
            "ms_fixed_rules": 210.0,
        },
        {
            "cpu_ms": 200.0,
            "ms": 220.0,
            "cpu_ms_fixed_rules": 400.0,
            "ms_fixed_rules": 410.0,
        },
    ]
    s = rf._peer_summary(frames)
    assert s["median_cpu_ms_fixed_rules"] == 200.0
    assert s["median_ms_fixed_rules"] == 210.0
    assert s["median_cpu_ratio"] == 1.0  # 200 / 200, not the median of the ratios
    assert rf._peer_summary([{"cpu_ms": 1.0, "cpu_ms_fixed_rules": None}]) == {}


def test_run_frame_times_the_fixed_rules_peer(rf):
    assert rf.FIXED_RULES == {"free_space_carving": False, "thin_split": False}
    cloud, up, kind, d = rf._frame_from_room("synth_wall", 0)
    out = rf.run_frame(cloud, up, kind, d, 1, None)
    assert out["cpu_ms_fixed_rules"] > 0 and out["ms_fixed_rules"] > 0
    assert out["support_ok"] is True
    off = rf.run_frame(cloud, up, kind, d, 1, None, peer=False)
    assert off["cpu_ms_fixed_rules"] is None


def test_thin_split_override_sets_the_segment_stage_defaults(rf):
    from kinect2hull import thin_split

    saved = thin_split.split_object.__defaults__
    try:
        rf._set_thin_split("hull_cut=False,trim=False,max_pieces=4")
        p = thin_split.split_object.__defaults__[0]
        assert (p.hull_cut, p.trim, p.max_pieces) == (False, False, 4)
        with pytest.raises(SystemExit):
            rf._set_thin_split("no_such_field=1")
        for bad, why in (("sample_seed=x", "expected int"),
                         ("sample_seed=-1", "sample_seed"),
                         ("small_cut_max_away=3", "max_away")):  # fmt: skip
            with pytest.raises(SystemExit, match=why):
                rf._set_thin_split(bad)
    finally:
        thin_split.split_object.__defaults__ = saved


def test_dining_seed_range_and_its_summary(rf):
    assert rf._seed_range("") == []
    assert rf._seed_range("14-16") == [14, 15, 16]
    assert rf._seed_range("7") == [7]
    for bad in ("x", "5-3", "-2", "1-b"):
        with pytest.raises(ValueError, match="--|A"):
            rf._seed_range(bad)
    frames = {
        "synth_dining_seed_1": {"seen_free_fraction": 0.04},
        "synth_dining_seed_2": {"seen_free_fraction": 0.06},
        "synth_dining_seed_3": {"error": "DataError: x"},
        "synth_dining_static_11": {"seen_free_fraction": 0.5},
    }
    s = rf._seed_summary(frames)["dining_seeds_seen_free"]
    assert s == {"mean": 0.05, "max": 0.06, "above_0.05": 1, "n": 2}
    assert rf._seed_summary({"tum": {"seen_free_fraction": 0.1}}) == {}


def test_perturbed_moves_camera_and_points_together_and_the_summary_counts(rf):
    cloud, *_ = rf._frame_from_room("synth_wall", 0)
    moved = rf.perturbed(cloud, 1e-6)
    d = moved.camera.camera2world[:3, 3] - cloud.camera.camera2world[:3, 3]
    np.testing.assert_allclose(d, [1e-6, 0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(moved.points_world - cloud.points_world, 0.0, atol=2e-6)
    assert np.array_equal(moved.depth_m, cloud.depth_m)  # the image is the same
    frames = {
        "a": {"hulls": 3, "seen_free_fraction": 0.02,
              "perturbed": {"hulls": 3, "volume_rel_change": 1e-7,
                            "seen_free_fraction": 0.02}},
        "b": {"hulls": 5, "seen_free_fraction": 0.04,
              "perturbed": {"hulls": 6, "volume_rel_change": 0.1,
                            "seen_free_fraction": 0.035}},
        "c": {"hulls": 2, "seen_free_fraction": 0.01},
    }  # fmt: skip
    s = rf._perturb_summary(frames)["perturbation"]
    assert (s["n"], s["frames_changed"]) == (2, 1)
    assert s["volume_rel_change_max"] == 0.1 and s["seen_free_abs_change_max"] == 0.005
    assert rf._perturb_summary({"c": frames["c"]}) == {}


def test_small_piece_cuts_lower_the_pcl_frames_seen_free_share(rf):
    """PCL milk/bottles (issue 12's worst frame): its small jugs' and the far clutter's
    hulls (0.4-0.7 l, 15-28 % seen-free, under `min_free_volume_m3`) are cut only by
    the small-piece rule (`ThinSplitParams.small_free_fraction`, on by default): the
    frame's seen-free share is 0.050 with it and 0.0625 without (the sampling alone
    moves it by about +-0.005: `--thin-split sample_seed=K`), and every object point
    stays inside its hulls either way."""
    from kinect2hull import thin_split

    folder = next(f for f in rf.REAL if f.name == "pcl_milk_bottles")
    args = rf._load_real(folder)
    on = rf.run_frame(*args, 1, None, peer=False)
    saved = thin_split.split_object.__defaults__
    try:
        rf._set_thin_split("small_free_fraction=1.0")
        off = rf.run_frame(*args, 1, None, peer=False)
    finally:
        thin_split.split_object.__defaults__ = saved
    assert on["seen_free_fraction"] < 0.055 < 0.06 < off["seen_free_fraction"]
    assert on["hulls"] > off["hulls"]
    assert min(on["points_inside"], off["points_inside"]) >= 0.995
