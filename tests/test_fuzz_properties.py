"""Property-based tests of the validation layer (issue 16) with hypothesis.

Random valid and mutated camera.json, recipes (config tables), PLY/PCD (ascii and
binary), hulls.json, points files and CLI option values. Properties: never an
unexpected exception (only DataError/ConfigError, or exit codes 1/2 at the CLI),
valid inputs read the same as the reference path (Open3D for clouds, the dataclass
for cameras, the written arrays for hulls and points), and a failing command leaves
its output folder unchanged. bench/fuzz.py runs the same idea at scale.
"""

from __future__ import annotations

import dataclasses
import json
import typing
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from kinect2hull.camera import Camera
from kinect2hull.cli import main
from kinect2hull.config import FilterConfig, config_from_mapping
from kinect2hull.errors import ConfigError, DataError
from kinect2hull.exchange.camera_json import camera_from_dict
from kinect2hull.exchange.clouds import read_cloud
from kinect2hull.exchange.hulls_json import read_hulls, write_hulls
from kinect2hull.exchange.points_file import read_points
from kinect2hull.hulls import hull_from_points
from kinect2hull.segment import SegmentConfig

FAST = settings(
    max_examples=30,
    deadline=None,
    derandomize=True,  # the same examples on every run: CI does not draw new ones
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)

finite = st.floats(-10.0, 10.0, allow_nan=False, allow_infinity=False, width=32)
BAD_TOKENS = st.sampled_from(["inf", "-inf", "nan", "abc", "1e400", "1.2.3", "--1"])


# ---------------------------------------------------------------- camera.json


@st.composite
def camera_docs(draw):
    w, h = draw(st.integers(1, 4096)), draw(st.integers(1, 4096))
    doc = {
        "width": w,
        "height": h,
        "fx": draw(st.floats(1.0, 5000.0)),
        "fy": draw(st.floats(1.0, 5000.0)),
        "cx": draw(st.floats(0.0, float(w))),
        "cy": draw(st.floats(0.0, float(h))),
    }
    if draw(st.booleans()):
        doc["depth_scale"] = draw(st.floats(1.0, 10000.0))
    return doc


@FAST
@given(camera_docs())
def test_valid_camera_docs_match_the_dataclass(doc):
    cam = camera_from_dict(doc)
    ref = Camera(**doc)
    assert (cam.fx, cam.fy, cam.cx, cam.cy, cam.depth_scale) == (
        ref.fx, ref.fy, ref.cx, ref.cy, ref.depth_scale,
    )  # fmt: skip


@FAST
@given(
    camera_docs(),
    st.sampled_from(["width", "height", "fx", "fy", "cx", "cy", "depth_scale"]),
    st.one_of(
        st.none(),
        st.text(max_size=3),
        st.booleans(),
        st.lists(st.integers(), max_size=2),
        st.floats(-1e3, -1e-3),
        st.just(float("nan")),
        st.just(float("inf")),
    ),
)
def test_mutated_camera_docs_are_config_errors(doc, key, value):
    doc[key] = value
    with pytest.raises(ConfigError, match=key):
        camera_from_dict(doc)


@FAST
@given(camera_docs(), st.text(alphabet="abcdefghijklmnopqrstuvwxyz_", min_size=1))
def test_unknown_camera_keys_are_refused(doc, key):
    if key in doc or key in ("depth_trunc_m", "camera_to_world", "depth_scale"):
        return
    doc[key] = 1
    with pytest.raises(ConfigError, match="unknown key"):
        camera_from_dict(doc)


# ---------------------------------------------------------------- config tables

FIELDS = [(FilterConfig, f) for f in dataclasses.fields(FilterConfig)] + [
    (SegmentConfig, f) for f in dataclasses.fields(SegmentConfig)
]
ANY_TOML = st.one_of(
    st.integers(-5, 1000), st.floats(-10, 10), st.booleans(), st.text(max_size=5),
    st.lists(st.floats(-2, 2), max_size=4),
)  # fmt: skip


@FAST
@given(st.sampled_from(FIELDS), ANY_TOML)
def test_config_tables_accept_only_well_typed_values(field, value):
    cls, fld = field
    tp = str(typing.get_type_hints(cls)[fld.name])
    try:
        cfg = config_from_mapping(cls, {fld.name: value}, "r.toml [t]")
    except ConfigError as exc:
        assert fld.name in str(exc) or "min_depth" in str(exc) or "thickness" in str(exc)
        return
    got = getattr(cfg, fld.name)
    if "bool" in tp:
        assert isinstance(got, bool) and isinstance(value, bool)
    elif tp.startswith("int"):
        assert isinstance(got, int) and not isinstance(value, bool)
        assert float(value).is_integer()
    elif "float" in tp and "tuple" not in tp:
        assert isinstance(got, float) and np.isfinite(got)


# ---------------------------------------------------------------- clouds

clouds = st.lists(st.tuples(finite, finite, finite), min_size=1, max_size=40)


def _write(path: Path, pts: np.ndarray, kind: str) -> Path:
    import open3d as o3d

    pc = o3d.geometry.PointCloud()
    pc.points = o3d.utility.Vector3dVector(pts)
    o3d.io.write_point_cloud(str(path), pc, write_ascii=kind == "ascii")
    return path


@FAST
@given(clouds, st.sampled_from([".ply", ".pcd"]), st.sampled_from(["ascii", "binary"]))
def test_valid_clouds_read_as_open3d_reads_them(tmp_path, pts, ext, kind):
    import open3d as o3d

    p = _write(tmp_path / f"c{ext}", np.array(pts, dtype=np.float64), kind)
    ref = np.asarray(o3d.io.read_point_cloud(str(p)).points)
    np.testing.assert_array_equal(read_cloud(p).points, ref)


@FAST
@given(clouds, st.sampled_from([".ply", ".pcd"]), st.data())
def test_a_bad_ascii_token_names_its_line(tmp_path, pts, ext, data):
    p = _write(tmp_path / f"c{ext}", np.array(pts, dtype=np.float64), "ascii")
    lines = p.read_text().split("\n")
    first = 1 + next(
        i for i, ln in enumerate(lines) if ln.startswith(("end_header", "DATA"))
    )
    row = data.draw(st.integers(first, first + len(pts) - 1))
    toks = lines[row].split()
    toks[data.draw(st.integers(0, 2))] = data.draw(BAD_TOKENS)
    lines[row] = " ".join(toks)
    p.write_text("\n".join(lines))
    with pytest.raises(DataError, match=rf"c{ext}:{row + 1}: "):
        read_cloud(p)


@FAST
@given(clouds, st.sampled_from([".ply", ".pcd"]), st.integers(-30, 30))
@example(pts=[(0.0, 0.0, 0.0)], ext=".pcd", cut=-19)  # cut right after "DATA"
def test_binary_size_faults_are_data_errors(tmp_path, pts, ext, cut):
    p = _write(tmp_path / f"c{ext}", np.array(pts, dtype=np.float64), "binary")
    raw = p.read_bytes()
    if cut == 0:
        return
    p.write_bytes(raw[:cut] if cut < 0 else raw + bytes(cut))
    with pytest.raises(DataError, match=str(p)):
        read_cloud(p)


# ---------------------------------------------------------------- hulls.json

point_sets = st.lists(
    st.tuples(finite, finite, finite), min_size=5, max_size=30, unique=True
).map(lambda v: np.array(v, dtype=np.float64))


@FAST
@given(point_sets, st.floats(1e-5, 0.5), st.data())
def test_hull_files_roundtrip_and_shifted_planes_are_refused(tmp_path, pts, dz, data):
    try:
        h = hull_from_points(pts, "h0", 0)
    except DataError:
        return  # flat input: not a hull
    p = write_hulls(tmp_path / "hulls.json", [h])
    back, _ = read_hulls(p)
    np.testing.assert_allclose(back[0].vertices, h.vertices, atol=1e-9)
    doc = json.loads(p.read_text())
    k = data.draw(st.integers(0, len(doc["hulls"][0]["planes"]) - 1))
    doc["hulls"][0]["planes"][k][3] += data.draw(st.sampled_from([dz, -dz]))
    p.write_text(json.dumps(doc))
    with pytest.raises(DataError, match="hull h0"):
        read_hulls(p)


# ---------------------------------------------------------------- points files


@FAST
@given(st.lists(st.tuples(finite, finite, finite), min_size=1, max_size=20), st.data())
def test_points_files_roundtrip_and_bad_tokens_name_the_line(tmp_path, pts, data):
    arr = np.array(pts, dtype=np.float64)
    p = tmp_path / "p.csv"
    rows = [",".join(repr(float(v)) for v in r) for r in arr]
    p.write_text("x,y,z\n" + "\n".join(rows) + "\n")
    np.testing.assert_array_equal(read_points(p), arr)
    k = data.draw(st.integers(0, len(rows) - 1))
    t = rows[k].split(",")
    t[data.draw(st.integers(0, 2))] = data.draw(BAD_TOKENS)
    rows[k] = ",".join(t)
    p.write_text("x,y,z\n" + "\n".join(rows) + "\n")
    with pytest.raises(DataError, match=rf"p.csv:{k + 2}: "):
        read_points(p)


# ---------------------------------------------------------------- CLI options

OPTS = [
    "--" + f.name.replace("_", "-")
    for f in dataclasses.fields(FilterConfig)
    if "bool" not in str(f.type)
]


@settings(max_examples=25, deadline=None, derandomize=True)
@given(
    st.sampled_from(OPTS),
    st.one_of(
        st.sampled_from(["nan", "inf", "-1", "0", "abc", "1,2", "", "1e400", "2.5"]),
        st.text(alphabet="0123456789.,-e", max_size=6),
    ),
)
def test_cli_option_values_never_crash_and_never_write(opt, value):
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        out = Path(d) / "o"
        out.mkdir()
        (out / "objects.npz").write_bytes(b"old")
        res = CliRunner().invoke(
            main, ["filter", str(Path(d) / "missing.npz"), "-o", str(out), opt, value]
        )
        assert res.exit_code in (1, 2), (opt, value, res.output)
        text = res.output + res.stderr
        assert "Traceback" not in text and "internal error" not in text, text
        assert (out / "objects.npz").read_bytes() == b"old"
        assert sorted(p.name for p in out.iterdir()) == ["objects.npz"]


# ---------------------------------------------------------------- recipes

RECIPE_KEYS = [("filter", f.name) for f in dataclasses.fields(FilterConfig)] + [
    ("segment", "tau"), ("segment", "method"), ("replay", "demo"),
    ("replay", "controllers"), ("replay", "gifs"), ("output", "preview"),
    ("ingest", "depth_scale"), ("filterx", "a"), ("filter", "voxel_sise_m"),
]  # fmt: skip


@FAST
@given(st.sampled_from(RECIPE_KEYS), ANY_TOML)
def test_recipes_load_or_fail_with_a_config_error(tmp_path, table_key, value):
    from kinect2hull.recipe import load_recipe

    table, key = table_key
    p = tmp_path / "r.toml"
    p.write_text(f'[input]\nframe = "f"\n[{table}]\n{key} = {json.dumps(value)}\n')
    try:
        r = load_recipe(p)
    except ConfigError as exc:
        assert str(p) in str(exc)
        return
    if table == "filter":
        assert getattr(r.filter, key) is not None
    if table == "replay":
        assert set(r.extra["replay"]) == {key}
