"""Multi-plane detection (support choice, walls, ceilings), depth-adaptive clustering,
planar obstacles in hulls.json (schema /2, /1 still read), exports and consumers."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from kinect2hull.errors import DataError
from kinect2hull.filters import cluster_tolerance_m, organised_clusters
from kinect2hull.hulls import PlanarObstacle, hull_from_points
from kinect2hull.noise import axial_sigma_m, quantise_disparity
from kinect2hull.plane_search import cone_directions
from kinect2hull.planes import PlaneParams, detect_planes

VIEW = np.zeros(3)
UP_IMAGE = np.array([0.0, -1.0, 0.0])  # camera optical frame: +y down


def _patch(origin, u, v, n_u, n_v, rng, noise=0.002):
    """Points of a rectangle origin + s u + t v (s, t in [0, 1]) with noise."""
    s, t = rng.random((2, n_u * n_v))
    nrm = np.cross(u, v)
    nrm /= np.linalg.norm(nrm)
    p = origin + s[:, None] * u + t[:, None] * v
    return p + rng.normal(0, noise, (len(p), 1)) * nrm


def _params(up=UP_IMAGE, source="upright", cone=40.0, **kw) -> PlaneParams:
    base = dict(
        up=np.asarray(up, float) / np.linalg.norm(up),
        up_source=source,
        cone_deg=cone,
        threshold_m=0.012,
        clearance_m=0.012,
        min_points=50,
        min_area_m2=0.3,
        max_planes=8,
        iterations=256,
        min_object_points=20,
    )
    base.update(kw)
    return PlaneParams(**base)


def _detect(parts, params, seed=0, forward=None):
    pts = np.vstack([p for p, _ in parts])
    area = np.concatenate([np.full(len(p), a / len(p)) for p, a in parts])

    def comps(idx):
        p = pts[idx]
        pairs = cKDTree(p).query_pairs(0.15, output_type="ndarray")
        g = coo_matrix(
            (np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(len(p), len(p))
        )
        return connected_components(g, directed=False)[1]

    depth = pts[:, 2]
    scene = detect_planes(
        pts, VIEW, depth, area, params, np.random.default_rng(seed), comps, True, forward
    )
    return pts, scene


def _room(rng, floor_n=1500, wall_n=9000, ceiling_n=0, box_n=4000):
    """Camera-frame room: floor 1.4 m below the camera (y = +1.4), a wall on the left
    (x = -1), a box on the floor, optionally a ceiling 1.0 m above (y = -1.0)."""
    parts = [
        (_patch([-1, 1.4, 1.0], [2.5, 0, 0], [0, 0, 3.0], 1, floor_n, rng), 7.5),
        (_patch([-1, -1.0, 1.0], [0, 2.4, 0], [0, 0, 3.0], 1, wall_n, rng), 7.2),
        (_patch([0.2, 0.9, 2.0], [0.5, 0, 0], [0, 0.5, 0], 1, box_n, rng), 0.25),
    ]
    if ceiling_n:
        parts.append(
            (_patch([-1, -1.0, 1.0], [2.5, 0, 0], [0, 0, 3.0], 1, ceiling_n, rng), 7.5)
        )
    return parts


def test_cone_directions_stay_within_the_cone_and_cover_it():
    up = np.array([0.3, -1.0, 0.2])
    up /= np.linalg.norm(up)
    d = cone_directions(up, 40.0, 3.0)
    ang = np.degrees(np.arccos(np.clip(d @ up, -1, 1)))
    assert ang.max() <= 40.0 + 1e-9
    # every direction of the cone has a grid direction within the spacing
    rng = np.random.default_rng(0)
    probe = up + rng.normal(0, 0.3, (500, 3))
    probe /= np.linalg.norm(probe, axis=1, keepdims=True)
    probe = probe[np.degrees(np.arccos(probe @ up)) < 40.0]
    nearest = np.degrees(np.arccos(np.clip(probe @ d.T, -1, 1))).min(axis=1)
    assert nearest.max() < 3.0


def test_ten_percent_floor_is_the_support_not_the_dominant_wall():
    rng = np.random.default_rng(1)
    parts = _room(rng)
    n_floor, n_all = len(parts[0][0]), sum(len(p) for p, _ in parts)
    assert n_floor / n_all < 0.11  # the floor holds ~10 % of the points
    for params in (_params(), _params(up=[0.2, -1.0, 0.3], source="hint", cone=30.0)):
        pts, scene = _detect(parts, params)
        assert scene.support is not None and scene.support_role == "floor"
        sup = scene.planes[scene.support]
        assert sup.equation[:3] @ UP_IMAGE > np.cos(np.deg2rad(2.0))
        assert abs(sup.equation[3] - 1.4) < 0.01
        kinds = sorted(p.kind for p in scene.planes)
        assert "wall" in kinds  # the wall is a planar obstacle, never the support
        wall = next(p for p in scene.planes if p.kind == "wall")
        assert abs(wall.equation[0]) > 0.99
        # the wall's and floor's points are claimed, the box is not (but for its
        # contact band at the floor)
        box = np.arange(n_all - len(parts[2][0]), n_all)
        box = box[pts[box, 1] < 1.4 - 0.02]
        assert not scene.claimed[box].any()
        assert scene.claimed[: n_floor + len(parts[1][0])].mean() > 0.97


def test_a_vertical_plane_is_never_the_support():
    rng = np.random.default_rng(2)
    parts = _room(rng)[1:]  # wall and box, no floor
    _, scene = _detect(parts, _params())
    assert scene.support is None
    assert any("no horizontal plane" in w for w in scene.warnings)
    assert all(p.kind != "support" for p in scene.planes)


def test_a_ceiling_faces_the_other_way_and_is_not_the_support():
    rng = np.random.default_rng(3)
    # the ceiling holds three times the floor's points
    parts = _room(rng, floor_n=1500, ceiling_n=4500)
    for params in (_params(), _params(up=UP_IMAGE, source="hint", cone=30.0)):
        _, scene = _detect(parts, params)
        assert scene.support_role == "floor"
        sup = scene.planes[scene.support]
        assert abs(sup.equation[3] - 1.4) < 0.01  # the floor, 1.4 m below
        ceiling = [p for p in scene.planes if abs(p.equation[3] - 1.0) < 0.02]
        assert ceiling and ceiling[0].kind == "structure"
        assert ceiling[0].equation[:3] @ UP_IMAGE < -0.99  # faces down


def _table_scene(rng, top_n=6000):
    """Camera 1.6 m above the floor looking down at a table top 0.75 m high (0.85 m
    below the camera) with a box on it; a chair seat below the table's height."""
    return [
        (_patch([-2, 1.6, 0.5], [4, 0, 0], [0, 0, 3.5], 1, 6000, rng), 14.0),
        (_patch([-0.6, 0.85, 1.0], [1.2, 0, 0], [0, 0, 0.8], 1, top_n, rng), 0.96),
        (_patch([-0.1, 0.65, 1.3], [0.2, 0, 0], [0, 0.2, 0], 1, 800, rng), 0.04),
        (_patch([0.8, 1.15, 1.3], [0.4, 0, 0], [0, 0, 0.4], 1, 600, rng), 0.16),
    ]


def test_table_looked_at_is_the_support_and_the_floor_a_structure():
    rng = np.random.default_rng(4)
    parts = _table_scene(rng, top_n=3000)  # fewer table points than floor points
    pts, scene = _detect(parts, _params(), forward=np.array([0.0, 0.55, 0.83]))
    assert scene.support_role == "table"
    sup = scene.planes[scene.support]
    assert abs(sup.equation[3] - 0.85) < 0.01
    assert [p.kind for p in scene.planes].count("floor") == 1
    assert any("two candidates" in w for w in scene.warnings) or len(parts[1][0]) < (
        0.5 * len(parts[0][0])
    )
    # nothing below the table top that lies above the floor is claimed: the seat stays
    n0, n1, n2 = (len(p) for p, _ in parts[:3])
    seat = np.arange(n0 + n1 + n2, len(pts))
    assert not scene.claimed[seat].any()
    box = np.arange(n0 + n1, n0 + n1 + n2)
    box = box[pts[box, 1] < 0.85 - 0.02]  # above its contact band on the table
    assert not scene.claimed[box].any()
    # without looking at it, the floor (more points) is the support
    _, scene2 = _detect(parts, _params(), forward=np.array([0.0, 0.0, 1.0]))
    assert scene2.support_role == "floor"


# --------------------------------------------------------------------------- clustering
def _grid_points(depth: np.ndarray, fx: float = 525.0):
    h, w = depth.shape
    v, u = np.mgrid[0:h, 0:w]
    # every second pixel of a 640x480 image, as the filter's grid
    x = (2 * u - w) * depth / fx
    y = (2 * v - h) * depth / fx
    return np.stack([x, y, depth], axis=-1).reshape(-1, 3)


def test_depth_adaptive_tolerance_keeps_a_far_wall_whole_and_near_objects_apart():
    rng = np.random.default_rng(5)
    fx = 525.0
    # a wall at 3 m filling 80 x 60 grid nodes, with Kinect noise and quantisation
    z = 3.0 + rng.normal(0, 1, (60, 80)) * axial_sigma_m(3.0)
    z = quantise_disparity(z, fx)
    pts = _grid_points(z, fx)
    idx = np.arange(len(pts))
    tol = cluster_tolerance_m(z.reshape(-1), 0.02, fx, 2.0)
    assert tol.min() > 0.05  # far more than the 2 cm floor at 3 m
    lab = organised_clusters(pts, z.shape, idx, 0.02, 1, tol)
    assert len(np.unique(lab)) == 1
    lab_fixed = organised_clusters(pts, z.shape, idx, 0.02, 1)
    assert len(np.unique(lab_fixed)) > 20  # a fixed 2 cm shatters it
    # two boxes at 0.8 m whose faces are 3 cm apart in depth, side by side
    z = np.full((40, 60), 0.8)
    z[:, 30:] = 0.83
    z = quantise_disparity(z + rng.normal(0, 1, z.shape) * axial_sigma_m(0.8), fx)
    pts = _grid_points(z, fx)
    tol = cluster_tolerance_m(z.reshape(-1), 0.02, fx, 2.0)
    assert tol.max() == pytest.approx(0.02)  # the floor of today's 2 cm
    lab = organised_clusters(pts, z.shape, np.arange(len(pts)), 0.02, 1, tol)
    assert len(np.unique(lab)) == 2


# --------------------------------------------------------------------------- files
def _plane(kind="wall", pid="plane0"):
    poly = np.array([[1, -1, 0], [1, 1, 0], [1, 1, 2], [1, -1, 2]], float)
    # normal -x (toward a camera at the origin), plane x = 1: -x + 1 = 0
    return PlanarObstacle(pid, np.array([-1.0, 0, 0]), 1.0, poly, 1234, kind, {})


def _hull():
    rng = np.random.default_rng(0)
    return hull_from_points(rng.random((30, 3)) * 0.1, "obj0-p0", 0)


def test_hulls_json_planes_roundtrip_and_schema_1_still_loads(tmp_path):
    from kinect2hull import load_hulls
    from kinect2hull.exchange.hulls_json import read_hull_set, write_hulls

    p = write_hulls(tmp_path / "hulls.json", [_hull()], [_plane()])
    doc = json.loads(p.read_text())
    assert doc["schema"] == "kinect2hull.hulls/2"
    assert doc["planes"][0]["kind"] == "wall"
    hs = read_hull_set(p)
    assert len(hs) == 1 and len(hs.planes) == 1
    pl = hs.planes[0]
    np.testing.assert_allclose(pl.normal, [-1, 0, 0])
    assert pl.signed_distance(np.array([[0.0, 0, 1]]))[0] == pytest.approx(1.0)
    assert len(load_hulls(p).planes) == 1
    # a schema /1 file (no planes) is still read
    doc1 = {k: v for k, v in doc.items() if k != "planes"}
    doc1["schema"] = "kinect2hull.hulls/1"
    p1 = tmp_path / "old.json"
    p1.write_text(json.dumps(doc1))
    hs1 = read_hull_set(p1)
    assert len(hs1) == 1 and hs1.planes == ()
    # malformed planes name the file and the plane
    bad = dict(doc, planes=[dict(doc["planes"][0], kind="door")])
    (tmp_path / "bad.json").write_text(json.dumps(bad))
    with pytest.raises(DataError, match="bad.json: plane plane0: kind"):
        read_hull_set(tmp_path / "bad.json")
    off = dict(doc, planes=[dict(doc["planes"][0], offset=1.5)])
    (tmp_path / "off.json").write_text(json.dumps(off))
    with pytest.raises(DataError, match="off its plane"):
        read_hull_set(tmp_path / "off.json")


def test_plane_exports_as_a_thin_box_behind_its_surface(tmp_path):
    from kinect2hull.exchange.mesh_formats import plane_box, write_hull_file

    pl = _plane()
    c, rot, half = plane_box(pl)
    # the box's front face is the plane, the box lies behind it (inside side)
    front = c + rot[:, 2] * half[2]
    assert pl.signed_distance(front[None])[0] == pytest.approx(0.0, abs=1e-9)
    assert pl.signed_distance(c[None])[0] < 0
    # the polygon lies within the box's face
    local = (pl.polygon - c) @ rot
    assert np.all(np.abs(local[:, :2]) <= half[:2] + 1e-9)
    np.testing.assert_allclose(sorted(half[:2] * 2), [2.0, 2.0], atol=1e-9)
    mj = write_hull_file(tmp_path / "h.xml", [_hull()], "mjcf", planes=[pl])[0]
    assert 'type="box"' in mj.read_text() and 'name="plane0"' in mj.read_text()
    ur = write_hull_file(tmp_path / "h.urdf", [_hull()], "urdf", planes=[pl])[-1]
    assert "<box size=" in ur.read_text()
    mujoco = pytest.importorskip("mujoco")
    m = mujoco.MjModel.from_xml_path(str(mj))
    assert m.ngeom == 2


def test_bounded_plane_rows_in_check_and_the_controllers():
    from kinect2hull.collision.plane_pairs import plane_pairs
    from kinect2hull.control import half_spaces

    pl = _plane()
    # spheres: in front over the polygon (near), in front beside it (far off the
    # polygon), behind the wall over the polygon (colliding)
    centres = np.array([[0.9, 0.0, 1.0], [0.9, 3.0, 1.0], [1.05, 0.0, 1.0]])
    pairs = plane_pairs([pl], None, None, centres, np.full(3, 0.05), 0.2)
    got = {p.primitive: p.distance_m for p in pairs}
    assert set(got) == {0, 2}
    assert got[0] == pytest.approx(0.05) and got[2] == pytest.approx(-0.1)
    hs = half_spaces([pl])[0]
    assert hs.name == "plane0"
    np.testing.assert_array_equal(hs.in_bounds(centres, 0.2), [True, False, True])
    # within the activation distance of the polygon's edge it still counts
    assert hs.in_bounds(np.array([[0.9, 1.15, 1.0]]), 0.2)[0]


def test_controller_plane_rows_only_over_the_polygon():
    from kinect2hull.control import Environment, HalfSpace
    from kinect2hull.control.limitations import (
        KIND_PLANE,
        LimitationConfig,
        gather,
        kinematics,
    )
    from kinect2hull.robots import get_robot

    model = get_robot("jaco")
    cfg = LimitationConfig()
    q = model.configuration("home")
    kin = kinematics(model, q, cfg)
    ends = kin.frames[model.geometry_links][:, :3, 3]
    h = float(ends[:, 2].max()) + 0.05  # a ceiling just above the arm
    normal, offset = np.array([0.0, 0.0, -1.0]), h

    def rows(polygon):
        env = Environment(None, (HalfSpace(normal, offset, (0, 1), "lid", polygon),))
        lim = gather(model, q, env, cfg, kin, with_limits=False)
        return int(np.count_nonzero(lim.kind == KIND_PLANE))

    over = np.array([[-2, -2, h], [2, -2, h], [2, 2, h], [-2, 2, h]], float)
    away = over + [5.0, 0.0, 0.0]  # the same lid, 3 m beside the arm
    assert rows(None) > 0 and rows(over) == rows(None)
    assert rows(away) == 0


def test_check_cli_reports_a_sphere_behind_a_wall(tmp_path):
    from click.testing import CliRunner

    from kinect2hull.cli import main
    from kinect2hull.exchange.hulls_json import write_hulls

    p = write_hulls(tmp_path / "hulls.json", [_hull()], [_plane()])
    run = CliRunner().invoke
    ok = run(main, ["--json", "check", str(p), "--sphere", "0.9,0,1,0.05"])
    assert ok.exit_code == 0, ok.output
    doc = json.loads(ok.stdout)
    wall = [q for q in doc["pairs"] if q["hull"] == "plane0"]
    assert doc["n_planes"] == 1 and len(wall) == 1
    assert wall[0]["distance_m"] == pytest.approx(0.05)
    bad = run(main, ["check", str(p), "--sphere", "1.05,0,1,0.05"])
    assert bad.exit_code == 4
    beside = run(main, ["check", str(p), "--sphere", "1.05,5,1,0.05"])
    assert beside.exit_code == 0  # behind the plane but beyond its polygon
