"""Occlusion-aware completion on a rendered ground-truth scene (issue 11).

The named `occluder` layout puts a box in front of a cylinder and a bottle so that it
hides their lower halves (bottoms included) from the camera. With free-space carving
the cylinder's hull reaches the table and covers its hidden part; with the fixed rules
(carving off) the same segmentation leaves part of it uncovered.
"""

from __future__ import annotations

import numpy as np
import pytest

from kinect2hull import pipeline
from kinect2hull.config import FilterConfig, IngestConfig
from kinect2hull.evaluate import EvalConfig, evaluate_hulls
from kinect2hull.exchange.scene_json import read_ground_truth
from kinect2hull.filters import filter_cloud
from kinect2hull.segment import ObjectCloud, SegmentConfig, decompose_objects
from kinect2hull.synth import SynthConfig


def _frame(tmp_path_factory, layout: str, seed: int = 0):
    """A rendered layout through the filters: (cloud, filter result, objects, truth,
    view) -- the truth and view from its scene.json."""
    out = tmp_path_factory.mktemp(f"{layout}{seed}")
    pipeline.run_synth(out, SynthConfig(), seed, 1, layout=layout)
    cloud = pipeline.load_frame(pipeline.resolve_frame(out), IngestConfig())
    res = filter_cloud(cloud, FilterConfig(), np.random.default_rng(0))
    objs = [
        ObjectCloud(cloud.points_world[o], cloud.pixel_index[o], k)
        for k, o in enumerate(res.objects)
    ]
    truth, view, _ = read_ground_truth(out / "scene.json")
    return cloud, res, objs, truth, view


@pytest.fixture(scope="module")
def occluder(tmp_path_factory):
    return _frame(tmp_path_factory, "occluder")


@pytest.fixture(scope="module")
def box_wall(tmp_path_factory):
    return _frame(tmp_path_factory, "box-wall")


def _rows(frame, carve: bool, cfg: EvalConfig, with_view: bool = False):
    """Per-object evaluation rows, the whole report and the hulls of one frame."""
    cloud, res, objs, truth, view = frame
    hulls = decompose_objects(
        objs,
        cloud.camera,
        cloud.depth_m,
        res.support_plane,
        SegmentConfig(free_space_carving=carve),
        np.random.default_rng(0),
    )
    r = evaluate_hulls(
        hulls,
        truth,
        np.random.default_rng(0),
        cfg,
        view=view if with_view else None,
        support_plane=res.support_plane,
    )
    return {o["name"]: o for o in r["objects"]}, r, hulls


_OCCLUDER_EVAL = EvalConfig(
    n_surface_samples=5000, n_volume_samples=20000, n_recall_samples=5000
)


def test_cylinder_behind_an_occluder_reaches_the_table_and_its_back(occluder):
    rows, r, hulls = _rows(occluder, True, _OCCLUDER_EVAL)
    cyl = rows["cylinder"]
    assert cyl["coverage"] >= 0.99 and cyl["volume_recall"] >= 0.99
    mine = [h for h in hulls if h.id in cyl["hull_ids"]]
    assert min(float(h.vertices[:, 2].min()) for h in mine) <= 0.005  # to the table
    assert r["phantom_hulls"] == 0
    assert r["support_penetration_m"] <= 0.003
    # the fixed rules do not get there on the same segmentation
    old, _, _ = _rows(occluder, False, _OCCLUDER_EVAL)
    assert old["cylinder"]["coverage"] < cyl["coverage"]


def test_box_in_front_of_a_wall_stays_out_of_seen_free_space(box_wall):
    """The camera sees the wall over and beside the box: no completion may extend the
    box back into that space (the fixed rule extruded boxes by up to 13 cm there)."""
    cfg = EvalConfig(
        n_surface_samples=5000, n_volume_samples=30000, n_recall_samples=5000
    )
    rows = {
        carve: _rows(box_wall, carve, cfg, with_view=True)[0]["box"]
        for carve in (True, False)
    }
    box = rows[True]
    assert box["coverage"] >= 0.99 and box["volume_recall"] >= 0.99
    assert box["seen_free_volume"] <= 0.10
    assert box["seen_free_volume"] <= rows[False]["seen_free_volume"] + 0.01


@pytest.fixture(scope="module")
def l_behind_its_upright(tmp_path_factory):
    """Random layout 109 (the contour-demo sweep's hardest layout): an L whose upright
    box hides the low box's far end; only a strip of the low box beside the upright
    is seen, and the seam of holes the edge filters leave at the upright's top edge
    lies between that strip and the upright's shadow."""
    return _frame(tmp_path_factory, "random", 109)


def _l_coverage(frame, name: str = "L_1", **kw) -> float:
    cloud, res, objs, truth, view = frame
    hulls = decompose_objects(
        objs, cloud.camera, cloud.depth_m, res.support_plane, SegmentConfig(**kw),
        np.random.default_rng(0),
    )  # fmt: skip
    r = evaluate_hulls(
        hulls, truth, np.random.default_rng(0), _OCCLUDER_EVAL,
        support_plane=res.support_plane,
    )  # fmt: skip
    return {o["name"]: o for o in r["objects"]}[name]["coverage"]


def test_hidden_far_corner_of_an_l_is_reached_by_two_step_sweeps(
    l_behind_its_upright, monkeypatch
):
    """The far corner of the low box lies behind the upright along the view and
    across from the seen strip: the sweeps reach it across the hole seam and then
    along the view (before: 94.6 % of the L covered, the far end short by ~2 cm)."""
    from kinect2hull import freespace

    assert _l_coverage(l_behind_its_upright) >= 0.99
    monkeypatch.setattr(freespace, "HOLE_EDGE_PX", 0)
    assert _l_coverage(l_behind_its_upright, corner_sweep=False) < 0.97


def test_holes_take_their_nearest_valid_neighbour():
    from kinect2hull.freespace import hole_near_image

    raw = np.full((7, 9), 2.0, np.float32)
    raw[:, 5:] = 1.0  # a nearer surface on the right
    raw[:, 4] = 0.0  # the seam of holes the edge filters leave at the jump
    raw[0, 0] = np.nan
    out = hole_near_image(raw, 2)
    assert np.all(out[:, 4] == 1.0)  # the nearer neighbour
    assert out[0, 0] == 2.0 and np.all(out[:, 5:] == 1.0) and out[3, 1] == 2.0
    assert np.all(hole_near_image(np.zeros((3, 3), np.float32), 2) == 0.0)


@pytest.fixture(scope="module")
def bottle_under_its_shoulder(tmp_path_factory):
    """Random layout 301: a bottle seen from above, whose shoulder's back is seen (its
    extrusion paths stop at once) while the body's back below it is hidden."""
    return _frame(tmp_path_factory, "random", 301)


def test_the_body_under_a_seen_shoulder_keeps_its_back(bottle_under_its_shoulder):
    """From the hull vertices alone the hull's back ran straight from the body's foot
    to the clipped shoulder and missed the body's back by 2-7 mm (98.1 % covered); the
    body's own silhouette points, extruded too, reach the whole thickness. (With the
    sweeps past occluder edges the bottle is 99.1 % covered even without the sources:
    the check pins the sources on the part masks they were measured with.)"""
    f = bottle_under_its_shoulder
    assert _l_coverage(f, "bottle_0") >= 0.995
    old_masks = {"sweep_past_occluder_edges": False}
    assert _l_coverage(f, "bottle_0", back_from_sources=False, **old_masks) < 0.985


@pytest.fixture(scope="module")
def cylinder_behind_a_box(tmp_path_factory):
    """Random layout 397: a tall box in front hides a cylinder's whole front and part
    of its top; the camera sees only the rest of the top."""
    return _frame(tmp_path_factory, "random", 397)


def test_a_top_seen_beside_an_occluder_sweeps_into_its_shadow(cylinder_behind_a_box):
    """The part's pixel mask, closed over its sparse pixels, reached over the box's
    edge: the sweeps toward the camera stayed on 'own' pixels past their neutral steps
    and stopped, and the hull was the seen part of the top dropped to the table (71 %
    of the cylinder covered). Without those pixels the sweeps go on behind the box."""
    f = cylinder_behind_a_box
    assert _l_coverage(f, "cylinder_1") >= 0.99
    assert _l_coverage(f, "cylinder_1", sweep_past_occluder_edges=False) < 0.9


@pytest.fixture(scope="module")
def bottle_above_a_box(tmp_path_factory):
    """Random layout 394: a box in front hides a bottle's body; the camera sees its
    shoulder and neck above the box."""
    return _frame(tmp_path_factory, "random", 394)


def test_a_top_seen_above_an_occluder_does_not_outline_the_body(bottle_above_a_box):
    """The seen shoulder's top outlines the seen shoulder, and the flat-top rule added
    only the minimum thickness behind it: the body's back, wider than the shoulder,
    was 65 % covered. Below the lowest seen points lies the box's shadow, so the rule
    does not apply and the depth prior extrudes the part."""
    f = bottle_above_a_box
    assert _l_coverage(f, "bottle_1") >= 0.85
    assert _l_coverage(f, "bottle_1", flat_top_base_probe_m=0.0) < 0.7
