"""Tabletop layouts for synth: random scenes in reach, named occlusion cases, exact
ground truth (volumes, parts, contacts, noise-free depth) and scene.json."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
import trimesh

from kinect2hull import pipeline
from kinect2hull.camera import Camera
from kinect2hull.exchange.scene_json import read_scene, read_scene_surfaces, write_scene
from kinect2hull.layouts import (
    NAMED_LAYOUTS,
    LayoutConfig,
    make_l,
    make_leaning_pair,
    make_standing_pair,
    make_touching_boxes,
    named_layout,
    random_layout,
    random_object,
)
from kinect2hull.synth import (
    Scene,
    SynthConfig,
    render,
    scene_surfaces,
    tabletop_scene,
    true_depth,
    true_hits,
)
from kinect2hull.transforms import look_at

SMALL = SynthConfig(width=160, height=120, fx=131.25, fy=131.25)
SEEDS = range(12)


def _camera(layout, cfg: SynthConfig = SMALL) -> Camera:
    up = np.array([0.0, 0.0, 1.0])
    c2w = look_at(np.array(layout.eye_m), np.array(layout.target_m), up)
    w, h = cfg.width, cfg.height
    return Camera(w, h, cfg.fx, cfg.fy, (w - 1) / 2, (h - 1) / 2, 1000.0, 4.0, c2w)


def _inside_points(mesh: trimesh.Trimesh, n: int, rng) -> np.ndarray:
    lo, hi = mesh.bounds
    p = rng.uniform(lo, hi, size=(n, 3))
    return p[mesh.contains(p)]


@pytest.fixture(scope="module")
def layouts():
    return [random_layout(np.random.default_rng(s)) for s in SEEDS]


def test_same_seed_same_layout_and_different_seeds_differ():
    a = random_layout(np.random.default_rng(3))
    b = random_layout(np.random.default_rng(3))
    c = random_layout(np.random.default_rng(4))
    assert a.eye_m == b.eye_m and a.target_m == b.target_m
    assert [o.kind for o in a.scene.objects] == [o.kind for o in b.scene.objects]
    for oa, ob in zip(a.scene.objects, b.scene.objects, strict=True):
        assert np.array_equal(oa.mesh.vertices, ob.mesh.vertices)
    assert a.eye_m != c.eye_m


def test_random_layouts_in_reach_on_table_camera_in_range(layouts):
    cfg = LayoutConfig()
    kinds = set()
    for lay in layouts:
        objs = lay.scene.objects
        assert 1 <= len(objs) <= 5
        eye = np.array(lay.eye_m)
        flat = np.hypot(*(eye[:2] - np.array(lay.target_m[:2])))
        ring = np.linalg.norm(eye - np.array(lay.target_m))
        assert cfg.ring_min_m - 1e-9 <= ring <= cfg.ring_max_m + 1e-9
        elev = np.degrees(np.arctan2(eye[2] - lay.target_m[2], flat))
        assert 25.0 - 1e-6 <= elev <= 60.0 + 1e-6
        for o in objs:
            kinds.add(o.kind)
            v = o.mesh.vertices
            rho = np.hypot(v[:, 0], v[:, 1])
            assert rho.min() >= 0.35 and rho.max() <= 0.75, o.name
            assert np.all(v[:, 0] >= cfg.min_x_m)
            # resting on the table top: nothing below it, something on it
            assert v[:, 2].min() == pytest.approx(0.0, abs=1e-9), o.name
            d = np.linalg.norm(v - eye, axis=1)
            assert d.min() >= 0.5 and d.max() <= 3.0
            for p in o.parts:
                assert p.mesh.is_watertight and p.mesh.volume > 0
    assert len(kinds) >= 5  # the kinds really vary over 12 seeds


def test_random_objects_do_not_interpenetrate(layouts):
    rng = np.random.default_rng(0)
    for lay in layouts[:6]:
        objs = lay.scene.objects
        for i, a in enumerate(objs):
            pts = np.vstack([_inside_points(m, 1500, rng) for m in a.part_meshes()])
            assert len(pts) > 50
            for j, b in enumerate(objs):
                if j != i:
                    assert not np.any(b.mesh.contains(pts)), (a.name, b.name)


def test_parts_touch_but_do_not_interpenetrate():
    rng = np.random.default_rng(1)
    for kind in ("L", "touching-boxes", "standing-pair", "leaning-pair"):
        for _ in range(4):
            o = random_object(rng, kind)
            p0, p1 = o.parts
            (b,) = o.boundaries
            # the plane separates the parts (part 0 on <= 0)
            n, d = np.asarray(b["plane"][:3]), b["plane"][3]
            assert np.max(p0.mesh.vertices @ n + d) <= 1e-9, kind
            assert np.min(p1.mesh.vertices @ n + d) >= -1e-9, kind
            # the contact set lies on the plane and on both parts' surfaces
            poly = np.asarray(b["polygon"])
            assert np.allclose(poly @ n + d, 0.0, atol=1e-9)
            for p in (p0, p1):
                _, dist, _ = trimesh.proximity.closest_point(p.mesh, poly)
                assert dist.max() < 1e-6, (kind, p.name)
            # interiors disjoint
            pts = _inside_points(p0.mesh, 3000, rng)
            inner = pts[np.abs(pts @ n + d) > 1e-4]
            assert not np.any(p1.mesh.contains(inner)), kind


def test_exact_volumes_match_analytic_ones():
    rng = np.random.default_rng(2)
    box = random_object(rng, "box")
    assert box.volume == pytest.approx(np.prod(box.params["size_m"]), rel=1e-12)
    assert box.mesh.volume == pytest.approx(box.volume, rel=1e-9)
    cyl = random_object(rng, "cylinder")
    r, h = cyl.params["radius_m"], cyl.params["height_m"]
    assert cyl.mesh.volume == pytest.approx(cyl.volume, rel=1e-9)
    assert cyl.volume == pytest.approx(np.pi * r**2 * h, rel=2e-3)
    ell = make_l((0.20, 0.09, 0.05), (0.05, 0.09, 0.13))
    assert ell.volume == pytest.approx(0.20 * 0.09 * 0.05 + 0.05 * 0.09 * 0.13, 1e-12)
    assert ell.mesh.is_watertight
    assert ell.mesh.volume == pytest.approx(ell.volume, rel=1e-5)  # boolean union
    pair = make_touching_boxes((0.1, 0.14, 0.12), (0.08, 0.1, 0.07), 0.02)
    assert pair.volume == pytest.approx(0.1 * 0.14 * 0.12 + 0.08 * 0.1 * 0.07, 1e-12)
    assert pair.mesh.volume == pytest.approx(pair.volume, rel=1e-5)
    dims = {"radius_m": 0.03, "height_m": 0.15}
    for o in (
        make_standing_pair((0.1, 0.12, 0.08), "cylinder", dims, 0.01),
        make_leaning_pair((0.1, 0.12, 0.08), "cylinder", dims, 0.01, 20.0),
    ):
        assert o.volume == pytest.approx(sum(p.mesh.volume for p in o.parts), 1e-9)


def test_leaning_body_rests_on_table_and_box_edge():
    dims = {"radius_m": 0.03, "height_m": 0.15}
    o = make_leaning_pair((0.1, 0.12, 0.08), "cylinder", dims, 0.0, 20.0)
    cyl = o.parts[1].mesh
    assert cyl.vertices[:, 2].min() == pytest.approx(0.0, abs=1e-12)
    _, dist, _ = trimesh.proximity.closest_point(cyl, [[0.0, 0.0, 0.08]])
    assert dist[0] < 1e-9
    with pytest.raises(ValueError, match="taller"):
        make_leaning_pair((0.1, 0.12, 0.16), "cylinder", dims, 0.0, 20.0)


def test_every_object_visible_in_the_noisy_render(layouts):
    for k, lay in enumerate(layouts[:6]):
        r = render(lay.scene, lay.synth_config(SMALL), np.random.default_rng(k))
        counts = np.bincount(r.hit_id[r.hit_id >= 0], minlength=len(lay.scene.objects))
        assert np.all(counts[: len(lay.scene.objects)] > 0), counts
        # hit_part names a part only on multi-part objects
        for i, o in enumerate(lay.scene.objects):
            parts = set(np.unique(r.hit_part[r.hit_id == i]).tolist())
            assert parts == (set(range(len(o.parts))) if o.parts else {-1}), o.name


def _hidden_fraction(layout, target: str, occluders: set[str]) -> tuple[float, float]:
    """Fraction of `target`'s pixels (seen without `occluders`) hidden by them, and
    the lowest visible point of `target` with the occluders (world z)."""
    cam = _camera(layout)
    sc = layout.scene
    keep = [o for o in sc.objects if o.name not in occluders]
    alone = Scene(keep, sc.table, sc.floor, structures=sc.structures)
    ids_all = _object_ids(sc, cam)
    ids_alone = _object_ids(alone, cam)
    ti_all = [o.name for o in sc.objects].index(target)
    ti_alone = [o.name for o in keep].index(target)
    seen_alone = ids_alone == ti_alone
    hidden = seen_alone & (ids_all != ti_all)
    depth = true_depth(scene_surfaces(sc)[0], cam)
    rays = cam.ray_directions()[ids_all == ti_all] * depth[ids_all == ti_all][:, None]
    z = (rays @ cam.camera2world[:3, :3].T + cam.center_world)[:, 2]
    return float(hidden.sum() / seen_alone.sum()), float(z.min())


def _object_ids(scene: Scene, cam: Camera) -> np.ndarray:
    meshes, obj_idx, _ = scene_surfaces(scene)
    _, ids = true_hits(meshes, cam)
    return np.append(obj_idx, -1)[ids]


def test_occluder_hides_about_half_of_cylinder_and_bottle_with_their_bottoms():
    lay = named_layout("occluder")
    for name in ("cylinder", "bottle"):
        frac, zmin = _hidden_fraction(lay, name, {"box"})
        assert 0.3 <= frac <= 0.7, (name, frac)
        assert zmin > 0.05, (name, zmin)  # the bottom is hidden


def test_l_endon_upright_hides_part_of_the_low_box():
    lay = named_layout("l-endon")
    (ell,) = lay.scene.objects
    cam = _camera(lay)
    low, up = ell.parts
    _, ids = true_hits([low.mesh, up.mesh], cam)
    _, ids_low = true_hits([low.mesh], cam)
    frac = np.sum((ids_low == 0) & (ids == 1)) / np.sum(ids_low == 0)
    assert frac >= 0.2, frac


def test_box_wall_camera_sees_the_wall_above_and_beside_the_box():
    lay = named_layout("box-wall")
    ids = _object_ids(lay.scene, _camera(lay))
    n = len(lay.scene.objects)
    wall = ids == n + 2
    assert wall.sum() > 0.1 * ids.size
    rows = np.nonzero((ids == 0).any(axis=1))[0]
    assert wall[: rows.min()].any()  # wall above the box in the image
    # seen free: 5 cm behind the box's back face, 2 cm above its top; hidden: just
    # behind it near the table
    cam = _camera(lay)
    depth = true_depth(scene_surfaces(lay.scene)[0], cam)
    w2c = np.linalg.inv(cam.camera2world)
    for p, free in (((0.40, 0.0, 0.12), True), ((0.43, 0.0, 0.02), False)):
        u, v, z = cam.project((w2c[:3, :3] @ np.array(p) + w2c[:3, 3])[None])
        d = depth[int(round(v[0])), int(round(u[0]))]
        assert (d > z[0] + 0.01) == free, (p, d, z[0])


def test_named_layouts_all_build_and_box_bottle_is_the_demo_scene():
    for name in NAMED_LAYOUTS:
        lay = named_layout(name)
        for o in lay.scene.objects:
            assert o.mesh.is_watertight or o.parts, (name, o.name)
            rho = np.hypot(o.mesh.vertices[:, 0], o.mesh.vertices[:, 1])
            assert rho.min() >= 0.3 and rho.max() <= 0.8, (name, o.name)
    bb, ref = named_layout("box-bottle"), tabletop_scene()
    assert (bb.eye_m, bb.target_m) == (SynthConfig().eye_m, SynthConfig().target_m)
    for a, b in zip(bb.scene.objects, ref.objects, strict=True):
        assert np.array_equal(a.mesh.vertices, b.mesh.vertices)
    with pytest.raises(ValueError, match="unknown layout"):
        named_layout("nope")


def test_scene_json_round_trip_and_true_depth_from_file(tmp_path):
    lay = named_layout("occluder")
    lay2 = random_layout(np.random.default_rng(5))
    objs = lay.scene.objects + [named_layout("l-endon").scene.objects[0]]
    sc = Scene(objs, lay.scene.table, lay.scene.floor, structures=lay2.scene.objects[:1])
    cam = _camera(lay)
    p = write_scene(tmp_path / "scene.json", sc, cam.camera2world, "occluder")
    gt, rest = read_scene(p)
    assert rest["layout"] == "occluder" and rest["floor"]["name"] == "floor"
    for g, o in zip(gt, objs, strict=True):
        assert g.name == o.name and g.kind == o.kind
        assert np.allclose(g.vertices, o.mesh.vertices, atol=1e-9)
        assert g.volume_m3 == pytest.approx(o.volume, rel=1e-9)
        assert len(g.parts) == len(o.parts)
        for gb, ob in zip(g.part_boundaries, o.boundaries, strict=True):
            assert gb["contact"] == ob["contact"]
            assert np.allclose(gb["plane"], ob["plane"]) and gb["polygon"].shape[1] == 3
        assert "volume_m3" not in g.params and "part_boundaries" not in g.params
        # a bottle's "parts" dict of z ranges stays a parameter; parts lists do not
        assert ("parts" in g.params) == (o.kind == "bottle")
    meshes, owner, role = read_scene_surfaces(p)
    ref_meshes, obj_idx, _ = scene_surfaces(sc)
    assert len(meshes) == len(ref_meshes)
    assert role[-3:] == ["table", "floor", "structure"] and owner[-1] == -1
    d_file, d_ref = true_depth(meshes, cam), true_depth(ref_meshes, cam)
    assert np.mean(d_ref > 0) > 0.5
    assert np.abs(d_file - d_ref).max() < 1e-6


def test_old_scene_json_without_new_fields_reads(tmp_path):
    doc = {
        "schema": "kinect2hull.scene/1",
        "objects": [
            {"name": "b", "kind": "box", "pose": np.eye(4).tolist(), "size_m": [1, 1, 1],
             "mesh": {"vertices": trimesh.creation.box().vertices.tolist(),
                      "faces": trimesh.creation.box().faces.tolist()}}
        ],
    }  # fmt: skip
    (tmp_path / "scene.json").write_text(json.dumps(doc))
    (g,), _ = read_scene(tmp_path / "scene.json")
    assert g.volume_m3 is None and g.parts == () and g.params == {"size_m": [1, 1, 1]}
    meshes, owner, role = read_scene_surfaces(tmp_path / "scene.json")
    assert role == ["object"] and owner == [0]


def test_run_synth_random_is_byte_identical_for_the_same_seed(tmp_path):
    outs = []
    for k in range(2):
        out = tmp_path / f"r{k}"
        s = pipeline.run_synth(out, SMALL, 11, frames=2, layout="random")
        outs.append(out)
        assert s["layout"] == "random" and s["frames"] == 2
    for f in ("depth.png", "color.png", "camera.json", "scene.json"):
        a = (outs[0] / "frame_001" / f).read_bytes()
        assert a == (outs[1] / "frame_001" / f).read_bytes(), f
    doc = json.loads((outs[0] / "frame_000" / "scene.json").read_text())
    cam = json.loads((outs[0] / "frame_000" / "camera.json").read_text())
    assert doc["layout"] == "random" and cam is not None


def test_true_depth_equals_the_noise_free_render():
    lay = named_layout("l-endon")
    cfg = dataclasses.replace(SMALL, eye_m=lay.eye_m, target_m=lay.target_m, noise=False)
    r = render(lay.scene, cfg, np.random.default_rng(0))
    d = true_depth(scene_surfaces(lay.scene)[0], r.camera)
    z = r.depth_raw / cfg.depth_scale
    both = (z > 0) & (d > 0)
    assert both.mean() > 0.5
    assert np.array_equal(z > 0, (d >= 0.4) & (d <= 4.0))  # same hits, Kinect range
    assert np.abs(z[both] - d[both]).max() <= 0.5e-3 + 1e-6  # mm rounding only
