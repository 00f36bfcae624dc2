"""`kinect2hull check` through click's CliRunner: distances, exit codes 0/4/1/2, JSON,
every points-file format, the robot option and the fcl backend."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

from kinect2hull.cli import main
from kinect2hull.exchange.clouds import write_ply
from kinect2hull.exchange.hulls_json import write_hulls
from kinect2hull.exchange.points_file import read_points
from kinect2hull.hulls import hull_from_points

CUBE = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float) * 0.2


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=False)


@pytest.fixture()
def hulls_file(tmp_path):
    path = tmp_path / "hulls.json"
    write_hulls(
        path,
        [
            hull_from_points(CUBE + [0.5, 0.0, 0.0], "boxA", 0),
            hull_from_points(CUBE + [0.0, 0.6, 0.1], "boxB", 1),
        ],
    )
    return path


def error_line(res) -> str:
    lines = [ln for ln in res.stderr.strip().splitlines() if ln.startswith("error")]
    assert len(lines) == 1, res.stderr
    assert "Traceback" not in res.output + res.stderr
    return lines[0]


def test_clear_and_colliding_exit_codes(hulls_file, tmp_path):
    clear = run("check", hulls_file, "--sphere", "0.3,0.1,0.1,0.05")
    assert clear.exit_code == 0, clear.output + clear.stderr
    assert "sphere[0]" in clear.stdout and "d=+0.150000 m" in clear.stdout
    assert "clear" in clear.stdout and "0 colliding" in clear.stdout
    hit = run("check", hulls_file, "--capsule", "0,0.1,0.1,0.55,0.1,0.1,0.01")
    assert hit.exit_code == 4
    assert "COLLIDES" in hit.stdout
    assert "collide" in error_line(hit) and "boxA" in error_line(hit)


def test_json_pairs_and_witness_points(hulls_file):
    res = run("--json", "check", hulls_file, "--sphere", "0.3,0.1,0.1,0.05", "--sphere",
              "0.6,0.1,0.1,0.0")  # fmt: skip
    assert res.exit_code == 4
    doc = json.loads(res.stdout)
    assert doc["n_colliding"] == 1 and doc["clear"] is False
    by_name = {(p["primitive"], p["hull"]): p for p in doc["pairs"]}
    inside = by_name[("sphere[1]", "boxA")]
    assert inside["distance_m"] == pytest.approx(-0.1, abs=1e-12)
    assert inside["collides"] is True
    out = by_name[("sphere[0]", "boxA")]
    assert out["distance_m"] == pytest.approx(0.15, abs=1e-12)
    np.testing.assert_allclose(out["point_robot"], [0.35, 0.1, 0.1], atol=1e-12)
    np.testing.assert_allclose(out["point_hull"], [0.5, 0.1, 0.1], atol=1e-12)
    np.testing.assert_allclose(out["normal"], [-1, 0, 0], atol=1e-12)
    sym = json.loads(
        run("--json", "check", hulls_file, "--sphere", "0.1,0.4,0.2,0.05").stdout
    )
    assert sym["pairs"][0]["distance_m"] == pytest.approx(0.15, abs=1e-12)
    # the command's own --json flag means the same
    again = run("check", hulls_file, "--sphere", "0.3,0.1,0.1,0.05", "--json")
    assert json.loads(again.stdout)["clear"] is True


@pytest.mark.parametrize("suffix", [".npy", ".csv", ".txt", ".ply"])
def test_points_files(hulls_file, tmp_path, suffix):
    pts = np.array([[0.3, 0.1, 0.1], [0.9, 0.1, 0.1], [0.1, 0.9, 0.2]])
    path = tmp_path / f"p{suffix}"
    if suffix == ".npy":
        np.save(path, pts)
    elif suffix == ".ply":
        write_ply(path, pts)
    else:
        sep = "," if suffix == ".csv" else " "
        lines = ["x,y,z", "# a comment", ""] + [sep.join(map(str, p)) for p in pts]
        path.write_text("\n".join(lines) + "\n")
    np.testing.assert_allclose(read_points(path), pts, atol=1e-6)
    res = run("--json", "check", hulls_file, "--points", path, "--activation-m", "0.25")
    assert res.exit_code == 0, res.output + res.stderr
    doc = json.loads(res.stdout)
    d = sorted(round(p["distance_m"], 6) for p in doc["pairs"])
    assert d == [0.1, 0.2, 0.2]


def test_activation_limits_the_report(hulls_file):
    far = run("--json", "check", hulls_file, "--sphere", "3,3,3,0.1")
    assert far.exit_code == 0 and json.loads(far.stdout)["n_pairs_reported"] == 0
    res = run(
        "--json", "check", hulls_file, "--sphere", "3,3,3,0.1", "--activation-m", "10"
    )
    assert json.loads(res.stdout)["n_pairs_reported"] == 2


def test_fcl_backend_agrees(hulls_file):
    # (a sphere centred exactly in front of boxB's face centre, 0.1,0.4,0.2, makes
    # python-fcl's GJK stop at a vertex: 0.1949 instead of 0.15; ours is exact there,
    # see test_json_pairs_and_witness_points; an off-centre sphere is used here)
    args = ("--json", "check", hulls_file, "--capsule", "0,0,0,0.45,0.1,0.1,0.01",
            "--sphere", "0.13,0.4,0.21,0.05")  # fmt: skip
    a = json.loads(run(*args).stdout)
    b = json.loads(run(*args, "--backend", "fcl").stdout)
    assert [p["hull"] for p in a["pairs"]] == [p["hull"] for p in b["pairs"]]
    for p, q in zip(a["pairs"], b["pairs"], strict=True):
        assert p["distance_m"] == pytest.approx(q["distance_m"], abs=1e-9)


def test_robot_option(hulls_file):
    q = "4.8,2.9,1.0,4.2,1.4,1.3"
    res = run("--json", "check", hulls_file, "--robot", "jaco", "--q", q,
              "--robot-base", "0.5,0.3,0", "--activation-m", "1.0")  # fmt: skip
    assert res.exit_code in (0, 4), res.stderr
    doc = json.loads(res.stdout)
    names = {p["primitive"] for p in doc["pairs"]}
    assert any(n.startswith("jaco.capsule[") for n in names)
    assert any(n.startswith("jaco.point[") for n in names)
    # a robot standing inside a box collides
    res = run(
        "check", hulls_file, "--robot", "jaco", "--q", q, "--robot-base", "0.6,0.1,0"
    )
    assert res.exit_code == 4 and "collide" in error_line(res)


@pytest.mark.parametrize(
    "args, code, match",
    [
        (("--sphere", "1,2,3"), 2, "--sphere: expected 4"),
        (("--sphere", "1,2,3,-1"), 2, "radius must be >= 0"),
        (("--capsule", "1,2,3,4,5,6"), 2, "--capsule: expected 7"),
        (("--sphere", "0,0,0,1", "--activation-m", "-1"), 2, "--activation-m"),
        ((), 2, "give --points"),
        (("--robot", "jaco"), 2, "--q"),
        (("--robot", "jaco", "--q", "1,2,3"), 2, "--q: expected 6"),
        (("--q", "1,2,3,4,5,6", "--sphere", "0,0,0,1"), 2, "only meaningful"),
        (("--points", "missing.npy"), 1, "not found"),
    ],
)
def test_bad_inputs(hulls_file, tmp_path, args, code, match):
    res = run("check", hulls_file, *args)
    assert res.exit_code == code, res.output + res.stderr
    assert match in error_line(res)


def test_bad_files(hulls_file, tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("1,2,3\n4,5\n")
    res = run("check", hulls_file, "--points", bad)
    assert res.exit_code == 1 and "bad.csv:2: expected 3 numbers" in error_line(res)
    odd = tmp_path / "p.xyz"
    odd.write_text("1 2 3\n")
    res = run("check", hulls_file, "--points", odd)
    assert res.exit_code == 1 and "unsupported points format" in error_line(res)
    res = run("check", tmp_path / "nohulls.json", "--sphere", "0,0,0,1")
    assert res.exit_code == 1 and "not found" in error_line(res)
    nan = tmp_path / "nan.npy"
    np.save(nan, np.array([[0.0, np.nan, 0.0]]))
    res = run("check", hulls_file, "--points", nan)
    assert res.exit_code == 1 and "NaN" in error_line(res)


def test_help_documents_exit_codes():
    res = run("check", "--help")
    assert res.exit_code == 0
    assert "4 something collides" in res.stdout and "0 nothing collides" in res.stdout
