"""bench/segment.py's seen-free floor: what covering an object's outline costs at best
(ideal hulls grown by the silhouette growth), and its --seeds grammar."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest
import trimesh

from kinect2hull.evaluate import TrueObject, View

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def seg():
    path = ROOT / "bench/segment.py"
    spec = importlib.util.spec_from_file_location("bench_segment", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _scene():
    """A 10 cm cube on a table, seen from 1 m away and 45 deg above."""
    box = trimesh.creation.box(extents=(0.1, 0.1, 0.1))
    box.apply_translation((0.0, 0.0, 0.05))
    table = trimesh.creation.box(extents=(1.0, 1.0, 0.02))
    table.apply_translation((0.0, 0.0, -0.01))
    truth = [TrueObject("cube", np.asarray(box.vertices), np.asarray(box.faces),
                        kind="box", volume_m3=1e-3)]  # fmt: skip
    eye = np.array([0.0, -0.707, 0.757])
    view = View(eye, [(box.vertices, box.faces), (table.vertices, table.faces)])
    return truth, view


def test_the_exact_hull_of_a_convex_object_has_no_seen_free_volume(seg):
    truth, view = _scene()
    assert seg.seen_free_floor(truth, view, 0.0, 525.0)["cube"] == 0.0


def test_growth_costs_seen_free_volume_beside_the_silhouette(seg):
    """Grown by g, the cube's hull gains a skin of about g over its five faces (0.05 m^2,
    5e-5 m^3 per mm); the parts beside the silhouette and over the top are seen free,
    the skin in front of the two seen faces lies within the noise band. So the share
    grows with g and stays below the whole skin's."""
    truth, view = _scene()
    px = 1.1 / 525.0  # one pixel at the cube's distance, metres
    f1 = seg.seen_free_floor(truth, view, 1.0, 525.0)["cube"]
    f3 = seg.seen_free_floor(truth, view, 3.0, 525.0)["cube"]
    skin = lambda n: 0.05 * n * px / 1e-3  # noqa: E731  (the share of the whole skin)
    assert 0.0 < f1 < skin(1.0)
    assert f1 < f3 < skin(3.0)
    assert f3 > 0.2 * skin(3.0)  # a real share of it: the three unseen sides and top


def test_seed_lists(seg):
    assert seg.parse_seeds("301-304") == [301, 302, 303, 304]
    assert seg.parse_seeds("5,9,12-13,9") == [5, 9, 12, 13]
    for bad in ("3-1", "x", "1-", "-2"):
        with pytest.raises(ValueError):
            seg.parse_seeds(bad)
