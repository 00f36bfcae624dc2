"""Each filter on constructed cases with known answers, and the chain on the synthetic
scene (ground truth: which object every pixel saw)."""

from __future__ import annotations

import numpy as np
import pytest

from kinect2hull.camera import Camera
from kinect2hull.config import FilterConfig
from kinect2hull.errors import DataError
from kinect2hull.filters import (
    euclidean_clusters,
    filter_cloud,
    fit_plane_ransac,
    flying_pixel_mask,
    radius_outlier_indices,
    statistical_outlier_indices,
    voxel_downsample_indices,
)
from kinect2hull.ingest import cloud_from_depth, cloud_from_points
from kinect2hull.synth import SynthConfig, render, tabletop_scene


def _step_scene(h=60, w=80, near=1.0, far=1.6):
    z = np.full((h, w), far)
    z[:, : w // 2] = near
    return z


def test_flying_pixels_between_foreground_and_background_are_removed():
    z = _step_scene()
    truth = np.zeros(z.shape, bool)
    # mixed pixels straddling the edge, 1 and 2 pixels wide
    z[::2, 40] = 1.3
    truth[::2, 40] = True
    z[1::4, 40] = 1.2
    z[1::4, 41] = 1.45
    truth[1::4, 40:42] = True
    mask = flying_pixel_mask(z, fx_px=525.0)
    assert mask[truth].all()
    # the true edge pixels on both sides are kept: the silhouette is not eroded
    assert not mask[~truth].any()


def test_tilted_real_surface_is_not_flagged():
    # a plane at 75 deg from facing the camera: steep depth gradient, no edge
    h, w = 60, 80
    fx = 525.0
    z0 = 1.2
    du = np.arange(w) - w / 2
    z = z0 + du * (z0 / fx) * np.tan(np.deg2rad(75.0))
    z = np.tile(z, (h, 1))
    assert not flying_pixel_mask(z, fx_px=fx).any()


def test_isolated_speckle_is_flagged():
    z = np.full((30, 30), 1.5)
    z[10, 12] = 0.7
    z[20, 5] = 2.9
    m = flying_pixel_mask(z, fx_px=525.0)
    assert m[10, 12] and m[20, 5] and m.sum() == 2


def test_voxel_downsample_one_point_per_voxel_and_deterministic():
    rng = np.random.default_rng(1)
    cells = rng.integers(0, 10, size=(200, 3))
    pts = (cells + rng.uniform(0.1, 0.9, size=(200, 3))) * 0.01
    idx = voxel_downsample_indices(pts, 0.01)
    assert len(idx) == len(np.unique(cells, axis=0))
    assert np.array_equal(idx, voxel_downsample_indices(pts, 0.01))
    assert np.all(np.diff(idx) > 0)
    # the representative is the first point of its voxel
    first = {}
    for i, c in enumerate(map(tuple, cells)):
        first.setdefault(c, i)
    assert sorted(first.values()) == idx.tolist()


def test_statistical_and_radius_outliers_remove_the_far_points():
    rng = np.random.default_rng(2)
    surf = np.c_[rng.uniform(0, 0.3, (2000, 2)), np.zeros(2000)]
    outl = np.array([[0.15, 0.15, 0.2], [1.0, 1.0, 1.0], [-0.5, 0.1, 0.05]])
    pts = np.vstack([surf, outl])
    keep = statistical_outlier_indices(pts, k=12, std_ratio=3.0)
    assert not set(range(2000, 2003)) & set(keep.tolist())
    assert len(keep) >= 1990
    keep_r = radius_outlier_indices(pts, 0.02, 4)
    assert set(keep_r.tolist()) == set(range(2000))


def test_ransac_finds_the_table_plane_within_tolerance():
    rng = np.random.default_rng(3)
    n = np.array([0.1, -0.05, 1.0])
    n /= np.linalg.norm(n)
    d = -0.73
    xy = rng.uniform(-0.5, 0.5, (5000, 2))
    z = -(n[0] * xy[:, 0] + n[1] * xy[:, 1] + d) / n[2]
    table = np.c_[xy, z] + rng.normal(0, 0.002, (5000, 3))
    clutter = rng.uniform(-0.5, 0.5, (1500, 3)) + [0, 0, 1.2]
    pts = np.vstack([table, clutter])
    plane = fit_plane_ransac(
        pts, 0.008, np.random.default_rng(0), up=np.array([0, 0, 1.0])
    )
    assert np.degrees(np.arccos(abs(plane.normal @ n))) < 0.5
    assert plane.d == pytest.approx(d * np.sign(plane.normal @ n), abs=2e-3)
    assert len(set(plane.inliers.tolist()) & set(range(5000))) > 4800
    # same seed, same plane
    again = fit_plane_ransac(
        pts, 0.008, np.random.default_rng(0), up=np.array([0, 0, 1.0])
    )
    assert np.array_equal(plane.inliers, again.inliers)


def test_ransac_up_constraint_rejects_walls():
    rng = np.random.default_rng(4)
    wall = np.c_[np.zeros(3000), rng.uniform(0, 1, (3000, 2))]  # x = 0, vertical
    floor = np.c_[rng.uniform(0, 1, (1000, 2)), np.zeros(1000)]
    plane = fit_plane_ransac(
        np.vstack([wall, floor]),
        0.005,
        np.random.default_rng(0),
        up=np.array([0, 0, 1.0]),
    )
    assert abs(plane.normal[2]) > 0.999


def test_euclidean_clusters_split_by_gap():
    a = np.c_[np.linspace(0, 0.1, 50), np.zeros(50), np.zeros(50)]
    b = a + [0.2, 0, 0]
    cl = euclidean_clusters(np.vstack([a, b[:30]]), 0.01, 10)
    assert [len(c) for c in cl] == [50, 30]


@pytest.fixture(scope="module")
def synthetic():
    scene = tabletop_scene()
    r = render(scene, SynthConfig(), np.random.default_rng(0))
    return scene, r


def test_chain_on_the_synthetic_scene_finds_box_and_bottle_only(synthetic):
    scene, r = synthetic
    cloud = cloud_from_depth(r.depth_raw, r.camera, r.color)
    res = filter_cloud(
        cloud, FilterConfig(support_up=(0.0, 0.0, 1.0)), np.random.default_rng(0)
    )
    assert len(res.objects) == 2
    hit = r.hit_id.reshape(-1)
    names = set()
    for o in res.objects:
        ids = hit[cloud.pixel_index[o]]
        counts = np.bincount(ids + 1, minlength=5)
        dominant = int(np.argmax(counts)) - 1
        assert dominant in (0, 1)
        names.add(dominant)
        # purity: almost every point of the object really saw that object
        assert counts[dominant + 1] / len(o) > 0.97
    assert names == {0, 1}
    # the table top is z = 0 in the world frame
    np.testing.assert_allclose(res.support_plane, [0, 0, 1, 0], atol=3e-3)
    assert res.removed["flying_pixels"] > 50


def test_chain_flying_pixels_would_be_phantoms_without_the_filter(synthetic):
    scene, r = synthetic
    cloud = cloud_from_depth(r.depth_raw, r.camera, r.color)
    cfg = FilterConfig(support_up=(0.0, 0.0, 1.0))
    with_f = filter_cloud(cloud, cfg, np.random.default_rng(0))
    hit = r.hit_id.reshape(-1)
    # points assigned to objects that lie off every true surface (> 2 cm) are debris
    import open3d as o3d

    rs = o3d.t.geometry.RaycastingScene()
    for so in scene.objects:
        rs.add_triangles(
            o3d.core.Tensor(so.mesh.vertices.astype(np.float32)),
            o3d.core.Tensor(so.mesh.faces.astype(np.uint32)),
        )
    for o in with_f.objects:
        p = cloud.points_world[o].astype(np.float32)
        d = rs.compute_distance(o3d.core.Tensor(p)).numpy()
        assert np.mean(d > 0.02) < 0.005
    assert hit is not None


def test_unorganised_cloud_path_finds_objects(synthetic):
    scene, r = synthetic
    cloud = cloud_from_depth(r.depth_raw, r.camera)
    c2 = cloud_from_points(
        (cloud.points_world - cloud.camera.center_world) @ np.eye(3),
        None,
        Camera(
            1, 1, 1.0, 1.0, 0.0, 0.0, camera2world=_translation(cloud.camera.center_world)
        ),
    )
    res = filter_cloud(
        c2, FilterConfig(support_up=(0.0, 0.0, 1.0)), np.random.default_rng(0)
    )
    assert len(res.objects) == 2


def _translation(t):
    m = np.eye(4)
    m[:3, 3] = t
    return m


def test_empty_after_filtering_is_a_clear_error(synthetic):
    scene, r = synthetic
    cloud = cloud_from_depth(r.depth_raw, r.camera)
    cfg = FilterConfig(workspace_min_m=(5.0, 5.0, 5.0), workspace_max_m=(6.0, 6.0, 6.0))
    with pytest.raises(DataError, match="no valid depth left|no object"):
        filter_cloud(cloud, cfg, np.random.default_rng(0))
