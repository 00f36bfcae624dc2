"""bench/layout_misses.py says where a hull set misses a true object."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh

from kinect2hull.evaluate import TrueObject
from kinect2hull.hulls import hull_from_points

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def lm():
    sys.path.insert(0, str(ROOT / "bench"))
    path = ROOT / "bench/layout_misses.py"
    spec = importlib.util.spec_from_file_location("layout_misses", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_half_a_cube_covered_leaves_its_back_uncovered(lm):
    """A 10 cm cube on the table (z 0..0.1), the camera far along +y: a hull of the
    cube's front half (y >= 0) leaves the back half of the surface uncovered, none of
    it at the front, and up to 5 cm outside the hull."""
    box = trimesh.creation.box(extents=(0.1, 0.1, 0.1))
    box.apply_translation((0.0, 0.0, 0.05))
    t = TrueObject("cube", np.asarray(box.vertices), np.asarray(box.faces), kind="box")
    front = np.array([[x, y, z] for x in (-0.05, 0.05) for y in (0.0, 0.05)
                      for z in (0.0, 0.1)])  # fmt: skip
    hull = hull_from_points(front, "h", 0)
    out = lm.where(t, [hull], np.array([0.0, 5.0, 1.0]), np.array([0.0, 0.0, 1.0]), 0.0)
    assert out["uncovered"] == pytest.approx(0.5, abs=0.02)
    front_share, side, back = out["front_side_back"]
    assert front_share == 0.0 and back > 0.3 and side > 0.3
    assert 45.0 <= out["outside_max_mm"] <= 50.5
    assert sum(out["height_low_mid_top"]) == pytest.approx(1.0, abs=0.02)


def test_config_fields_are_checked(lm):
    from kinect2hull.config import FilterConfig
    from kinect2hull.segment import SegmentConfig

    parse = lm.config_from_pairs
    assert parse(SegmentConfig, ["corner_sweep=False"], "--set").corner_sweep is False
    assert parse(FilterConfig, ["radius_m=0.02"], "--filter-set").radius_m == 0.02
    with pytest.raises(SystemExit):
        parse(FilterConfig, ["radius_m=-1"], "--filter-set")  # the config's own range
    for bad in (["nope=1"], ["corner_sweep=0"], ["silhouette_px=x"]):
        with pytest.raises(SystemExit):
            parse(SegmentConfig, bad, "--set")
