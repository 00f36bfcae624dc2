"""evaluate's cut error of multi-part objects on boxes with known answers.

Two unit cubes' worth of box (10 cm each) touch face to face at x = 0.1. A hull that
reaches over the other part while that part's own hull covers it too (what completion
does in space the camera cannot see) is not a wrong cut; a hull that takes a strip of
the other part's surface, which the other part's hull leaves out, is one, by the
strip's width.
"""

from __future__ import annotations

import itertools

import numpy as np
import trimesh

from kinect2hull.evaluate import EvalConfig, TrueObject, evaluate_hulls
from kinect2hull.hulls import hull_from_points

CFG = EvalConfig(n_surface_samples=6000, n_volume_samples=6000, n_hull_samples=1500,
                 n_recall_samples=2000)  # fmt: skip


def _box(lo, hi):
    m = trimesh.creation.box(bounds=np.array([lo, hi], dtype=np.float64))
    return np.asarray(m.vertices), np.asarray(m.faces)


def _hull(lo, hi, name):
    corners = np.array(list(itertools.product(*zip(lo, hi, strict=True))), np.float64)
    return hull_from_points(corners, name, 0)


A_LO, A_HI = (0.0, 0.0, 0.0), (0.1, 0.1, 0.1)
B_LO, B_HI = (0.1, 0.0, 0.0), (0.2, 0.1, 0.1)


def _pair():
    a, b = _box(A_LO, A_HI), _box(B_LO, B_HI)
    v = np.vstack([a[0], b[0]])
    f = np.vstack([a[1], b[1] + len(a[0])])
    return TrueObject("pair", v, f, kind="touching-boxes", parts=(a, b))


def _row(hulls):
    r = evaluate_hulls(hulls, [_pair()], np.random.default_rng(0), CFG)
    return r["objects"][0]


def test_exact_parts_have_no_cut_error():
    row = _row([_hull(A_LO, A_HI, "a"), _hull(B_LO, B_HI, "b")])
    assert row["cut_error_m"] == 0.0 and row["cut_error_deepest_m"] == 0.0


def test_overlap_over_a_covered_part_is_not_a_wrong_cut():
    """A's hull reaches 3 cm into B (1 cm proud of B's faces), B's hull is exact: B's
    surface there is inside B's own hull. The deepest-hull rule calls it A's."""
    a = _hull((-0.01, -0.01, -0.01), (0.13, 0.11, 0.11), "a")
    row = _row([a, _hull(B_LO, B_HI, "b")])
    assert row["cut_error_m"] == 0.0
    assert 0.02 < row["cut_error_deepest_m"] <= 0.032


def test_strip_taken_from_the_other_part_is_its_width():
    """The cut 3 cm inside B: B's first 3 cm are covered only by A's hull."""
    row = _row([_hull(A_LO, (0.13, 0.1, 0.1), "a"), _hull((0.13, 0, 0), B_HI, "b")])
    assert row["coverage"] > 0.999
    assert 0.025 < row["cut_error_m"] <= 0.032  # boundary: the nearest A sample


def test_one_hull_for_two_parts_is_no_cut():
    row = _row([_hull(A_LO, B_HI, "ab")])
    assert row["cut_error_m"] is None and row["cut_error_deepest_m"] is None


def test_a_hull_swollen_into_the_other_part_is_still_its_parts():
    """B's hull reaches over all of A (most of its volume lies in A, as a completion
    extruded into A's hidden volume would); A's own hull is exact: no wrong cut."""
    big_a, b_lo = (0.15, 0.1, 0.1), (0.15, 0.0, 0.0)
    a, b = _box(A_LO, big_a), _box(b_lo, B_HI)
    obj = TrueObject("pair", np.vstack([a[0], b[0]]),
                     np.vstack([a[1], b[1] + len(a[0])]), parts=(a, b))  # fmt: skip
    hulls = [_hull(A_LO, big_a, "a"), _hull((-0.005, -0.005, -0.005), (0.205, 0.105,
             0.105), "b")]  # fmt: skip
    r = evaluate_hulls(hulls, [obj], np.random.default_rng(0), CFG)["objects"][0]
    assert r["cut_error_m"] == 0.0
