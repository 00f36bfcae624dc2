"""Enclosing-capsule fit and collision-point placement."""

from __future__ import annotations

import numpy as np
import pytest

from kinect2hull.robots.capsules import (
    distance_to_segments,
    fit_capsule,
    points_along_capsules,
)
from kinect2hull.robots.dh import Capsule


def cylinder_points(radius, z0, z1, n=2000, seed=0):
    rng = np.random.default_rng(seed)
    phi = rng.uniform(0, 2 * np.pi, n)
    z = rng.uniform(z0, z1, n)
    rim = np.c_[radius * np.cos(phi), radius * np.sin(phi), z]
    caps = np.c_[
        radius * np.cos(phi[:200]),
        radius * np.sin(phi[:200]),
        np.r_[[z0] * 100, [z1] * 100],
    ]
    return np.vstack((rim, caps))


def test_fit_recovers_a_tilted_cylinder_and_encloses_every_point():
    pts = cylinder_points(0.05, 0.0, 0.4)
    rot = np.array(
        [[1, 0, 0], [0, np.cos(0.7), -np.sin(0.7)], [0, np.sin(0.7), np.cos(0.7)]]
    )
    pts = pts @ rot.T + [0.1, -0.2, 0.3]
    p0, p1, r = fit_capsule(pts, refine=True)
    assert r == pytest.approx(0.05, abs=2e-4)
    assert np.linalg.norm(p1 - p0) == pytest.approx(0.4, abs=2e-3)
    d = distance_to_segments(pts, p0[None], p1[None])[:, 0]
    assert d.max() <= r + 1e-12
    p0, p1, r = fit_capsule(pts)  # candidates only: still encloses, a little fatter
    assert distance_to_segments(pts, p0[None], p1[None])[:, 0].max() <= r + 1e-12
    assert 0.05 <= r < 0.055


def test_fit_of_a_ball_collapses_to_a_point():
    rng = np.random.default_rng(1)
    v = rng.normal(size=(500, 3))
    v = 0.03 * v / np.linalg.norm(v, axis=1, keepdims=True) + [0.0, 0.1, 0.0]
    p0, p1, r = fit_capsule(v)
    assert r == pytest.approx(0.03, abs=1e-3)
    assert np.linalg.norm(p1 - p0) < 3e-3


def test_points_along_capsules_spacing_and_distance():
    caps = (
        Capsule("base", 0, (0, 0, 0), (0, 0, 0.1), 0.05),
        Capsule("arm", 2, (0, 0, 0), (0.41, 0, 0), 0.04),
        Capsule("ball", 3, (0, 0, 0), (0, 0, 0), 0.03),
    )
    pts = points_along_capsules(caps)
    arm = [p for p in pts if p.link == 2]
    assert len(arm) == int(np.ceil(0.41 / 0.08)) + 1
    xs = np.array([p.p_m[0] for p in arm])
    assert xs[0] == 0.0 and xs[-1] == pytest.approx(0.41)
    assert np.diff(xs).max() <= 0.08 + 1e-12
    assert all(p.min_distance_m == pytest.approx(0.08) for p in arm)
    assert not [p for p in pts if p.link == 0]  # fixed base: no points
    assert [p.p_m for p in pts if p.link == 3] == [(0.0, 0.0, 0.0)]


def test_distance_to_degenerate_segment():
    d = distance_to_segments(
        np.array([[0.0, 0.0, 1.0]]), np.zeros((1, 3)), np.zeros((1, 3))
    )
    assert d[0, 0] == pytest.approx(1.0)
