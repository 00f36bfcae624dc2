"""WCSeg-like segmentation on ray-cast Kinect scenes with known shapes."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from raycast_scenes import bottle_mesh, box_mesh, l_mesh, mug_meshes, render

from kinect2hull.errors import ConfigError, DataError
from kinect2hull.segment import (
    ObjectCloud,
    SegmentConfig,
    decompose_objects,
    decompose_objects_labeled,
)
from kinect2hull.wcseg import _fiedler_split, merge_weakly_convex, spectral_clusters

CFG = SegmentConfig()


@pytest.fixture(scope="module")
def scene():
    groups = [
        box_mesh((0.1, 0.08, 0.12), (0.45, -0.12), 0.4),
        bottle_mesh((0.5, 0.1)),
        l_mesh(center_xy=(0.62, -0.02), yaw_rad=np.pi + 0.3),
        mug_meshes((0.33, 0.06)),
    ]
    return render(groups, noise=True, erode_px=1, seed=3)


def _parts(dec, obj):
    return sum(h.object == obj for h in dec.hulls)


@pytest.mark.parametrize("seed", [0, 1])
def test_part_counts(scene, seed):
    """The line-of-sight parts. `thin_split` is off: it cuts a part further where its
    hull holds seen-free space, and the bottle's body, whose foot is hidden behind
    the mug, is completed into the mug's shadow and then cut in three
    (tests/test_thin_split.py covers those cuts)."""
    dec = decompose_objects_labeled(
        scene.objects,
        scene.camera,
        scene.depth_m,
        scene.support_plane,
        dataclasses.replace(CFG, thin_split=False),
        np.random.default_rng(seed),
    )
    assert _parts(dec, 0) == 1  # box: one piece
    assert 2 <= _parts(dec, 1) <= 3  # bottle: body + neck
    assert _parts(dec, 2) >= 2  # L-shape
    assert _parts(dec, 3) >= 2  # mug: body + handle


def test_ids_labels_and_provenance(scene):
    dec = decompose_objects_labeled(
        scene.objects,
        scene.camera,
        scene.depth_m,
        scene.support_plane,
        CFG,
        np.random.default_rng(0),
    )
    for obj in scene.objects:
        lab = dec.labels[obj.object]
        assert lab.shape == (len(obj.points_world),)
        ks = sorted(set(lab[lab >= 0].tolist()))
        ids = [h.id for h in dec.hulls if h.object == obj.object]
        assert ids == [f"obj{obj.object}-p{k}" for k in ks]
        for h in dec.hulls:
            if h.object != obj.object:
                continue
            sel = lab == h.meta["part"]
            assert h.n_points == sel.sum() == h.meta["n_pixels"]
            assert h.meta["method"] == "wcseg" and h.meta["completion"] == "extrude"
            assert len(h.vertices) <= CFG.max_vertices
        # parts ordered by height: the bottle's neck comes last
    bottle = [h for h in dec.hulls if h.object == 1]
    assert bottle[-1].centroid[2] > bottle[0].centroid[2]
    img = dec.label_image(scene.objects, scene.camera.width, scene.camera.height)
    # every labelled pixel points back to a hull of the object whose pixel it is
    for obj in scene.objects:
        got = img.reshape(-1)[obj.pixel_index]
        assert {dec.hulls[i].object for i in set(got.tolist()) if i >= 0} == {obj.object}


def test_deterministic_for_a_seed(scene):
    args = (scene.objects[:2], scene.camera, scene.depth_m, scene.support_plane, CFG)
    a = decompose_objects(*args, np.random.default_rng(5))
    b = decompose_objects(*args, np.random.default_rng(5))
    assert [h.id for h in a] == [h.id for h in b]
    assert all(np.array_equal(x.vertices, y.vertices) for x, y in zip(a, b, strict=True))


def test_unorganised_cloud_uses_normal_test_only(scene):
    objs = [
        ObjectCloud(o.points_world, -np.ones(len(o.points_world), np.int64), o.object)
        for o in scene.objects[:2]
    ]
    dec = decompose_objects_labeled(
        objs, scene.camera, None, scene.support_plane, CFG, np.random.default_rng(0)
    )
    assert _parts(dec, 0) == 1
    assert all(h.meta["organised"] is False for h in dec.hulls)


def test_every_observed_point_is_near_its_hull(scene):
    dec = decompose_objects_labeled(
        scene.objects,
        scene.camera,
        scene.depth_m,
        scene.support_plane,
        CFG,
        np.random.default_rng(0),
    )
    for obj in scene.objects:
        lab = dec.labels[obj.object]
        for h in (h for h in dec.hulls if h.object == obj.object):
            d = h.signed_distance_bound(obj.points_world[lab == h.meta["part"]])
            assert (
                np.quantile(d, 0.99) <= 0.002
            )  # denoised hull: noise-level outliers only


def test_small_and_tiny_objects(scene):
    o = scene.objects[0]
    few = ObjectCloud(o.points_world[:5], o.pixel_index[:5], 7)
    small = ObjectCloud(o.points_world[::100], o.pixel_index[::100], 8)
    dec = decompose_objects_labeled(
        [few, small],
        scene.camera,
        scene.depth_m,
        scene.support_plane,
        CFG,
        np.random.default_rng(0),
    )
    assert [h.id for h in dec.hulls] == ["obj8-p0"]
    assert "object 7" in dec.skipped[0]
    assert (dec.labels[7] == -1).all()


def test_merge_and_split_on_block_visibility():
    rng = np.random.default_rng(0)
    m = 60
    vis = np.zeros((m, m), bool)
    vis[:40, :40] = True
    vis[40:, 40:] = True
    vis[:40, 40:] = rng.random((40, 20)) < 0.5  # two parts that half see each other
    vis = vis | vis.T
    np.fill_diagonal(vis, True)
    side = _fiedler_split(vis.astype(float))
    # the normalised cut separates the two blocks exactly
    assert len(set(side[:40].tolist())) == 1 and len(set(side[40:].tolist())) == 1
    assert side[0] != side[-1]
    lab = spectral_clusters(vis, 0.95, 3, 10)
    lab = merge_weakly_convex(vis, lab, 0.95, 0.05)
    assert len(set(lab[:40].tolist())) == 1 and len(set(lab[40:].tolist())) == 1
    assert lab[0] != lab[-1]
    assert (
        merge_weakly_convex(np.ones((m, m), bool), np.arange(m) % 4, 0.95, 0.05) == 0
    ).all()


def test_config_and_input_errors(scene):
    with pytest.raises(ConfigError, match="tau"):
        SegmentConfig(tau=1.5)
    with pytest.raises(ConfigError, match="method"):
        SegmentConfig(method="vhacd")
    with pytest.raises(ConfigError, match="max_vertices"):
        SegmentConfig(max_vertices=4)
    with pytest.raises(DataError, match="pixel indices"):
        ObjectCloud(np.zeros((3, 3)), np.zeros(2, np.int64), 0)
    with pytest.raises(DataError, match="depth image"):
        decompose_objects(
            scene.objects,
            scene.camera,
            np.zeros((4, 4)),
            None,
            CFG,
            np.random.default_rng(0),
        )
    with pytest.raises(DataError, match="support plane"):
        decompose_objects(
            scene.objects, scene.camera, None, [0, 0, 0, 1], CFG, np.random.default_rng(0)
        )
    assert dataclasses.replace(CFG, max_parts=1).max_parts == 1


def test_max_parts_caps_the_count(scene):
    cfg = dataclasses.replace(CFG, max_parts=1)
    dec = decompose_objects_labeled(
        scene.objects[2:3],
        scene.camera,
        scene.depth_m,
        scene.support_plane,
        cfg,
        np.random.default_rng(0),
    )
    assert len(dec.hulls) == 1 and (dec.labels[2] == 0).all()


def test_closed_form_normals_match_eigh():
    from kinect2hull.wcseg import smallest_eigenvectors

    rng = np.random.default_rng(0)
    q = rng.normal(size=(2000, 12, 3)) * [0.01, 0.006, 0.0005]
    q = q @ np.linalg.qr(rng.normal(size=(2000, 3, 3)))[0]
    d = q - q.mean(axis=1, keepdims=True)
    cov = np.matmul(d.transpose(0, 2, 1), d)
    # degenerate ones go to eigh: isotropic, repeated smallest eigenvalue, zero
    cov = np.concatenate([cov, [np.eye(3), np.diag([1.0, 1.0, 2.0]), np.zeros((3, 3))]])
    got = smallest_eigenvectors(cov)
    ref = np.linalg.eigh(cov)[1][:, :, 0]
    assert np.allclose(np.linalg.norm(got, axis=1), 1.0)
    assert np.all(np.abs(np.einsum("ij,ij->i", got[:-3], ref[:-3])) > 1 - 1e-12)
    lam = np.linalg.eigh(cov)[0][:, 0]
    res = np.einsum("nij,nj->ni", cov, got) - lam[:, None] * got
    assert np.abs(res).max() < 1e-12


def test_farthest_point_table_matches_row_wise():
    from kinect2hull.wcseg import farthest_point_sample

    pts = np.random.default_rng(2).random((3000, 3))
    for sub in (pts[:400], pts):  # table (<= 2048 points) and row-wise branches
        idx = farthest_point_sample(sub, 60, np.random.default_rng(1))
        ref = [int(idx[0])]
        d2 = np.sum((sub - sub[ref[0]]) ** 2, axis=1)
        for _ in range(59):
            ref.append(int(np.argmax(d2)))
            d2 = np.minimum(d2, np.sum((sub - sub[ref[-1]]) ** 2, axis=1))
        assert idx.tolist() == ref
