"""Batch processing: sequence layouts, local pool vs Dask, resume after SIGKILL, bad
frames isolated, stable ids, and a seeded fuzz of ingest and batch inputs."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from kinect2hull.cli import main
from kinect2hull.config import IngestConfig
from kinect2hull.errors import Kinect2HullError
from kinect2hull.exchange.sequence import discover_frames
from kinect2hull.pipeline import FrameInput, load_frame, resolve_frame

ROOT = Path(__file__).resolve().parents[1]
SAMPLES = ROOT / "data" / "sample_scans"
SEQ = SAMPLES / "box_bottle_seq"


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=False)


@pytest.fixture(scope="module")
def seq4(tmp_path_factory):
    """The first 4 frames of the sample sequence."""
    d = tmp_path_factory.mktemp("seq4")
    for f in sorted(SEQ.glob("frame_*"))[:4]:
        shutil.copytree(f, d / f.name)
    return d


@pytest.fixture(scope="module")
def local_run(seq4, tmp_path_factory):
    out = tmp_path_factory.mktemp("local")
    res = run("--json", "batch", seq4, "-o", out, "--workers", "2")
    assert res.exit_code == 0, res.stderr
    return out, json.loads(res.stdout)


def _hull_files(out: Path) -> dict[str, bytes]:
    return {
        p.parent.name: p.read_bytes()
        for p in sorted((out / "frames").glob("*/hulls.json"))
    }


def test_local_pool_processes_every_frame(local_run):
    out, summary = local_run
    assert summary["n_ok"] == 4 and summary["n_failed"] == 0
    assert len(_hull_files(out)) == 4
    assert (out / "summary.json").is_file()


def test_dask_localcluster_matches_the_local_pool(local_run, seq4, tmp_path):
    pytest.importorskip("dask.distributed")
    res = run("batch", seq4, "-o", tmp_path, "--engine", "dask", "--workers", "2")
    assert res.exit_code == 0, res.stderr
    assert _hull_files(tmp_path) == _hull_files(local_run[0])


def test_object_ids_are_stable_across_frames(local_run):
    out, _ = local_run
    scene = json.loads((SEQ / "frame_000" / "scene.json").read_text())
    truth = {o["name"]: np.array(o["pose"])[:2, 3] for o in scene["objects"]}
    seen: dict[str, set] = {"box": set(), "bottle": set()}
    for f in sorted((out / "frames").glob("*/hulls.json")):
        for h in json.loads(f.read_text())["hulls"]:
            c = np.array(h["centroid"])[:2]
            name = min(truth, key=lambda n: np.linalg.norm(truth[n] - c))
            seen[name].add(h["id"].split("-")[0])
    assert seen["box"] and seen["bottle"]
    assert len(seen["box"]) == 1 and len(seen["bottle"]) == 1
    assert seen["box"] != seen["bottle"]


def test_rerun_skips_finished_frames_and_force_recomputes(local_run, seq4, tmp_path):
    out = tmp_path / "o"
    shutil.copytree(local_run[0], out)
    res = run("--json", "batch", seq4, "-o", out)
    s = json.loads(res.stdout)
    assert s["n_cached"] == 4 and s["n_ok"] == 0
    res = run("--json", "batch", seq4, "-o", out, "--force")
    assert json.loads(res.stdout)["n_ok"] == 4
    assert _hull_files(out) == _hull_files(local_run[0])


def test_sigkill_then_resume_gives_the_complete_identical_set(local_run, seq4, tmp_path):
    out = tmp_path / "killed"
    env = dict(os.environ, OMP_NUM_THREADS="1")
    cmd = [
        sys.executable,
        "-m",
        "kinect2hull",
        "batch",
        str(seq4),
        "-o",
        str(out),
        "--workers",
        "1",
    ]
    proc = subprocess.Popen(
        cmd,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    deadline = time.time() + 120
    done_glob = "[!.]*/manifest.json"  # not the temporary folder of a frame in progress
    while time.time() < deadline and not list((out / "frames").glob(done_glob)):
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    finished = list((out / "frames").glob(done_glob))
    assert 1 <= len(finished) < 4
    assert not (out / "summary.json").exists()
    res = run("--json", "batch", seq4, "-o", out)
    assert res.exit_code == 0, res.stderr
    s = json.loads(res.stdout)
    assert s["n_cached"] >= 1 and s["n_cached"] + s["n_ok"] == 4
    assert _hull_files(out) == _hull_files(local_run[0])
    assert not list(out.rglob("*.tmp"))


def test_corrupted_frame_is_reported_and_the_rest_succeed(seq4, tmp_path):
    seq = tmp_path / "seq"
    shutil.copytree(seq4, seq)
    bad = sorted(seq.iterdir())[1] / "depth.png"
    bad.write_bytes(bad.read_bytes()[:500])
    out = tmp_path / "o"
    res = run("--json", "batch", seq, "-o", out)
    assert res.exit_code == 1
    s = json.loads(res.stdout)
    assert s["n_failed"] == 1 and s["n_ok"] == 3
    failed = [r for r in s["frames"] if r["status"] == "failed"][0]
    assert "depth.png" in failed["error"] and "\n" not in failed["error"]
    assert "Traceback" not in res.stderr
    assert res.stderr.strip().splitlines()[-1].startswith("error: 1 of 4 frame(s) failed")
    # fail-fast stops there
    res = run("--json", "batch", seq, "-o", tmp_path / "ff", "--fail-fast")
    s = json.loads(res.stdout)
    assert res.exit_code == 1 and s["n_not_run"] == 2


def _tum_folder(tmp_path: Path, assoc: bool) -> Path:
    d = tmp_path / ("tum_assoc" if assoc else "tum")
    (d / "depth").mkdir(parents=True)
    (d / "rgb").mkdir()
    src = SAMPLES / "tum_fr2_desk"
    ts = ["1311868164.338541", "1311868165.409979"]
    for t in ts:
        shutil.copy(src / "depth.png", d / "depth" / f"{t}.png")
        shutil.copy(src / "color.png", d / "rgb" / f"{float(t) + 0.01:.6f}.png")
    if assoc:
        (d / "associations.txt").write_text(
            "".join(
                f"{float(t) + 0.01:.6f} rgb/{float(t) + 0.01:.6f}.png {t} depth/{t}.png\n"
                for t in ts
            )
        )
    else:
        (d / "depth.txt").write_text(
            "# depth\n" + "".join(f"{t} depth/{t}.png\n" for t in ts)
        )
        (d / "rgb.txt").write_text(
            "".join(f"{float(t) + 0.01:.6f} rgb/{float(t) + 0.01:.6f}.png\n" for t in ts)
        )
    return d


@pytest.mark.parametrize("assoc", [False, True])
def test_tum_sequences(tmp_path, assoc):
    frames = discover_frames(_tum_folder(tmp_path, assoc))
    assert [f.frame_id for f in frames] == ["1311868164.338541", "1311868165.409979"]
    assert all(f.color is not None for f in frames)
    cloud = load_frame(
        FrameInput(
            depth=frames[0].depth, color=frames[0].color, camera_doc=frames[0].camera_doc
        ),
        IngestConfig(),
    )
    assert frames[0].camera_doc["depth_scale"] == 5000.0
    assert 0.5 < np.median(cloud.depth_m[cloud.depth_m > 0]) < 2.5


def test_numbered_pairs_with_one_camera(tmp_path):
    for i, f in enumerate(sorted(SEQ.glob("frame_*"))[:2]):
        shutil.copy(f / "depth.png", tmp_path / f"depth_{i:03d}.png")
        shutil.copy(f / "color.png", tmp_path / f"color_{i:03d}.png")
    shutil.copy(SEQ / "frame_000" / "camera.json", tmp_path / "camera.json")
    frames = discover_frames(tmp_path)
    assert [f.frame_id for f in frames] == ["000", "001"]
    assert frames[1].color.name == "color_001.png"


def test_empty_or_missing_sequence(tmp_path):
    res = run("batch", tmp_path, "-o", tmp_path / "o")
    assert res.exit_code == 1 and "no frames found" in res.stderr
    res = run("batch", tmp_path / "nope", "-o", tmp_path / "o")
    assert res.exit_code == 1 and "not found" in res.stderr


# ------------------------------------------------------------------------------- fuzzing
def _mutations(rng: np.random.Generator, data: bytes) -> bytes:
    kind = rng.integers(0, 5)
    b = bytearray(data)
    if kind == 0:  # truncate
        return bytes(b[: int(rng.integers(0, len(b)))])
    if kind == 1:  # garble bytes
        for i in rng.integers(0, len(b), size=int(rng.integers(1, 64))):
            b[i] = int(rng.integers(0, 256))
        return bytes(b)
    if kind == 2:  # wrong header
        return (
            b"\x89PNX" + bytes(b[4:])
            if rng.random() < 0.5
            else b"garbage" + bytes(b[:100])
        )
    if kind == 3:  # empty
        return b""
    return bytes(b[: len(b) // 2]) + bytes(b[: len(b) // 2])


_CAM_OK = '{"width": 640, "height": 480, "fx": 525, "fy": 525, "cx": 1, "cy": 1}'
_CAMERA_MUTATIONS = [
    '{"width": 640}',
    "[]",
    "null",
    '{"width": "640", "height": 480, "fx": 1, "fy": 1, "cx": 0, "cy": 0}',
    '{"width": 640, "height": 480, "fx": NaN, "fy": 1, "cx": 0, "cy": 0}',
    "{",
    "",
    _CAM_OK[:-1] + ', "depth_scale": 0}',
    _CAM_OK[:-1] + ', "camera_to_world": [1,2]}',
    _CAM_OK[:-1] + ', "camera_to_world": "x"}',
    '{"width": 1e400, "height": 480, "fx": 525, "fy": 525, "cx": 1, "cy": 1}',
    '{"width": 640, "height": 480, "intrinsic_matrix": [1, 2, 3]}',
]


def test_fuzz_ingest_gives_clear_errors_only(tmp_path):
    rng = np.random.default_rng(1234)
    src = SAMPLES / "box_bottle"
    depth, color = (src / "depth.png").read_bytes(), (src / "color.png").read_bytes()
    camera = (src / "camera.json").read_text()
    ply_ok = (
        "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\n"
        "property float z\nend_header\n0 0 1\n0 1 1\n1 1 1\n1 0 1\n"
    )
    n_cases, n_errors = 0, 0
    for i in range(240):
        d = tmp_path / f"f{i}"
        d.mkdir()
        kind = i % 4
        (d / "depth.png").write_bytes(depth)
        (d / "color.png").write_bytes(color)
        (d / "camera.json").write_text(camera)
        if kind == 0:
            (d / "depth.png").write_bytes(_mutations(rng, depth))
        elif kind == 1:
            (d / "color.png").write_bytes(_mutations(rng, color))
        elif kind == 2:
            (d / "camera.json").write_text(_CAMERA_MUTATIONS[i % len(_CAMERA_MUTATIONS)])
        else:
            text = ply_ok.replace(
                "0 1 1", rng.choice(["nan 1 1", "inf 0 0", "0 1", "a b c"])
            )
            if rng.random() < 0.3:
                text = text[: int(rng.integers(10, len(text)))]
            (d / "c.ply").write_text(text)
        n_cases += 1
        try:
            inp = resolve_frame(d / "c.ply" if kind == 3 else d)
            load_frame(inp, IngestConfig())
        except Kinect2HullError as exc:
            n_errors += 1
            msg = str(exc)
            assert msg and "\n" not in msg
    assert n_cases >= 200
    assert n_errors >= 150  # most mutations must be detected; none may crash


def test_fuzz_batch_never_tracebacks(tmp_path):
    rng = np.random.default_rng(99)
    seq = tmp_path / "seq"
    src = sorted(SEQ.glob("frame_*"))[0]
    for i in range(6):
        f = seq / f"frame_{i:03d}"
        shutil.copytree(src, f)
        (f / "scene.json").unlink()
        if i % 2:
            (f / "depth.png").write_bytes(_mutations(rng, (f / "depth.png").read_bytes()))
    (seq / "frame_004" / "camera.json").write_text("{")
    res = run("--json", "batch", seq, "-o", tmp_path / "o", "--workers", "1")
    assert "Traceback" not in res.stderr + res.stdout
    s = json.loads(res.stdout)
    assert s["n_failed"] >= 3 and s["n_ok"] >= 1
    assert res.exit_code == 1
