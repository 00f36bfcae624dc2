"""The CoACD path: voxel mesh is closed, the subprocess guard, one end-to-end run."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import trimesh
from raycast_scenes import box_mesh, l_mesh, render

from kinect2hull.decompose import (
    _crash_worker,
    check_closed,
    object_mesh,
    run_coacd_guarded,
    voxel_surface,
)
from kinect2hull.errors import DataError
from kinect2hull.segment import SegmentConfig, decompose_objects_labeled


def test_voxel_surface_is_closed_with_exact_volume():
    rng = np.random.default_rng(0)
    occ = rng.random((6, 5, 4)) < 0.5
    occ[2:4, 2:4, 1:3] = True
    v, f = voxel_surface(occ)
    assert check_closed(f)
    m = trimesh.Trimesh(v, f, process=False)
    assert m.volume == pytest.approx(occ.sum(), rel=1e-12)  # outward, one per voxel
    assert not check_closed(f[:-1])


def test_object_mesh_is_watertight_and_covers_points():
    fr = render(
        [l_mesh(center_xy=(0.62, -0.02), yaw_rad=np.pi + 0.3)], noise=True, seed=1
    )
    obj = fr.objects[0]
    v, f, meta = object_mesh(
        obj.points_world, fr.camera, fr.support_plane, SegmentConfig()
    )
    m = trimesh.Trimesh(v, f, process=False)
    assert meta["mesh_watertight"] and check_closed(f) and m.volume > 0
    assert meta["completion_dropped_to_plane"]


def test_guard_turns_a_crash_into_a_data_error():
    mesh = (np.eye(3), np.array([[0, 1, 2]]))
    with pytest.raises(DataError, match="crashed.*SIGSEGV.*object 0"):
        run_coacd_guarded([mesh], {}, timeout_s=60, worker=_crash_worker)


def test_coacd_end_to_end_on_a_box():
    fr = render([box_mesh((0.1, 0.08, 0.12), (0.45, -0.12), 0.4)], noise=True, seed=2)
    cfg = dataclasses.replace(SegmentConfig(method="coacd"), coacd_threshold=0.1)
    dec = decompose_objects_labeled(
        fr.objects, fr.camera, fr.depth_m, fr.support_plane, cfg, np.random.default_rng(0)
    )
    assert 1 <= len(dec.hulls) <= 6
    assert all(
        h.meta["method"] == "coacd" and h.meta["mesh_watertight"] for h in dec.hulls
    )
    assert [h.id for h in dec.hulls] == [f"obj0-p{k}" for k in range(len(dec.hulls))]
    lab = dec.labels[0]
    assert lab.min() >= 0 and set(lab.tolist()) == set(range(len(dec.hulls)))
    assert all(len(h.vertices) <= cfg.max_vertices for h in dec.hulls)
