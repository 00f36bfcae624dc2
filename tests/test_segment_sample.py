"""The shipped box-bottle sample scan end to end (filter output -> hulls -> metrics).

Regression guard for the targets on the sample: box one piece, bottle body + neck,
coverage of the true surface >= 99.5 % with margin 0 and volume recall >= 99.5 %,
excess volume <= 1.8 per object (the occlusion issue's per-object maximum: its
completion gives a body of revolution a thickness from its own slabs, about its
radius, so the sample bottle went from 1.51 to about 1.64), no phantom hull. (Speed
is measured in bench/segment.py, not here.)
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from kinect2hull import pipeline
from kinect2hull.config import FilterConfig, IngestConfig
from kinect2hull.evaluate import EvalConfig, TrueObject, evaluate_hulls
from kinect2hull.exchange.scene_json import read_scene
from kinect2hull.filters import filter_cloud
from kinect2hull.segment import ObjectCloud, SegmentConfig, decompose_objects_labeled

SCAN = Path(__file__).resolve().parents[1] / "data" / "sample_scans" / "box_bottle"


@pytest.mark.skipif(not (SCAN / "scene.json").is_file(), reason="sample scan not shipped")
def test_sample_scan_meets_targets():
    cloud = pipeline.load_frame(pipeline.resolve_frame(SCAN), IngestConfig())
    res = filter_cloud(cloud, FilterConfig(), np.random.default_rng(0))
    objs = [
        ObjectCloud(cloud.points_world[o], cloud.pixel_index[o], k)
        for k, o in enumerate(res.objects)
    ]
    dec = decompose_objects_labeled(
        objs,
        cloud.camera,
        cloud.depth_m,
        res.support_plane,
        SegmentConfig(),
        np.random.default_rng(0),
    )
    gt, _ = read_scene(SCAN / "scene.json")
    truth = [TrueObject(o.name, o.vertices, o.faces) for o in gt]
    r = evaluate_hulls(
        dec.hulls,
        truth,
        np.random.default_rng(0),
        EvalConfig(n_surface_samples=10000, n_volume_samples=100000),
    )
    rows = {o["name"]: o for o in r["objects"]}
    assert r["phantom_hulls"] == 0
    assert rows["box"]["parts"] == 1 and 2 <= rows["bottle"]["parts"] <= 3
    for row in rows.values():
        assert row["coverage"] >= 0.995
        assert row["excess_volume"] <= 1.8
        assert row["volume_recall"] >= 0.995
