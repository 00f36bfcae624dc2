"""Exports read back by real consumers: trimesh (OBJ, STL, GLB), MuJoCo (MJCF)."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pytest
import trimesh
from click.testing import CliRunner
from scipy.spatial import ConvexHull

from kinect2hull.api import load_hulls
from kinect2hull.cli import main
from kinect2hull.errors import ConfigError, DataError
from kinect2hull.exchange.hulls_json import read_hulls, write_hulls
from kinect2hull.exchange.mesh_formats import export_hulls, obj_text, write_hull_file
from kinect2hull.hullops import bounded_hull


@pytest.fixture
def hulls():
    rng = np.random.default_rng(0)
    cube = (
        np.array([[x, y, z] for x in (0, 0.1) for y in (0, 0.2) for z in (0, 0.05)]) + 0.3
    )
    ball = rng.normal(size=(400, 3))
    ball = 0.04 * ball / np.linalg.norm(ball, axis=1, keepdims=True) + [0.5, -0.1, 0.1]
    return [
        bounded_hull(cube, "obj0-p0", 0),
        bounded_hull(ball, "obj1-p0", 1, max_vertices=64),
        bounded_hull(ball + [0, 0, 0.1], "obj1-p1", 1, margin_m=0.005),
    ]


def _vertex_sets_match(a: np.ndarray, b: np.ndarray, tol: float = 1e-6) -> bool:
    d = np.linalg.norm(a[:, None, :] - b[None, :, :], axis=2)
    return len(a) == len(b) and bool(
        d.min(axis=1).max() < tol and d.min(axis=0).max() < tol
    )


def test_obj_reloads_as_one_part_per_hull(tmp_path, hulls):
    p = write_hull_file(tmp_path / "h.obj", hulls, "obj")[0]
    assert obj_text(hulls).count("\no ") == len(hulls)
    # trimesh's OBJ reader, objects kept apart as PyBullet does
    scene = trimesh.load(
        p, force="scene", split_objects=True, group_material=False, process=False
    )
    parts = list(scene.geometry.values())
    assert len(parts) == len(hulls)
    vols = sorted(abs(g.volume) for g in parts)
    assert np.allclose(vols, sorted(h.volume_m3 for h in hulls), rtol=1e-6)
    for g in parts:
        assert g.is_watertight and g.volume > 0  # outward, closed


def test_mjcf_loads_in_mujoco_and_geoms_reproduce_hulls(tmp_path, hulls):
    mujoco = pytest.importorskip("mujoco")
    p = write_hull_file(tmp_path / "h.xml", hulls, "mjcf")[0]
    model = mujoco.MjModel.from_xml_path(str(p))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    assert model.nmesh == len(hulls) and model.ngeom == len(hulls)
    for g in range(model.ngeom):
        mid = model.geom_dataid[g]
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g)
        h = next(h for h in hulls if h.id == name)
        a, n = model.mesh_vertadr[mid], model.mesh_vertnum[mid]
        local = model.mesh_vert[a : a + n].astype(np.float64)
        world = local @ data.geom_xmat[g].reshape(3, 3).T + data.geom_xpos[g]
        # MuJoCo stores float32 vertices about the mesh's inertial frame: 1e-5 m
        hv = world[ConvexHull(world).vertices]
        assert _vertex_sets_match(hv, h.vertices, tol=2e-5)
        assert ConvexHull(world).volume == pytest.approx(h.volume_m3, rel=1e-4)


def test_urdf_one_collision_per_hull(tmp_path, hulls):
    written = write_hull_file(tmp_path / "obst.urdf", hulls, "urdf")
    root = ET.parse(written[-1]).getroot()
    cols = root.findall("./link/collision")
    assert len(cols) == len(hulls)
    for c, h in zip(cols, hulls, strict=True):
        fn = c.find("./geometry/mesh").get("filename")
        m = trimesh.load(tmp_path / fn, process=False)
        assert m.volume == pytest.approx(h.volume_m3, rel=1e-6)


def test_glb_and_json_round_trip(tmp_path, hulls):
    g = write_hull_file(tmp_path / "h.glb", hulls, "glb")[0]
    scene = trimesh.load(g, force="scene")
    assert len(scene.geometry) == len(hulls)
    j = write_hull_file(tmp_path / "h.json", hulls, "json", method="wcseg")[0]
    back, doc = read_hulls(j)
    assert doc["method"] == "wcseg" and [h.id for h in back] == [h.id for h in hulls]
    assert all(
        np.allclose(a.planes, b.planes, atol=1e-9)
        for a, b in zip(back, hulls, strict=True)
    )


def test_load_hulls_api_file_and_folder(tmp_path, hulls):
    write_hulls(tmp_path / "hulls.json", hulls)
    assert [h.id for h in load_hulls(tmp_path)] == [h.id for h in hulls]
    assert len(load_hulls(tmp_path / "hulls.json")) == 3
    with pytest.raises(DataError, match="no hulls.json"):
        load_hulls(tmp_path / "sub") if (tmp_path / "sub").mkdir() is None else None


def test_export_errors(tmp_path, hulls):
    with pytest.raises(ConfigError, match="expected one of"):
        write_hull_file(tmp_path / "x", hulls, "stl")
    with pytest.raises(DataError, match="no hulls"):
        write_hull_file(tmp_path / "x.obj", [], "obj")
    write_hulls(tmp_path / "hulls.json", hulls)
    assert export_hulls(tmp_path / "hulls.json", "mjcf", tmp_path).name == "hulls.xml"


def test_cli_export(tmp_path, hulls):
    write_hulls(tmp_path / "hulls.json", hulls)
    r = CliRunner().invoke(
        main,
        [
            "export",
            str(tmp_path / "hulls.json"),
            "--format",
            "obj",
            "-o",
            str(tmp_path / "out.obj"),
        ],
    )
    assert r.exit_code == 0, r.output
    assert (tmp_path / "out.obj").read_text().count("\no ") == 3
    r = CliRunner().invoke(
        main, ["export", str(tmp_path / "missing.json"), "--format", "obj"]
    )
    assert r.exit_code == 1 and "not found" in r.output
