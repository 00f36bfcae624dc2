"""Pose-less synthetic rooms (kinect2hull.rooms rendered by synth's ray caster): the
support is the floor or the table top, walls are planes (one per wall, not fragments),
nothing below a table top that lies above the floor is thrown away."""

from __future__ import annotations

import numpy as np
import pytest

from kinect2hull.config import FilterConfig
from kinect2hull.filters import filter_cloud
from kinect2hull.ingest import cloud_from_depth
from kinect2hull.rooms import render_room


def _run(name: str, seed: int = 0, **cfg):
    r = render_room(name, seed=seed)
    cloud = cloud_from_depth(r.depth_raw, r.pose_less_camera, None)
    res = filter_cloud(cloud, FilterConfig(**cfg), np.random.default_rng(0))
    return r, cloud, res


def _angle_deg(a, b) -> float:
    return float(np.degrees(np.arccos(np.clip(np.dot(a, b), -1, 1))))


@pytest.fixture(scope="module")
def corridor():
    return _run("synth_corridor")


def test_corridor_floor_is_the_support_and_walls_are_planes(corridor):
    r, cloud, res = corridor
    assert np.allclose(cloud.camera.camera2world, np.eye(4))  # no pose
    assert res.support_kind == "floor"
    sup = res.planes[[p.kind for p in res.planes].index("support")]
    assert _angle_deg(sup.normal, r.up_camera) < 3.0
    assert sup.offset == pytest.approx(r.camera2world[2, 3], abs=0.03)  # 1.4 m
    walls = [p for p in res.planes if p.kind == "wall"]
    assert len(walls) == 2  # left and right, one plane each
    for w in walls:
        assert abs(w.normal @ r.up_camera) < 0.05
        assert w.signed_distance(np.zeros((1, 3)))[0] == pytest.approx(0.81, abs=0.03)
    # the box and the bin are the objects, the walls are not
    hit = r.hit_id.reshape(-1)
    names = r.names
    found = set()
    for o in res.objects:
        ids = hit[cloud.pixel_index[o]]
        found.add(names[int(np.bincount(ids + 1).argmax()) - 1])
    assert {"box", "bin"} <= found
    assert not found & {"wall_left", "wall_right", "floor"}


def test_three_metre_wall_is_one_plane_not_fragments():
    r, cloud, res = _run("synth_wall")
    walls = [p for p in res.planes if p.kind == "wall"]
    assert len(walls) == 1
    w = walls[0]
    # the 3 m wide wall: its polygon spans ~3 m across (horizontal, in the wall)
    across = np.cross(w.normal, r.up_camera)
    span = np.ptp(w.polygon @ (across / np.linalg.norm(across)))
    assert 2.8 < span < 3.4  # (+ floor within the band at its foot, at the edges)
    hit = r.hit_id.reshape(-1)
    wall_id = r.names.index("wall")
    in_objects = np.concatenate(res.objects)
    on_wall = hit[cloud.pixel_index[in_objects]] == wall_id
    assert on_wall.mean() < 0.02  # no wall fragments among the objects
    assert len(res.objects) <= 3


def test_table_from_above_is_the_support_and_below_it_is_kept():
    r, cloud, res = _run("synth_dining")
    assert res.support_kind == "table"
    kinds = [p.kind for p in res.planes]
    assert kinds.count("floor") == 1
    sup = res.planes[kinds.index("support")]
    assert _angle_deg(sup.normal, r.up_camera) < 3.0
    height_below_camera = r.camera2world[2, 3] - 0.75
    assert sup.offset == pytest.approx(height_below_camera, abs=0.03)
    # chairs and table legs lie below the table top and above the floor: kept
    hit = r.hit_id.reshape(-1)
    kept = np.zeros(len(hit), dtype=bool)
    kept[cloud.pixel_index[np.concatenate(res.objects)]] = True
    valid = r.depth_raw.reshape(-1) > 0
    for name in ("chair0", "chair1", "chair2"):
        pix = valid & (hit == r.names.index(name))
        assert pix.sum() > 500
        # voxel downsampling keeps ~1 in 2 pixels; losing a chair would give ~0
        assert kept[pix].mean() > 0.3, name
    legs = valid & (hit == r.names.index("table"))
    assert kept[legs].sum() > 300  # the legs (the top itself is the support)


def test_support_up_hint_finds_the_floor_not_the_ceiling():
    r = render_room("synth_corridor_ceiling", seed=0)
    cloud = cloud_from_depth(r.depth_raw, r.pose_less_camera, None)
    for hint in (r.up_camera, r.up_camera + np.array([0.25, 0.0, 0.2])):
        cfg = FilterConfig(support_up=tuple(float(v) for v in hint))
        res = filter_cloud(cloud, cfg, np.random.default_rng(0))
        assert res.support_kind == "floor"
        sup = res.planes[[p.kind for p in res.planes].index("support")]
        assert _angle_deg(sup.normal, r.up_camera) < 3.0
        assert sup.offset == pytest.approx(0.7, abs=0.03)  # camera 0.7 m above floor
        ceiling = [p for p in res.planes if p.normal @ r.up_camera < -0.95]
        assert ceiling and all(p.kind == "structure" for p in ceiling)
        assert res.plane_choice["up_source"] == "hint"


def test_filter_then_segment_keeps_every_plane(tmp_path, corridor):
    """`filter` -> objects.npz -> `segment` carries all planar obstacles (floor and
    walls), not only the support, into hulls.json."""
    from kinect2hull.config import FilterConfig
    from kinect2hull.exchange.artifacts import read_object_planes, write_cloud
    from kinect2hull.exchange.hulls_json import read_hull_set
    from kinect2hull.pipeline import run_filter, run_segment
    from kinect2hull.segment import SegmentConfig

    r, cloud, res = corridor
    write_cloud(tmp_path / "cloud.npz", cloud)
    run_filter(tmp_path / "cloud.npz", tmp_path / "f", FilterConfig(), 0)
    stored = read_object_planes(tmp_path / "f" / "objects.npz")
    assert [p.kind for p in stored] == [p.kind for p in res.planes]
    assert len(stored) >= 3  # the floor (support) and two walls
    run_segment(tmp_path / "f" / "objects.npz", tmp_path / "s", SegmentConfig(), 0)
    hs = read_hull_set(tmp_path / "s" / "hulls.json")
    assert sorted(p.kind for p in hs.planes) == sorted(p.kind for p in res.planes)
    for a, b in zip(
        sorted(hs.planes, key=lambda p: p.id),
        sorted(res.planes, key=lambda p: p.id),
        strict=True,
    ):
        assert np.allclose(a.normal, b.normal, atol=1e-6)
        assert a.offset == pytest.approx(b.offset, abs=1e-6)


def test_small_cluster_touching_an_object_joins_it():
    from kinect2hull.clustering import attach_small_clusters

    rng = np.random.default_rng(0)
    big = rng.uniform([0, 0, 1], [0.3, 0.3, 1.01], (400, 3))
    other = rng.uniform([1, 0, 1], [1.3, 0.3, 1.01], (300, 3))  # far from big
    sliver = rng.uniform([0.305, 0, 1], [0.32, 0.3, 1.01], (20, 3))  # touches big
    lone = rng.uniform([0.6, 0.6, 1], [0.62, 0.62, 1.01], (20, 3))  # touches nothing
    pts = np.vstack([big, other, sliver, lone])
    cl = [np.arange(400), np.arange(400, 700), np.arange(700, 720), np.arange(720, 740)]
    out = attach_small_clusters(pts, cl, small=50, tolerance_m=0.02)
    assert [len(c) for c in out] == [420, 300, 20]
    assert set(out[0]) == set(range(400)) | set(range(700, 720))
    # large clusters never merge, however close
    assert len(attach_small_clusters(pts, cl, small=10, tolerance_m=1.0)) == 4


def test_static_dining_sequence_gives_the_same_counts():
    """Three frames of the same pose-less dining room (independent noise): the same
    planes and objects each time (a chair-back sliver used to come and go)."""
    counts = set()
    for seed in (11, 12, 13):
        _, _, res = _run("synth_dining", seed)
        counts.add((len(res.planes), len(res.objects)))
    assert len(counts) == 1


def _grid_object(centre, n_side: int, step: float) -> np.ndarray:
    """An n_side x n_side patch of points facing the camera at the origin."""
    u = (np.arange(n_side) - n_side / 2) * step
    g = np.stack(np.meshgrid(u, u), -1).reshape(-1, 2)
    return np.column_stack([g[:, 0], g[:, 1], np.zeros(len(g))]) + centre


def test_small_far_object_touching_another_joins_it_after_the_voxel_grid():
    """The written objects get the grid pass's rule again, in points: beyond 2 m a
    cluster of a few hundred pixels thins below 3 x cluster_min_points points and
    must still join the object it touches (within the depth-adaptive tolerance,
    ~6 cm at 2.5 m); at 0.8 m the same gap (4 cm, tolerance 2 cm) keeps two objects."""
    from types import SimpleNamespace

    from kinect2hull.clustering import cluster_tolerance_m
    from kinect2hull.filter_organised import _attach_small_objects

    cam = SimpleNamespace(center_world=np.zeros(3), camera2world=np.eye(4), fx=525.0)
    cfg = FilterConfig()
    for z, joins in ((2.5, True), (0.8, False)):
        tol = float(cluster_tolerance_m(np.array([z]), cfg.cluster_tolerance_m,
                                        525.0, 2.0 * cfg.window_px)[0])  # fmt: skip
        assert (tol > 0.04) == joins
        big = _grid_object([0.0, 0.0, z], 50, 0.005)  # 2500 points, 25 cm wide
        lone = _grid_object([0.0, 1.0, z], 10, 0.005)  # 1 m away: isolated
        small = _grid_object([0.125 + 0.04 + 0.0225, 0.0, z], 10, 0.005)  # 4 cm gap
        pts = np.vstack([big, lone, small])
        objs = [np.arange(2500), np.arange(2500, 2600), np.arange(2600, 2700)]
        out = _attach_small_objects(objs, SimpleNamespace(points_world=pts, camera=cam),
                                    cfg, 2)  # fmt: skip
        if joins:  # the small one joins the big one, in its place; the lone one stays
            assert [len(o) for o in out] == [2600, 100]
            joined = np.r_[np.arange(2500), np.arange(2600, 2700)]
            assert np.array_equal(out[0], joined)
            assert np.array_equal(out[1], objs[1])
        else:  # nothing joins: the very same objects, order and ids
            assert out is objs


def test_no_small_far_object_of_the_tum_desk_touches_another():
    """TUM fr2 desk (real, shipped): every object under 300 points beyond 2 m is
    farther from every other object than the cluster tolerance at its range (there
    were 9 such objects within it, a few centimetres from their neighbours)."""
    from pathlib import Path

    from scipy.spatial import cKDTree

    from kinect2hull.clustering import cluster_tolerance_m
    from kinect2hull.config import IngestConfig
    from kinect2hull.pipeline import load_frame, resolve_frame

    folder = Path(__file__).resolve().parents[1] / "data/sample_scans/tum_fr2_desk"
    cloud = load_frame(resolve_frame(folder), IngestConfig())
    cfg = FilterConfig()
    res = filter_cloud(cloud, cfg, np.random.default_rng(0))
    pts = [cloud.points_world[o] for o in res.objects]
    trees = [cKDTree(p) for p in pts]
    eye = cloud.camera.center_world
    far_small = 0
    for i, p in enumerate(pts):
        r = float(np.median(np.linalg.norm(p - eye, axis=1)))
        if len(p) >= 3 * cfg.cluster_min_points or r <= 2.0:
            continue
        far_small += 1
        tol = cluster_tolerance_m(
            np.array([r]), cfg.cluster_tolerance_m, cloud.camera.fx, 2.0 * cfg.window_px
        )[0]
        gap = min(float(t.query(p, k=1)[0].min()) for j, t in enumerate(trees) if j != i)
        assert gap > 0.8 * tol, (i, len(p), r, gap, tol)
    assert far_small >= 1  # the frame does have small far objects (isolated ones)
