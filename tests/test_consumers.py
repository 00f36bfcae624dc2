"""Every export loaded by the program that consumes it, as a user would load it, and its
distances compared with `kinect2hull check`:

- URDF in PyBullet (default `loadURDF`, no `useFixedBase`) and yourdfpy;
- OBJ in trimesh's default `trimesh.load` and PyBullet's compound mesh shape;
- MJCF in MuJoCo (`mj_geomDistance`);
- the MoveIt `.scene` file read the way MoveIt's `loadGeometryFromStream` reads it.

Distances agree with `check` within 1e-6 m, PyBullet's within 1e-4 m after adding its
collision margin (BULLET_MARGIN_M).
"""

from __future__ import annotations

import json
import logging

import numpy as np
import pytest
import trimesh
from click.testing import CliRunner

from kinect2hull.cli import main
from kinect2hull.exchange.hulls_json import write_hulls
from kinect2hull.exchange.mesh_formats import safe_names, write_hull_file
from kinect2hull.hullops import bounded_hull

#: Bullet pads every convex hull shape by its collision margin (0.001 m for meshes
#: loaded by PyBullet), so its distances are this much short of the true ones.
BULLET_MARGIN_M = 1e-3
EXACT_M = 1e-6
BULLET_TOL_M = 1e-4
PROBE_R = 0.01


@pytest.fixture(scope="module")
def hulls():
    """Three hulls, two objects; ids that collide once sanitised (space, slash, case)."""
    rng = np.random.default_rng(3)
    box = np.array([[x, y, z] for x in (0, 0.1) for y in (0, 0.2) for z in (0, 0.05)])
    ball = rng.normal(size=(300, 3))
    ball = 0.04 * ball / np.linalg.norm(ball, axis=1, keepdims=True)
    return [
        bounded_hull(box + [0.3, -0.1, 0.0], "obj0-p0", 0),
        bounded_hull(ball + [0.55, 0.05, 0.05], "obj 1/p0", 1, max_vertices=48),
        bounded_hull(ball * 0.8 + [0.55, 0.05, 0.13], "OBJ 1/P0", 1, max_vertices=40),
    ]


@pytest.fixture(scope="module")
def probes(hulls, tmp_path_factory):
    """Sphere centres around the hulls (all clear of them) and `check`'s distances."""
    rng = np.random.default_rng(7)
    lo = np.min([h.vertices.min(0) for h in hulls], 0) - 0.06
    hi = np.max([h.vertices.max(0) for h in hulls], 0) + 0.06
    pts = rng.uniform(lo, hi, size=(200, 3))
    pts = pts[np.all([h.signed_distance_bound(pts) > PROBE_R + 0.005 for h in hulls], 0)]
    pts = pts[:24]
    path = tmp_path_factory.mktemp("check") / "hulls.json"
    write_hulls(path, hulls)
    args = ["--json", "check", str(path), "--activation-m", "10"]
    for p in pts:
        args += ["--sphere", ",".join(f"{c:.12f}" for c in p) + f",{PROBE_R}"]
    r = CliRunner().invoke(main, args)
    assert r.exit_code == 0, r.output
    pairs = json.loads(r.output)["pairs"]
    ids = [h.id for h in hulls]
    ref = np.full((len(pts), len(hulls)), np.nan)
    for pr in pairs:
        ref[int(pr["primitive"][7:-1]), ids.index(pr["hull"])] = pr["distance_m"]
    assert np.isfinite(ref).all() and (ref > 0).all()
    pts = np.round(pts, 12)
    return pts, ref


def _mesh_distances(meshes: list[trimesh.Trimesh], pts: np.ndarray) -> np.ndarray:
    """(n, k) distance from sphere probes (radius PROBE_R) to closed meshes."""
    out = np.zeros((len(pts), len(meshes)))
    for j, m in enumerate(meshes):
        _, d, _ = trimesh.proximity.closest_point(m, pts)
        out[:, j] = d - PROBE_R
    return out


def test_export_names_are_unique_after_sanitising(hulls, tmp_path):
    names = safe_names([h.id for h in hulls])
    assert names == ["obj0-p0", "obj_1_p0", "OBJ_1_P0_2"]
    assert safe_names(["..", "a/b", "a_b"]) == ["_", "a_b", "a_b_2"]
    written = write_hull_file(tmp_path / "h.urdf", hulls, "urdf")
    assert len({p.name.lower() for p in written}) == len(hulls) + 1


def _pybullet_load(capfd, path):
    pybullet = pytest.importorskip("pybullet")
    cid = pybullet.connect(pybullet.DIRECT)
    capfd.readouterr()
    body = pybullet.loadURDF(str(path), physicsClientId=cid)
    out = capfd.readouterr()
    return pybullet, cid, body, out.out + out.err


@pytest.mark.parametrize("group", ["hull", "object"])
def test_urdf_in_pybullet_static_no_warning_distances(
    hulls, probes, tmp_path, capfd, group
):
    path = write_hull_file(tmp_path / "h.urdf", hulls, "urdf", group=group)[-1]
    pb, cid, body, log = _pybullet_load(capfd, path)
    try:
        assert "warn" not in log.lower() and "inertia" not in log.lower(), log
        n_links = len(hulls) if group == "hull" else len({h.object for h in hulls})
        assert pb.getNumJoints(body, physicsClientId=cid) == n_links
        names = [
            pb.getJointInfo(body, j, physicsClientId=cid)[12].decode()
            for j in range(n_links)
        ]
        want = (
            safe_names([h.id for h in hulls])
            if group == "hull"
            else ["object0", "object1"]
        )
        assert names == want
        for j in range(-1, n_links):
            assert pb.getDynamicsInfo(body, j, physicsClientId=cid)[0] == 0.0
        # nothing falls: loaded as a user would (no useFixedBase), one simulated second
        before = [
            pb.getLinkState(body, j, physicsClientId=cid)[4] for j in range(n_links)
        ]
        pb.setGravity(0, 0, -9.81, physicsClientId=cid)
        for _ in range(240):
            pb.stepSimulation(physicsClientId=cid)
        after = [pb.getLinkState(body, j, physicsClientId=cid)[4] for j in range(n_links)]
        assert np.allclose(before, after, atol=1e-12)
        pts, ref = probes
        link_of = (
            list(range(len(hulls)))
            if group == "hull"
            else [0 if h.object == 0 else 1 for h in hulls]
        )
        shape = pb.createCollisionShape(
            pb.GEOM_SPHERE, radius=PROBE_R, physicsClientId=cid
        )
        got = np.zeros((len(pts), n_links))
        for i, p in enumerate(pts):
            probe = pb.createMultiBody(
                baseMass=0,
                baseCollisionShapeIndex=shape,
                basePosition=p.tolist(),
                physicsClientId=cid,
            )
            for j in range(n_links):
                cps = pb.getClosestPoints(
                    probe, body, 10.0, linkIndexA=-1, linkIndexB=j, physicsClientId=cid
                )
                got[i, j] = min(c[8] for c in cps)
            pb.removeBody(probe, physicsClientId=cid)
        want_d = np.stack(
            [ref[:, [k for k in range(len(hulls)) if link_of[k] == j]].min(1)
             for j in range(n_links)], axis=1,
        )  # fmt: skip
        assert np.abs(got + BULLET_MARGIN_M - want_d).max() < BULLET_TOL_M
    finally:
        pb.disconnect(physicsClientId=cid)


def test_obj_in_pybullet_is_one_convex_part_per_hull(hulls, probes, tmp_path, capfd):
    pb = pytest.importorskip("pybullet")
    path = write_hull_file(tmp_path / "h.obj", hulls, "obj")[0]
    cid = pb.connect(pb.DIRECT)
    try:
        capfd.readouterr()
        shape = pb.createCollisionShape(
            pb.GEOM_MESH, fileName=str(path), physicsClientId=cid
        )
        body = pb.createMultiBody(0, shape, physicsClientId=cid)
        log = capfd.readouterr()
        assert "warn" not in (log.out + log.err).lower()
        assert len(pb.getCollisionShapeData(body, -1, physicsClientId=cid)) == len(hulls)
        sphere = pb.createCollisionShape(
            pb.GEOM_SPHERE, radius=PROBE_R, physicsClientId=cid
        )
        pts, ref = probes
        for i, p in enumerate(pts[:8]):
            probe = pb.createMultiBody(
                0, sphere, basePosition=p.tolist(), physicsClientId=cid
            )
            cps = pb.getClosestPoints(probe, body, 10.0, physicsClientId=cid)
            d = min(c[8] for c in cps)
            assert abs(d + BULLET_MARGIN_M - ref[i].min()) < BULLET_TOL_M
            pb.removeBody(probe, physicsClientId=cid)
    finally:
        pb.disconnect(physicsClientId=cid)


def test_urdf_in_yourdfpy_one_link_per_hull(hulls, probes, tmp_path, caplog):
    yourdfpy = pytest.importorskip("yourdfpy")
    path = write_hull_file(tmp_path / "h.urdf", hulls, "urdf")[-1]
    with caplog.at_level(logging.WARNING):
        urdf = yourdfpy.URDF.load(
            str(path), build_collision_scene_graph=True, load_collision_meshes=True
        )
    assert not [r for r in caplog.records if r.levelno >= logging.WARNING]
    names = safe_names([h.id for h in hulls])
    assert urdf.base_link == "world_root"
    assert sorted(urdf.link_map) == sorted(["world_root", *names])
    for name, h in zip(names, hulls, strict=True):
        link = urdf.link_map[name]
        assert len(link.collisions) == 1 and link.inertial.mass == 0.0
        assert link.collisions[0].name == h.id
    scene = urdf.collision_scene
    meshes = {}
    for node in scene.graph.nodes_geometry:
        tf, geom = scene.graph[node]
        meshes[geom] = scene.geometry[geom].copy().apply_transform(tf)
    assert sorted(meshes) == sorted(h.id for h in hulls)  # named by <collision name>
    pts, ref = probes
    got = _mesh_distances([meshes[h.id] for h in hulls], pts)
    assert np.abs(got - ref).max() < EXACT_M  # binary STL: float32 vertices


def test_obj_default_trimesh_load_keeps_one_geometry_per_hull(hulls, probes, tmp_path):
    path = write_hull_file(tmp_path / "h.obj", hulls, "obj")[0]
    scene = trimesh.load(path)  # the default call, no split_objects
    assert isinstance(scene, trimesh.Scene)
    names = safe_names([h.id for h in hulls])
    assert sorted(scene.geometry) == sorted(names)
    meshes = [scene.geometry[n] for n in names]
    for m, h in zip(meshes, hulls, strict=True):
        assert m.is_watertight and m.volume == pytest.approx(h.volume_m3, rel=1e-6)
    pts, ref = probes
    assert np.abs(_mesh_distances(meshes, pts) - ref).max() < EXACT_M


def test_mjcf_in_mujoco_geom_distances(hulls, probes, tmp_path):
    mujoco = pytest.importorskip("mujoco")
    path = write_hull_file(tmp_path / "h.xml", hulls, "mjcf")[0]
    spec = mujoco.MjSpec.from_file(str(path))
    probe = spec.worldbody.add_body(name="probe")
    probe.add_geom(name="probe", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[PROBE_R, 0, 0])
    model = spec.compile()
    # MuJoCo's GJK stops at ccd_tolerance (1e-6 by default); tighter to compare at 1e-6
    model.opt.ccd_tolerance = 1e-10
    data = mujoco.MjData(model)
    pid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "probe")
    gids = [
        mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, n)
        for n in safe_names([h.id for h in hulls])
    ]
    assert min(gids) >= 0
    pts, ref = probes
    got = np.zeros_like(ref)
    fromto = np.zeros(6)
    for i, p in enumerate(pts):
        model.body_pos[model.geom_bodyid[pid]] = p
        mujoco.mj_forward(model, data)
        for j, g in enumerate(gids):
            got[i, j] = mujoco.mj_geomDistance(model, data, pid, g, 10.0, fromto)
    assert np.abs(got - ref).max() < EXACT_M


def read_moveit_scene(text: str) -> tuple[str, dict[str, list[trimesh.Trimesh]]]:
    """Parse a `.scene` file token by token as MoveIt's loadGeometryFromStream does
    (new format: object pose after the id; shape pose and colour after each shape;
    subframe count at the end of an object; '.' ends the scene)."""
    lines = text.splitlines()
    name = lines[0]
    tok = " ".join(lines[1:]).split()
    objects: dict[str, list[trimesh.Trimesh]] = {}
    i = 0

    def take(n):
        nonlocal i
        out = tok[i : i + n]
        assert len(out) == n, "truncated scene"
        i += n
        return out

    def pose():
        xyz = np.array(take(3), float)
        quat = np.array(take(4), float)
        return xyz, quat

    while True:
        marker = take(1)[0]
        if marker == ".":
            assert i == len(tok)
            return name, objects
        assert marker == "*", marker
        oid = take(1)[0]
        opos, oq = pose()
        assert np.allclose(opos, 0) and np.allclose(oq, [0, 0, 0, 1])
        shapes = []
        for _ in range(int(take(1)[0])):
            assert take(1)[0] == "mesh"
            nv, nt = map(int, take(2))
            v = np.array(take(3 * nv), float).reshape(nv, 3)
            f = np.array(take(3 * nt), int).reshape(nt, 3)
            spos, sq = pose()
            assert np.allclose(spos, 0) and np.allclose(sq, [0, 0, 0, 1])
            rgba = np.array(take(4), float)
            assert (rgba > 0).any()
            shapes.append(trimesh.Trimesh(v, f, process=False))
        assert int(take(1)[0]) == 0  # subframes
        assert oid not in objects
        objects[oid] = shapes


def test_moveit_scene_one_collision_object_per_hull(hulls, probes, tmp_path):
    path = write_hull_file(tmp_path / "h.scene", hulls, "moveit-scene")[0]
    name, objects = read_moveit_scene(path.read_text())
    names = safe_names([h.id for h in hulls])
    assert name and list(objects) == names
    assert all(len(s) == 1 for s in objects.values())
    for (m,), h in zip(objects.values(), hulls, strict=True):
        assert m.is_watertight and m.volume == pytest.approx(h.volume_m3, rel=1e-6)
    pts, ref = probes
    got = _mesh_distances([objects[n][0] for n in names], pts)
    assert np.abs(got - ref).max() < EXACT_M
    grouped = write_hull_file(tmp_path / "g.scene", hulls, "moveit-scene", group="object")
    _, objs = read_moveit_scene(grouped[0].read_text())
    assert {k: len(v) for k, v in objs.items()} == {"object0": 1, "object1": 2}


def test_cli_export_moveit_and_group(hulls, tmp_path):
    write_hulls(tmp_path / "hulls.json", hulls)
    r = CliRunner().invoke(
        main,
        ["export", str(tmp_path / "hulls.json"), "--format", "urdf", "--group", "object"],
    )
    assert r.exit_code == 0, r.output
    assert (tmp_path / "hulls.urdf").read_text().count("<link ") == 3
    r = CliRunner().invoke(
        main, ["export", str(tmp_path / "hulls.json"), "--format", "moveit-scene"]
    )
    assert r.exit_code == 0, r.output
    assert (tmp_path / "hulls.scene").read_text().count("\n* ") == 3
    r = CliRunner().invoke(
        main, ["export", str(tmp_path / "hulls.json"), "--format", "obj", "--group", "x"]
    )
    assert r.exit_code == 2
