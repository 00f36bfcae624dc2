"""The perception commands through click's CliRunner: happy paths, determinism, and
every bad-input case giving one line, the right exit code and nothing written."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest
from click.testing import CliRunner

from kinect2hull import __version__
from kinect2hull.cli import main
from kinect2hull.exchange.hulls_json import read_hulls

ROOT = Path(__file__).resolve().parents[1]
SAMPLES = ROOT / "data" / "sample_scans"


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=False)


def assert_one_line_error(res, code, match, out_dir=None):
    assert res.exit_code == code, res.output + res.stderr
    # progress lines may precede it; the error itself is exactly one line
    lines = [ln for ln in res.stderr.strip().splitlines() if ln.startswith("error")]
    assert len(lines) == 1 and res.stderr.strip().endswith(lines[0]), res.stderr
    assert match in lines[0], lines[0]
    assert "Traceback" not in res.output + res.stderr
    if out_dir is not None:
        assert not Path(out_dir).exists() or not any(Path(out_dir).iterdir())


def test_version_and_help_on_every_command():
    assert __version__ in run("--version").output
    res = run("--help")
    assert res.exit_code == 0
    for name in main.commands:
        r = run(name, "--help")
        assert r.exit_code == 0, name
        assert "Usage:" in r.output


@pytest.fixture(scope="module")
def scan(tmp_path_factory):
    out = tmp_path_factory.mktemp("scan") / "out"
    res = run(
        "--json",
        "scan-to-hulls",
        SAMPLES / "box_bottle",
        "-o",
        out,
        "--no-preview",
        "--support-up",
        "0,0,1",
    )
    assert res.exit_code == 0, res.stderr
    return out, json.loads(res.stdout)


def test_scan_to_hulls_writes_hulls_for_box_and_bottle(scan):
    out, summary = scan
    hulls, meta = read_hulls(out / "hulls.json")
    assert meta["schema"] == "kinect2hull.hulls/2" and meta["frame"] == "world"
    assert sorted({h.object for h in hulls}) == [0, 1]
    scene = json.loads((SAMPLES / "box_bottle" / "scene.json").read_text())
    centres = {o["name"]: np.array(o["pose"])[:3, 3] for o in scene["objects"]}
    for h in hulls:  # every hull sits on a real object: no phantom from flying pixels
        d = min(np.linalg.norm(h.centroid[:2] - c[:2]) for c in centres.values())
        assert d < 0.08
        n = h.planes[:, :3]
        np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-9)
        assert h.contains(h.vertices, tol_m=1e-7).all()
    man = json.loads((out / "manifest.json").read_text())
    assert [s["name"] for s in man["stages"]] == ["ingest", "filter", "segment"]
    assert all(len(i["sha256"]) == 64 for i in man["inputs"])
    assert man["config"]["filter"]["support_up"] == [0.0, 0.0, 1.0]
    assert summary["objects"] == 2


def test_scan_to_hulls_is_deterministic(scan, tmp_path):
    out, _ = scan
    res = run(
        "scan-to-hulls",
        SAMPLES / "box_bottle",
        "-o",
        tmp_path,
        "--no-preview",
        "--support-up",
        "0,0,1",
    )
    assert res.exit_code == 0
    assert (tmp_path / "hulls.json").read_bytes() == (out / "hulls.json").read_bytes()


def test_stage_commands_chain(tmp_path):
    a, b, c = tmp_path / "a", tmp_path / "b", tmp_path / "c"
    assert run("ingest", SAMPLES / "box_bottle", "-o", a).exit_code == 0
    assert (a / "cloud.npz").is_file() and (a / "cloud.ply").is_file()
    res = run("--json", "filter", a / "cloud.npz", "-o", b, "--support-up", "0,0,1")
    assert res.exit_code == 0, res.stderr
    assert json.loads(res.stdout)["objects"] == 2
    res = run("segment", b / "objects.npz", "-o", c)
    assert res.exit_code == 0, res.stderr
    assert len(read_hulls(c / "hulls.json")[0]) >= 2


def test_real_frame_runs_end_to_end(tmp_path):
    res = run(
        "--json",
        "scan-to-hulls",
        SAMPLES / "pcl_milk_bottles" / "cloud.pcd",
        "-o",
        tmp_path,
        "--no-preview",
    )
    assert res.exit_code == 0, res.stderr
    assert json.loads(res.stdout)["objects"] >= 3  # milk carton and bottles


# ----------------------------------------------------------------------------- bad input
@pytest.fixture()
def frame(tmp_path):
    f = tmp_path / "frame"
    shutil.copytree(SAMPLES / "box_bottle", f)
    (f / "scene.json").unlink()
    return f


def test_missing_depth(frame, tmp_path):
    (frame / "depth.png").unlink()
    assert_one_line_error(
        run("scan-to-hulls", frame, "-o", tmp_path / "o"),
        1,
        "no depth image",
        tmp_path / "o",
    )


def test_truncated_depth(frame, tmp_path):
    data = (frame / "depth.png").read_bytes()
    (frame / "depth.png").write_bytes(data[: len(data) // 3])
    assert_one_line_error(
        run("scan-to-hulls", frame, "-o", tmp_path / "o"), 1, "depth.png", tmp_path / "o"
    )


def test_8bit_depth_is_wrong_dtype(frame, tmp_path):
    cv2.imwrite(str(frame / "depth.png"), np.full((480, 640), 100, np.uint8))
    assert_one_line_error(
        run("scan-to-hulls", frame, "-o", tmp_path / "o"), 1, "16-bit", tmp_path / "o"
    )


def test_size_not_matching_intrinsics(frame, tmp_path):
    cv2.imwrite(str(frame / "depth.png"), np.full((240, 320), 1000, np.uint16))
    assert_one_line_error(
        run("scan-to-hulls", frame, "-o", tmp_path / "o"), 1, "320x240", tmp_path / "o"
    )


def test_all_zero_depth(frame, tmp_path):
    cv2.imwrite(str(frame / "depth.png"), np.zeros((480, 640), np.uint16))
    assert_one_line_error(
        run("scan-to-hulls", frame, "-o", tmp_path / "o"),
        1,
        "no valid depth",
        tmp_path / "o",
    )


def test_malformed_camera_json_is_a_config_error(frame, tmp_path):
    (frame / "camera.json").write_text('{"width": 640, "height": 480, "fx": 525')
    assert_one_line_error(
        run("scan-to-hulls", frame, "-o", tmp_path / "o"),
        2,
        "camera.json",
        tmp_path / "o",
    )


def test_nan_in_cloud(tmp_path):
    p = tmp_path / "c.ply"
    p.write_text(
        "ply\nformat ascii 1.0\nelement vertex 5\nproperty float x\nproperty float y\n"
        "property float z\nend_header\n0 0 1\n0 1 1\nnan 0 1\n1 1 1\n1 0 1\n"
    )
    assert_one_line_error(
        run("scan-to-hulls", p, "-o", tmp_path / "o"), 1, "NaN", tmp_path / "o"
    )


def test_no_object_left(frame, tmp_path):
    res = run(
        "scan-to-hulls",
        frame,
        "-o",
        tmp_path / "o",
        "--workspace-min-m",
        "3,3,3",
        "--workspace-max-m",
        "4,4,4",
    )
    assert_one_line_error(res, 1, "left", tmp_path / "o")


def test_bad_option_value_is_usage_error(frame, tmp_path):
    res = run("scan-to-hulls", frame, "-o", tmp_path / "o", "--support-up", "0,1")
    assert res.exit_code == 2
    assert "expected 3" in res.stderr


def test_failure_keeps_earlier_results(scan, frame, tmp_path):
    out = tmp_path / "keep"
    shutil.copytree(scan[0], out)
    before = (out / "hulls.json").read_bytes()
    cv2.imwrite(str(frame / "depth.png"), np.zeros((480, 640), np.uint16))
    res = run("scan-to-hulls", frame, "-o", out)
    assert res.exit_code == 1
    assert (out / "hulls.json").read_bytes() == before
    assert not [p for p in out.iterdir() if p.name.endswith(".tmp")]


def test_bad_recipe(tmp_path):
    r = tmp_path / "r.toml"
    r.write_text('[input]\nframe = "x"\n[filter]\nvoxel_size = 0.01\n')
    res = run("run", r)
    assert_one_line_error(res, 2, "unknown key(s) voxel_size")
    r.write_text("[input\n")
    assert_one_line_error(run("run", r), 2, "not valid TOML")
    # a bad export format is caught before anything is computed or written
    r.write_text(f'[input]\nframe = "{SAMPLES / "box_bottle"}"\n'
                 f'[output]\ndir = "{tmp_path / "o"}"\nformats = ["stl"]\n')
    assert_one_line_error(run("run", r), 2, "unknown format(s) stl", tmp_path / "o")


def test_synth_is_seeded(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    assert run("synth", "-o", a, "--seed", "3").exit_code == 0
    assert run("--seed", "3", "synth", "-o", b).exit_code == 0
    assert (a / "depth.png").read_bytes() == (b / "depth.png").read_bytes()
    scene = json.loads((a / "scene.json").read_text())
    assert [o["name"] for o in scene["objects"]] == ["box", "bottle"]
