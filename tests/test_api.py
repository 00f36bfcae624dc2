"""The public API: hulls_from_depth agrees with scan-to-hulls, distances with check,
transformed hulls with transformed queries, save/load round trips, and every Python
block of the README section "Using kinect2hull from Python" runs."""

from __future__ import annotations

import json
import os
import re
from pathlib import Path

import cv2
import numpy as np
import pytest
from click.testing import CliRunner

import kinect2hull
from kinect2hull.cli import main
from kinect2hull.errors import ConfigError, DataError
from kinect2hull.transforms import rotation_about_axis

ROOT = Path(__file__).resolve().parents[1]
SCAN = ROOT / "data" / "sample_scans" / "box_bottle"


@pytest.fixture(scope="module")
def scan_hulls(tmp_path_factory):
    out = tmp_path_factory.mktemp("scan")
    r = CliRunner().invoke(main, ["scan-to-hulls", str(SCAN), "-o", str(out)])
    assert r.exit_code == 0, r.output
    return kinect2hull.load_hulls(out)


def test_hulls_from_depth_equals_scan_to_hulls(scan_hulls):
    depth = cv2.imread(str(SCAN / "depth.png"), cv2.IMREAD_UNCHANGED)
    hs = kinect2hull.hulls_from_depth(depth, SCAN / "camera.json")
    assert isinstance(hs, kinect2hull.HullSet) and len(hs) == len(scan_hulls) >= 2
    for a, b in zip(hs, scan_hulls, strict=True):
        assert a.id == b.id
        assert np.allclose(a.vertices, b.vertices, atol=1e-9)  # file: 1e-9 m rounding
    assert [(p.id, p.kind) for p in hs.planes] == [
        (p.id, p.kind) for p in scan_hulls.planes
    ]
    # float metres (as depth_to_m scales millimetres) give the same hulls
    cam = json.loads((SCAN / "camera.json").read_text())
    hm = kinect2hull.hulls_from_depth(depth.astype(np.float64) * (1.0 / 1000.0), cam)
    assert [h.id for h in hm] == [h.id for h in hs]
    assert all(
        np.array_equal(a.vertices, b.vertices) for a, b in zip(hm, hs, strict=True)
    )
    with pytest.raises(DataError, match="camera says"):
        kinect2hull.hulls_from_depth(depth[:-1], cam)
    with pytest.raises(ConfigError, match="camera"):
        kinect2hull.hulls_from_depth(depth, 42)


def test_distances_match_check_and_follow_transforms(scan_hulls, tmp_path):
    rng = np.random.default_rng(5)
    pts = rng.uniform([0.2, -0.4, 0.0], [0.9, 0.4, 0.5], size=(6, 3))
    sph = np.c_[pts[:3], [0.02, 0.05, 0.0]]
    cap = np.c_[pts[:2], pts[2:4], [0.03, 0.01]]
    d = kinect2hull.distances(scan_hulls, pts, spheres=sph, capsules=cap)
    assert d.kinds == ("point",) * 6 + ("sphere",) * 3 + ("capsule",) * 2
    assert d.distance.shape == (11, len(scan_hulls))
    # the same numbers as `kinect2hull check`
    kinect2hull.save_hulls(tmp_path / "h.json", scan_hulls)
    args = ["--json", "check", str(tmp_path / "h.json"), "--activation-m", "100"]
    for s in sph:
        args += ["--sphere", ",".join(repr(float(x)) for x in s)]
    r = CliRunner().invoke(main, args)
    assert r.exit_code in (0, 4), r.output
    matched = 0
    for p in json.loads(r.output)["pairs"]:
        if p["hull"] not in d.hull_ids:  # check also reports planar obstacles
            continue
        i = int(p["primitive"][7:-1])
        j = d.hull_ids.index(p["hull"])
        assert d.distance[6 + i, j] == pytest.approx(p["distance_m"], abs=1e-12)
        matched += 1
    assert matched == len(sph) * len(scan_hulls)
    w = d.point_query - d.point_hull
    assert np.allclose(w, d.distance[..., None] * d.normal, atol=1e-9)
    # a rigid motion of hulls and queries together leaves every distance unchanged
    t = np.eye(4)
    t[:3, :3] = rotation_about_axis([0.3, -1.0, 0.5], 1.1)
    t[:3, 3] = [0.4, -2.0, 1.5]
    moved = scan_hulls.transformed(t, frame="elsewhere")
    assert moved.frame == "elsewhere" and moved[0].volume_m3 == scan_hulls[0].volume_m3

    def mv(a):
        return a @ t[:3, :3].T + t[:3, 3]

    cap_m = np.c_[mv(cap[:, :3]), mv(cap[:, 3:6]), cap[:, 6]]
    d2 = kinect2hull.distances(moved, mv(pts), spheres=np.c_[mv(sph[:, :3]), sph[:, 3]],
                               capsules=cap_m)  # fmt: skip
    assert np.allclose(d2.distance, d.distance, atol=1e-9)
    h, h0 = moved[1], scan_hulls[1]
    res0 = h0.signed_distance_bound(h0.vertices)  # ~1e-10: the file's 1e-9 m rounding
    assert np.allclose(h.signed_distance_bound(h.vertices), res0, atol=1e-12)
    assert h.contains(h.centroid)[0]
    with pytest.raises(ConfigError, match="rotation"):
        scan_hulls[0].transformed(np.diag([1.0, 1.0, -1.0, 1.0]))


def test_save_hulls_formats_and_frame(scan_hulls, tmp_path):
    moved = scan_hulls.transformed(np.eye(4), frame="base")
    for name in ("a.json", "a.obj", "a.xml", "a.urdf", "a.glb", "a.scene"):
        assert kinect2hull.save_hulls(tmp_path / name, moved).is_file()
    back = kinect2hull.load_hulls(tmp_path / "a.json")
    assert back.frame == "base" and [h.id for h in back] == [h.id for h in scan_hulls]
    assert back.by_id(scan_hulls[0].id).n_points == scan_hulls[0].n_points
    with pytest.raises(ConfigError, match="unknown suffix"):
        kinect2hull.save_hulls(tmp_path / "a.stl", moved)


def test_import_is_light_and_control_is_reachable():
    import subprocess
    import sys

    code = (
        "import sys, kinect2hull; heavy = [m for m in ('numba', 'open3d', 'click', "
        "'kinect2hull.control', 'kinect2hull.collision', 'trimesh') if m in sys.modules];"
        " print(heavy); kinect2hull.control.controller('sliding')"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "[]"


def _readme_blocks() -> list[str]:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    start = text.index("## Using kinect2hull from Python")
    end = text.index("\n## ", start + 10)
    return re.findall(r"```python\n(.*?)```", text[start:end], flags=re.S)


def test_readme_python_examples_run(tmp_path, monkeypatch, capsys):
    blocks = _readme_blocks()
    assert len(blocks) >= 4
    (tmp_path / "data").symlink_to(ROOT / "data")
    monkeypatch.chdir(tmp_path)
    ns: dict = {}
    for block in blocks:
        exec(compile(block, "README.md", "exec"), ns)  # noqa: S102
    assert len(ns["hulls"]) >= 2 and np.isfinite(ns["d"].min_distance).all()
    assert ns["again"].frame == "base" and os.path.isfile("obstacles_base.urdf")
    assert ns["out"].qdot.shape == (6,) and ns["out"].status in ("ok", "infeasible")
    assert "base" in capsys.readouterr().out
