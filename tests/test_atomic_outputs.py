"""Whole output sets through the CLI (issue 16 "Why" cases): a rerun replaces the old
set as a whole, output folders and inputs are checked before any work with one line,
an empty scene is a valid empty hull set (--require-objects for the old error), batch
frames keep hulls.json, frame_hulls.json and manifest consistent and summary.json keeps
cached frames' figures."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest
from click.testing import CliRunner

from kinect2hull.cli import main
from kinect2hull.exchange.atomic import SET_MARKER
from kinect2hull.exchange.hulls_json import read_hulls

ROOT = Path(__file__).resolve().parents[1]
SAMPLES = ROOT / "data" / "sample_scans"
FRAME = SAMPLES / "box_bottle"


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=False)


def one_error(res, code: int, match: str) -> str:
    assert res.exit_code == code, (res.exit_code, res.stderr)
    lines = [ln for ln in res.stderr.strip().splitlines() if ln.startswith("error")]
    assert len(lines) == 1 and res.stderr.strip().endswith(lines[0]), res.stderr
    assert match in lines[0] and "internal error" not in lines[0], lines[0]
    assert "Traceback" not in res.stderr
    return lines[0]


def _files(folder: Path) -> set[str]:
    return {p.name for p in folder.iterdir() if p.name != SET_MARKER}


def test_rerun_replaces_the_whole_set(tmp_path):
    out = tmp_path / "out"
    assert run("scan-to-hulls", FRAME, "-o", out).exit_code == 0
    assert _files(out) == {"hulls.json", "objects.ply", "preview.png", "manifest.json"}
    (out / "my_notes.txt").write_text("kept")
    res = run(
        "scan-to-hulls", FRAME, "-o", out, "--no-preview", "--voxel-size-m", "0.006"
    )
    assert res.exit_code == 0, res.stderr
    # the old preview.png belonged to the old set: gone, not mixed with the new one
    assert _files(out) == {"hulls.json", "objects.ply", "manifest.json", "my_notes.txt"}
    man = json.loads((out / "manifest.json").read_text())
    assert man["config"]["filter"]["voxel_size_m"] == 0.006
    assert not list(tmp_path.glob(".out.k2h-*"))


def test_output_folder_that_is_a_file_fails_before_any_work(tmp_path):
    f = tmp_path / "taken"
    f.write_text("x")
    res = run("-v", "scan-to-hulls", FRAME, "-o", f)
    one_error(res, 2, "output folder is a file")
    assert "ingest:" not in res.stderr and f.read_text() == "x"
    one_error(run("ingest", FRAME, "-o", f / "sub"), 2, "is a file")
    seq = tmp_path / "seq"
    shutil.copytree(SAMPLES / "box_bottle_seq" / "frame_000", seq / "frame_000")
    one_error(run("batch", seq, "-o", f), 2, "output folder is a file")


def test_unwritable_output_folder_fails_before_any_work():
    res = run("-v", "scan-to-hulls", FRAME, "-o", "/sys/k2h-out")
    one_error(res, 1, "not writable")
    assert "ingest:" not in res.stderr


@pytest.mark.parametrize(
    "args, match",
    [
        (["filter", "{t}/none/cloud.npz", "-o", "{t}/o"], "cloud.npz: file not found"),
        (["segment", "{t}/none.npz", "-o", "{t}/o"], "none.npz: file not found"),
        (
            [
                "ingest",
                "--depth",
                "{t}/d.png",
                "--camera",
                f"{FRAME}/camera.json",
                "-o",
                "{t}/o",
            ],
            "d.png: file not found (--depth)",
        ),
        (["ingest", "--depth", "{t}", "--camera", "{t}/c.json", "-o", "{t}/o"], "folder"),
    ],
)
def test_missing_inputs_are_one_line(tmp_path, args, match):
    res = run(*[a.format(t=tmp_path) for a in args])
    one_error(res, 1, match)
    assert not (tmp_path / "o").exists()


# --------------------------------------------------------------------------- empty scenes
def _plane_depth(camera: dict, z_world: float) -> np.ndarray:
    """uint16 depth image of the world plane z = z_world seen by `camera` (0 where the
    plane is behind the camera or out of range)."""
    w, h = camera["width"], camera["height"]
    c2w = np.array(camera["camera_to_world"])
    u, v = np.meshgrid(np.arange(w), np.arange(h))
    rays = np.stack(
        [(u - camera["cx"]) / camera["fx"], (v - camera["cy"]) / camera["fy"]]
    )
    d_cam = np.concatenate([rays, np.ones((1, h, w))]).reshape(3, -1)
    d_world = c2w[:3, :3] @ d_cam
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (z_world - c2w[2, 3]) / d_world[2]
    t = np.where((t > 0.5) & (t < 3.5), t, 0.0)  # depth along the optical axis, m
    return np.round(t * camera["depth_scale"]).astype(np.uint16).reshape(h, w)


@pytest.fixture(scope="module")
def empty_frames(tmp_path_factory):
    root = tmp_path_factory.mktemp("empty")
    cam = json.loads((FRAME / "camera.json").read_text())
    table = root / "table"  # an empty table: the plane z = 0 of the world
    table.mkdir()
    shutil.copy(FRAME / "camera.json", table / "camera.json")
    cv2.imwrite(str(table / "depth.png"), _plane_depth(cam, 0.0))
    wall = root / "wall"  # a blank wall facing the camera at 1.5 m
    wall.mkdir()
    shutil.copy(FRAME / "camera.json", wall / "camera.json")
    cv2.imwrite(
        str(wall / "depth.png"), np.full((cam["height"], cam["width"]), 1500, np.uint16)
    )
    return {"table": table, "wall": wall}


@pytest.mark.parametrize("kind", ["table", "wall"])
def test_empty_scene_is_an_empty_hull_set_with_a_warning(empty_frames, tmp_path, kind):
    out = tmp_path / "out"
    # a stale set from a scene with objects must not survive
    assert run("scan-to-hulls", FRAME, "-o", out, "--no-preview").exit_code == 0
    res = run("--json", "scan-to-hulls", empty_frames[kind], "-o", out)
    assert res.exit_code == 0, res.stderr
    assert "warning:" in res.stderr and "empty scene" in res.stderr
    summary = json.loads(res.stdout)
    assert summary["hulls"] == [] and summary["objects"] == 0 and summary["warnings"]
    hulls, meta = read_hulls(out / "hulls.json")
    assert hulls == [] and "empty scene" in meta["warnings"][0]
    assert (out / "preview.png").exists() and (out / "objects.ply").exists()
    assert run("check", out / "hulls.json", "--sphere", "0,0,0,0.1").exit_code == 0
    res = run(
        "scan-to-hulls", empty_frames[kind], "-o", tmp_path / "o2", "--require-objects"
    )
    one_error(res, 1, "--require-objects")
    assert not (tmp_path / "o2").exists()


def test_staged_commands_on_an_empty_scene(empty_frames, tmp_path):
    out = tmp_path / "s"
    assert run("ingest", empty_frames["table"], "-o", out).exit_code == 0
    res = run("filter", out / "cloud.npz", "-o", out)
    assert res.exit_code == 0 and "empty scene" in res.stderr, res.stderr
    one_error(
        run("filter", out / "cloud.npz", "-o", out, "--require-objects"), 1, "scene"
    )
    res = run("segment", out / "objects.npz", "-o", out, "--preview")
    assert res.exit_code == 0 and "empty scene" in res.stderr, res.stderr
    assert read_hulls(out / "hulls.json")[0] == []
    assert _files(out) >= {"cloud.npz", "objects.npz", "hulls.json", "preview.png"}


# --------------------------------------------------------------------------- batch
def test_batch_frames_are_consistent_sets_and_cached_figures_are_kept(tmp_path):
    seq = tmp_path / "seq"
    for f in sorted((SAMPLES / "box_bottle_seq").glob("frame_*"))[:2]:
        shutil.copytree(f, seq / f.name)
    out = tmp_path / "out"
    first = run("--json", "batch", seq, "-o", out)
    assert first.exit_code == 0, first.stderr
    again = run("--json", "batch", seq, "-o", out)
    assert again.exit_code == 0, again.stderr
    rows0, rows1 = json.loads(first.stdout)["frames"], json.loads(again.stdout)["frames"]
    assert [r["status"] for r in rows1] == ["cached", "cached"]
    for r0, r1 in zip(rows0, rows1, strict=True):
        for key in ("objects", "hulls", "points", "timings_s", "seconds"):
            assert r1[key] == r0[key], key  # the figures of the run that computed it
    for fdir in sorted((out / "frames").iterdir()):
        assert _files(fdir) == {"hulls.json", "frame_hulls.json", "manifest.json"}
        local, _ = read_hulls(fdir / "frame_hulls.json")
        tracked, meta = read_hulls(fdir / "hulls.json")
        assert meta["ids"] == "tracked"
        assert [h.meta["frame_id"] for h in tracked] == [h.id for h in local]
        for a, b in zip(local, tracked, strict=True):
            assert np.array_equal(a.vertices, b.vertices)
        man = json.loads((fdir / "manifest.json").read_text())
        assert set(man["outputs"]) == {"hulls.json", "frame_hulls.json"}
        assert man["frame_result"]["hulls"] == len(tracked)


def test_run_writes_hulls_and_exports_as_one_set(tmp_path):
    recipe = tmp_path / "r.toml"
    out = tmp_path / "out"
    body = f'[input]\nframe = "{FRAME}"\n[output]\ndir = "{out}"\npreview = false\n'
    recipe.write_text(body + 'formats = ["obj"]\n')
    res = run("--json", "run", recipe)
    assert res.exit_code == 0, res.stderr
    assert json.loads(res.stdout)["exports"] == [str(out / "hulls.obj")]
    assert {"hulls.json", "hulls.obj", "manifest.json"} <= _files(out)
    recipe.write_text(body + 'formats = ["mjcf"]\n')
    assert run("run", recipe).exit_code == 0
    assert "hulls.obj" not in _files(out) and "hulls.xml" in _files(out)
