"""Regression tests of the validation layer (issue 16): every "Why" case of configs,
recipes, camera.json, clouds, hulls.json, points files and the collision engine."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from kinect2hull.cli import main
from kinect2hull.collision.batch import HullSet, query
from kinect2hull.collision.contact import signed_distance
from kinect2hull.collision.shapes import Capsule, Point, Polytope, Sphere
from kinect2hull.config import FilterConfig, IngestConfig, config_from_mapping
from kinect2hull.errors import ConfigError, DataError
from kinect2hull.exchange.camera_json import camera_from_dict
from kinect2hull.exchange.clouds import read_cloud
from kinect2hull.exchange.hulls_json import hull_to_dict, read_hulls, write_hulls
from kinect2hull.exchange.points_file import read_points
from kinect2hull.hulls import hull_from_points
from kinect2hull.recipe import load_recipe
from kinect2hull.segment import SegmentConfig
from kinect2hull.synth import SynthConfig

ROOT = Path(__file__).resolve().parents[1]
FRAME = ROOT / "data" / "sample_scans" / "box_bottle"


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=False)


def one_line_error(res, code: int, match: str) -> str:
    assert res.exit_code == code, (res.exit_code, res.output, res.stderr)
    lines = [ln for ln in res.stderr.strip().splitlines() if ln.startswith("error")]
    assert len(lines) == 1, res.stderr
    assert match in lines[0], lines[0]
    assert "Traceback" not in res.output + res.stderr
    return lines[0]


# ---------------------------------------------------------------- configs


@pytest.mark.parametrize(
    "cls, kw, match",
    [
        (FilterConfig, {"voxel_size_m": "five"}, "voxel_size_m: must be a number"),
        (FilterConfig, {"voxel_size_m": -0.005}, "voxel_size_m: must be > 0"),
        (FilterConfig, {"cluster_min_points": 10.5}, "must be an integer"),
        (FilterConfig, {"flying_pixels": "yes"}, "must be true or false"),
        (FilterConfig, {"grid_stride": 0}, "grid_stride: must be >= 1"),
        (FilterConfig, {"statistical_k": -1}, "statistical_k: must be >= 0"),
        (FilterConfig, {"min_depth_m": 3.0, "max_depth_m": 1.0}, "< max_depth_m"),
        (FilterConfig, {"workspace_min_m": (0, 0, 0)}, "both corners"),
        (
            FilterConfig,
            {"workspace_min_m": (1, 0, 0), "workspace_max_m": (0, 1, 1)},
            "every axis",
        ),
        (FilterConfig, {"support_up": (0, 0, 0)}, "non-zero"),
        (FilterConfig, {"max_depth_m": float("nan")}, "finite"),
        (IngestConfig, {"depth_scale": 0}, "depth_scale: must be > 0"),
        (IngestConfig, {"intrinsics": (500, 500, 320)}, "4 values"),
        (SegmentConfig, {"tau": "x"}, "tau: must be a number"),
        (SegmentConfig, {"n_samples": True}, "must be an integer"),
        (SynthConfig, {"noise": "yes"}, "must be true or false"),
        (SynthConfig, {"flying_pixel_prob": 1.5}, "in [0, 1]"),
    ],
)
def test_config_fields_checked_at_construction(cls, kw, match):
    with pytest.raises(ConfigError, match=match.replace("[", r"\[").replace("(", r"\(")):
        cls(**kw)


def test_config_coerces_integral_values_and_keeps_defaults():
    cfg = FilterConfig(cluster_min_points=10.0, voxel_size_m=1, workspace_min_m=None)
    assert cfg.cluster_min_points == 10 and isinstance(cfg.cluster_min_points, int)
    assert isinstance(cfg.voxel_size_m, float)
    assert FilterConfig() == FilterConfig()


def test_unknown_recipe_key_suggests_the_closest():
    with pytest.raises(ConfigError, match=r"voxel_size \(did you mean voxel_size_m\?\)"):
        config_from_mapping(FilterConfig, {"voxel_size": 0.01}, "r.toml [filter]")


@pytest.mark.parametrize(
    "args, match",
    [
        (["--grid-stride", "0"], "grid-stride: must be >= 1"),
        (["--statistical-k", "-1"], "statistical-k: must be >= 0"),
        (["--min-depth-m", "3", "--max-depth-m", "1"], "< max_depth_m"),
        (["--workspace-min-m", "1,1,1", "--workspace-max-m", "0,2,2"], "every axis"),
        (["--workspace-min-m", "0,0,0"], "both corners"),
    ],
)
def test_cli_config_errors_exit_2_before_any_work(tmp_path, args, match):
    # the input does not even exist: the configuration is refused first
    res = run("filter", tmp_path / "missing.npz", "-o", tmp_path / "o", *args)
    one_line_error(res, 2, match)
    assert not (tmp_path / "o").exists()


def _recipe(tmp_path: Path, extra: str) -> Path:
    p = tmp_path / "r.toml"
    p.write_text(
        f'[input]\nframe = "{FRAME}"\n[output]\ndir = "{tmp_path / "out"}"\n' + extra
    )
    return p


@pytest.mark.parametrize(
    "extra, match",
    [
        ('[filter]\nvoxel_size_m = "five"\n', "voxel_size_m: must be a number"),
        ("[filter]\ncluster_min_points = 10.5\n", "must be an integer"),
        ('[filter]\nflying_pixels = "yes"\n', "must be true or false"),
        ("[segment]\nmethd = 'wcseg'\n", "did you mean method?"),
        ('[replay]\ndemo = "box-botle"\n', "did you mean box-bottle?"),
        ('[replay]\ncontrollers = ["sliding", "servoo"]\n', "did you mean servo?"),
        ("[replay]\ncontroller = []\n", "did you mean controllers?"),
        ('[replay]\ngifs = "some"\n', "gifs: must be one of"),
        ('[output]\npreview = "yes"\n', "preview: must be true or false"),
        ("[replya]\n", "did you mean replay?"),
    ],
)
def test_bad_recipe_is_a_config_error_before_any_work(tmp_path, extra, match):
    text = extra
    if extra.startswith("[output]"):  # replace the output table
        p = tmp_path / "r.toml"
        p.write_text(f'[input]\nframe = "{FRAME}"\n' + extra)
    else:
        p = _recipe(tmp_path, text)
    with pytest.raises(ConfigError, match=match.replace("?", r"\?")):
        load_recipe(p)
    res = run("run", p)
    one_line_error(res, 2, match)
    assert not (tmp_path / "out" / "hulls.json").exists()


def test_valid_replay_table_is_normalised(tmp_path):
    r = load_recipe(_recipe(tmp_path, '[replay]\ncontrollers = ["sliding"]\n'))
    assert r.extra["replay"] == {"controllers": ("sliding",)}


# ---------------------------------------------------------------- camera.json

CAM = {"width": 640, "height": 480, "fx": 525.0, "fy": 525.0, "cx": 319.5, "cy": 239.5}


@pytest.mark.parametrize(
    "doc, match",
    [
        ({**CAM, "camera_to_wrld": np.eye(4).tolist()}, "did you mean camera_to_world?"),
        ({**CAM, "depht_scale": 1000}, "did you mean depth_scale?"),
        (
            {
                "width": 640,
                "height": 480,
                "intrinsic_matrix": [525, 0, 319.5, 0, 525, 239.5, 0, 0, 1],
            },
            "row-major",
        ),  # fmt: skip
        ({"width": 640, "height": 480, "intrinsic_matrix": [1, 2, 3]}, "9 numbers"),
        ({**CAM, "cx": -3.0}, "principal point"),
        ({**CAM, "fx": "525"}, "must be a number"),
        ({**CAM, "width": 64.5}, "positive integer"),
        ({**CAM, "depth_scale": float("inf")}, "finite"),
        ({**CAM, "camera_to_world": [[1, 0, 0], [0, 1, 0]]}, "4x4"),
    ],
)
def test_bad_camera_json_is_a_config_error(doc, match):
    with pytest.raises(ConfigError, match=match.replace("?", r"\?")):
        camera_from_dict(doc, "cam.json")


def test_open3d_column_major_matrix_is_read():
    cam = camera_from_dict(
        {"width": 640, "height": 480,
         "intrinsic_matrix": [525, 0, 0, 0, 526, 0, 319.5, 239.5, 1]}
    )  # fmt: skip
    assert (cam.fx, cam.fy, cam.cx, cam.cy) == (525.0, 526.0, 319.5, 239.5)


def test_misspelt_pose_key_fails_ingest(tmp_path):
    import shutil

    frame = tmp_path / "f"
    shutil.copytree(FRAME, frame)
    doc = json.loads((frame / "camera.json").read_text())
    doc["camera_to_wrld"] = doc.pop("camera_to_world")
    (frame / "camera.json").write_text(json.dumps(doc))
    res = run("ingest", frame, "-o", tmp_path / "o")
    one_line_error(res, 2, "did you mean camera_to_world?")


# ---------------------------------------------------------------- clouds


def _ascii_ply(path: Path, rows: list[str], n: int | None = None) -> Path:
    head = [
        "ply", "format ascii 1.0", f"element vertex {len(rows) if n is None else n}",
        "property float x", "property float y", "property float z", "end_header",
    ]  # fmt: skip
    path.write_text("\n".join(head + rows) + "\n")
    return path


GOOD_ROWS = [f"{0.1 * i} {0.2 * i} {1 + 0.01 * i}" for i in range(20)]


@pytest.mark.parametrize(
    "bad_row, match",
    [
        ("0.5 inf 1.0", ":12: vertex 4 holds NaN or inf"),
        ("0.5 nan 1.0", ":12: vertex 4 holds NaN or inf"),
        ("0.5 abc 1.0", ":12: vertex row 4: 'abc' is not a number"),
        ("0.5 1.0", ":12: vertex row 4 has 2 values"),
        ("0.5 1.0 2.0 3.0", ":12: vertex row 4 has 4 values"),
    ],
)
def test_ascii_ply_bad_token_names_the_line(tmp_path, bad_row, match):
    rows = list(GOOD_ROWS)
    rows[4] = bad_row
    p = _ascii_ply(tmp_path / "c.ply", rows)
    with pytest.raises(DataError, match=match):
        read_cloud(p)


def test_ascii_ply_truncated_and_good(tmp_path):
    p = _ascii_ply(tmp_path / "t.ply", GOOD_ROWS, n=25)
    with pytest.raises(DataError, match="20 of 25 vertex rows"):
        read_cloud(p)
    ok = read_cloud(_ascii_ply(tmp_path / "g.ply", GOOD_ROWS))
    np.testing.assert_allclose(ok.points[7], [0.7, 1.4, 1.07])


def test_ply_with_inf_fails_ingest_with_exit_1(tmp_path):
    rows = list(GOOD_ROWS)
    rows[4] = "0.5 inf 1.0"
    res = run("ingest", _ascii_ply(tmp_path / "c.ply", rows), "-o", tmp_path / "o")
    one_line_error(res, 1, "c.ply:12:")
    assert not (tmp_path / "o" / "cloud.npz").exists()


def _binary_ply(path: Path, pts: np.ndarray, n: int | None = None) -> Path:
    head = (
        "ply\nformat binary_little_endian 1.0\n"
        f"element vertex {len(pts) if n is None else n}\n"
        "property float x\nproperty float y\nproperty float z\nend_header\n"
    )
    path.write_bytes(head.encode() + pts.astype("<f4").tobytes())
    return path


def test_binary_ply_count_mismatch_and_nonfinite(tmp_path):
    pts = np.random.default_rng(0).random((10, 3))
    with pytest.raises(DataError, match="truncated"):
        read_cloud(_binary_ply(tmp_path / "a.ply", pts, n=11))
    with pytest.raises(DataError, match="wrong counts"):
        read_cloud(_binary_ply(tmp_path / "b.ply", pts, n=9))
    bad = pts.copy()
    bad[6, 1] = np.inf
    with pytest.raises(DataError, match="vertex 6 holds NaN or inf"):
        read_cloud(_binary_ply(tmp_path / "c.ply", bad))


def _pcd(path: Path, body: str | bytes, n: int, data: str, h: int = 1) -> Path:
    head = (
        "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n"
        f"WIDTH {n // h}\nHEIGHT {h}\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA {data}\n"
    ).encode()
    path.write_bytes(head + (body.encode() if isinstance(body, str) else body))
    return path


def test_pcd_ascii_and_binary_faults(tmp_path):
    rows = "\n".join(GOOD_ROWS[:4] + ["1 2 inf"]) + "\n"
    with pytest.raises(DataError, match=r":15: point 4 holds NaN or inf"):
        read_cloud(_pcd(tmp_path / "a.pcd", rows, 5, "ascii"))
    with pytest.raises(DataError, match=r":15: .*4 of 5 point rows"):
        read_cloud(_pcd(tmp_path / "b.pcd", "\n".join(GOOD_ROWS[:4]) + "\n", 5, "ascii"))
    raw = np.random.default_rng(1).random((6, 3)).astype("<f4").tobytes()
    with pytest.raises(DataError, match="72 bytes.*need 84"):
        read_cloud(_pcd(tmp_path / "c.pcd", raw, 7, "binary"))
    # organised: NaN marks invalid pixels (kept), inf is refused
    grid = np.random.default_rng(2).random((6, 3)).astype("<f4")
    grid[2] = np.nan
    ok = read_cloud(_pcd(tmp_path / "d.pcd", grid.tobytes(), 6, "binary", h=2))
    assert ok.grid == (2, 3) and np.isnan(ok.points[2]).all()
    grid[3, 0] = np.inf
    with pytest.raises(DataError, match="point 3 holds NaN or inf"):
        read_cloud(_pcd(tmp_path / "e.pcd", grid.tobytes(), 6, "binary", h=2))


# ---------------------------------------------------------------- hulls.json

BOX = np.array([[x, y, z] for x in (0, 0.1) for y in (0, 0.2) for z in (0, 0.05)])


def _hulls_file(tmp_path: Path, edit=None) -> Path:
    hs = [hull_from_points(BOX, "obj0-p0", 0), hull_from_points(BOX + 0.5, "obj1-p0", 1)]
    doc_path = write_hulls(tmp_path / "hulls.json", hs)
    if edit is not None:
        doc = json.loads(doc_path.read_text())
        edit(doc["hulls"])
        doc_path.write_text(json.dumps(doc))
    return doc_path


def _shift_plane(h):
    h[0]["planes"][0][3] -= 0.01  # moved outward, off the hull


def _drop_plane(h):
    h[0]["planes"].pop(0)


def _outside_vertex(h):
    h[0]["vertices"].append([0.05, 0.1, 0.3])


def _interior_vertex(h):
    h[0]["vertices"].append([0.05, 0.1, 0.02])


def _flip_face(h):
    h[0]["faces"][0] = h[0]["faces"][0][::-1]


def _dup_id(h):
    h[1]["id"] = h[0]["id"]


def _string_coordinate(h):
    h[0]["vertices"][0][0] = "0"  # numpy would silently read it as 0.0


def _flat_vertex_list(h):
    h[0]["vertices"] = [x for v in h[0]["vertices"] for x in v]


def _bool_object(h):
    h[0]["object"] = True


@pytest.mark.parametrize(
    "edit, match",
    [
        (_dup_id, "hull id 'obj0-p0' appears more than once"),
        (_shift_plane, "obj0-p0: plane 0 is 0.01 m away from every vertex"),
        (_drop_plane, "obj0-p0: the planes do not bound the hull"),
        (_outside_vertex, "obj0-p0: vertex 8 lies 0.25 m outside plane"),
        (_interior_vertex, "obj0-p0: vertex 8 is not a hull vertex"),
        (_flip_face, "obj0-p0: face 0 is oriented inward"),
        (_string_coordinate, r"obj0-p0: malformed entry \(expected a list of rows"),
        (_flat_vertex_list, r"obj0-p0: malformed entry \(expected a list of rows"),
        (_bool_object, r"obj0-p0: malformed entry \(object must be an integer\)"),
    ],
)
def test_inconsistent_hulls_json_is_refused_and_repair_fixes(tmp_path, edit, match):
    p = _hulls_file(tmp_path, edit)
    with pytest.raises(DataError, match=match):
        read_hulls(p)
    res = run("check", p, "--sphere", "0,0,0,0.1")
    one_line_error(res, 1, "hulls.json: hull")
    if edit in (_dup_id, _string_coordinate, _flat_vertex_list, _bool_object):
        return  # not geometry: --repair does not guess
    out = tmp_path / "fixed.json"
    res = run("export", p, "--format", "json", "--repair", "-o", out)
    assert res.exit_code == 0, res.stderr
    fixed, _ = read_hulls(out)
    ref = hull_from_points(np.asarray(json.loads(p.read_text())["hulls"][0]["vertices"]),
                           "x", 0)  # fmt: skip
    np.testing.assert_allclose(fixed[0].volume_m3, ref.volume_m3, rtol=1e-9)


def test_consistent_file_roundtrips_unchanged(tmp_path):
    p = _hulls_file(tmp_path)
    hs, _ = read_hulls(p)
    assert [hull_to_dict(h)["id"] for h in hs] == ["obj0-p0", "obj1-p0"]


# ---------------------------------------------------------------- collision


def _thin_tetra(thick: float) -> np.ndarray:
    return np.array([[0, 0, 0], [0.2, 0, 0], [0.1, 0.17, 0], [0.1, 0.06, thick]])


@pytest.mark.parametrize("thick", [2e-9, 1e-7, 1e-6, 1e-4])
def test_thin_hull_query_agrees_with_single_pair_gjk(thick):
    v = _thin_tetra(thick)
    hs = HullSet.from_vertices([v])
    rng = np.random.default_rng(3)
    ang = rng.uniform(0, 2 * np.pi, 100)
    c = v[:3].mean(axis=0)
    pts = np.stack(
        [c[0] + 0.3 * np.cos(ang), c[1] + 0.3 * np.sin(ang), rng.uniform(0, thick, 100)],
        axis=1,
    )
    res = query(hs, points=pts, activation_m=1.0)
    ref = [signed_distance(Point(p), Polytope(v)).distance for p in pts]
    np.testing.assert_allclose(res.distance[:, 0], ref, atol=1e-9)
    assert (res.distance[:, 0] > 0.1).all()  # never a false collision


def test_check_reports_no_collision_near_a_thin_hull(tmp_path):
    # the case: a 0.2 m wide, 2 nm thick tetrahedron written with its 4 exact
    # facet planes; spheres 0.3 m from its centre in 12 directions (exit 4 before)
    from scipy.spatial import ConvexHull

    from kinect2hull.exchange.hulls_json import SCHEMA

    v = _thin_tetra(2e-9)
    ch = ConvexHull(v)
    faces = ch.simplices.copy()
    n = np.cross(v[faces[:, 1]] - v[faces[:, 0]], v[faces[:, 2]] - v[faces[:, 0]])
    inward = np.einsum("ij,ij->i", n, v[faces[:, 0]] - v.mean(axis=0)) < 0
    faces[inward] = faces[inward][:, ::-1]
    hull = {"id": "thin", "object": 0, "vertices": v.tolist(),
            "faces": faces.tolist(), "planes": ch.equations.tolist()}  # fmt: skip
    p = tmp_path / "hulls.json"
    p.write_text(json.dumps({"schema": SCHEMA, "frame": "world", "units": "m",
                             "hulls": [hull]}))  # fmt: skip
    c = v[:3].mean(axis=0)
    for a in np.linspace(0, 2 * np.pi, 12, endpoint=False):
        x, y = c[0] + 0.3 * np.cos(a), c[1] + 0.3 * np.sin(a)
        res = run("check", p, "--sphere", f"{x},{y},1e-9,0.01")
        assert res.exit_code == 0, (a, res.stderr)


def test_fcl_accepts_what_gjk_accepts_with_finite_normals():
    hs = HullSet.from_vertices(
        [np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0.0]]), np.array([[0, 0, 1.0]])]
    )
    kw = dict(capsules=[[[2, 2, 0], [2, 2, 1]]], capsule_radii=[0.1],
              points=[[0.2, 0.2, 0.5]], activation_m=5.0)  # fmt: skip
    a, b = query(hs, backend="gjk", **kw), query(hs, backend="fcl", **kw)
    np.testing.assert_allclose(a.distance, b.distance, atol=1e-9)
    assert np.isfinite(b.normal).all()
    x = Capsule([-1, 0, 0], [1, 0, 0], 0.1)
    y = Capsule([0, -1, 0], [0, 1, 0], 0.1)
    c = signed_distance(x, y, backend="fcl")
    assert c.distance == pytest.approx(-0.2) and np.isfinite(c.normal).all()
    tri = Polytope(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0.0]]))
    assert signed_distance(Sphere([2, 2, 0], 0.1), tri, backend="fcl").distance == (
        pytest.approx(np.sqrt(4.5) - 0.1)
    )


def test_huge_coordinates_are_refused():
    with pytest.raises(ValueError, match="exceeds"):
        HullSet.from_vertices([BOX * 1e154])
    hs = HullSet.from_vertices([BOX])
    for backend in ("gjk", "fcl"):
        with pytest.raises(ValueError, match="exceeds"):
            query(hs, points=[[1e155, 0, 0]], backend=backend)


def test_huge_sphere_option_is_a_config_error(tmp_path):
    p = write_hulls(tmp_path / "hulls.json", [hull_from_points(BOX, "b", 0)])
    one_line_error(run("check", p, "--sphere", "1e200,0,0,0.1"), 2, "--sphere")


# ---------------------------------------------------------------- points files


@pytest.mark.parametrize(
    "text, match",
    [
        ("x,y,z\n1,2,3\n1,inf,3\n", ":3: holds NaN or inf"),
        ("1,2,x\n1,2,3\n", ":1: expected 3 numbers"),
        ("1,2,3\n1,2\n", ":2: expected 3 numbers, got 2"),
        ("x,y,z\n", "no points"),
        ("1e200,0,0\n", "exceeds"),
    ],
)
def test_points_file_faults_name_the_line(tmp_path, text, match):
    p = tmp_path / "p.csv"
    p.write_text(text)
    with pytest.raises(DataError, match=match):
        read_points(p)


def test_points_file_npy_and_ply_checked(tmp_path):
    np.save(tmp_path / "p.npy", np.array([[0, 0, np.nan]]))
    with pytest.raises(DataError, match="NaN or inf"):
        read_points(tmp_path / "p.npy")
    np.save(tmp_path / "s.npy", np.array(["a", "b", "c"]))
    with pytest.raises(DataError, match="numeric"):
        read_points(tmp_path / "s.npy")
    rows = ["0 0 0", "1 nan 1"]
    with pytest.raises(DataError, match=":9:"):
        read_points(_ascii_ply(tmp_path / "p.ply", rows))
