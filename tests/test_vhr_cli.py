"""`kinect2hull twin-arms`: outputs, metrics and one-line usage errors."""

from __future__ import annotations

import json

from click.testing import CliRunner

from kinect2hull.cli import main


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=False)


def one_line_error(res, code, match):
    assert res.exit_code == code, res.output
    lines = [ln for ln in res.stderr.strip().splitlines() if ln]
    assert len(lines) == 1 and lines[0].startswith("error") and match in lines[0], lines
    assert "Traceback" not in res.output


def test_paper_outputs(tmp_path):
    out = tmp_path / "paper"
    res = run("twin-arms", "-o", out)
    assert res.exit_code == 0, res.output
    assert "min distance" in res.stdout
    m = json.loads((out / "metrics.json").read_text())
    assert m["min_distance_m"] >= m["safety_distance_m"] == 0.2
    assert m["validation"]["fcl"]["min_wire_distance_m"] >= 0.2
    for name in ("fig4_paths_xy.png", "fig5_distance.png", "fig6_z_robot2.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    head = (out / "trajectory.csv").read_text().splitlines()
    assert head[0].startswith("t_s,distance_m,d_xy_m,r1_phi_rad")
    assert len(head) == 402  # 4 s at 10 ms + header
    assert not list(out.glob(".*.tmp"))


def test_paper_without_vhr_collides(tmp_path):
    res = run("--json", "twin-arms", "-o", tmp_path / "n", "--no-vhr")
    assert res.exit_code == 0, res.output
    m = json.loads(res.stdout)
    assert m["vhr"] is False and m["min_distance_m"] < 0.05


def test_random_small_matrix_with_seed(tmp_path):
    out = tmp_path / "r"
    res = run(
        "twin-arms", "-o", out, "--scenario", "random", "--runs", "3", "--seed", "4"
    )
    assert res.exit_code == 0, res.output
    m = json.loads((out / "metrics.json").read_text())
    assert m["seed"] == 4 and m["runs"] == 3 and m["summary"]["n"] == 3
    assert m["summary"]["with_vhr"]["n_below_safety"] == 0
    assert len((out / "runs.csv").read_text().splitlines()) == 4
    # the group's --seed is used when the command has none
    res2 = run(
        "--seed",
        "4",
        "twin-arms",
        "-o",
        tmp_path / "r2",
        "--scenario",
        "random",
        "--runs",
        "3",
    )
    assert res2.exit_code == 0, res2.output
    assert (
        json.loads((tmp_path / "r2" / "metrics.json").read_text())["summary"]
        == m["summary"]
    )


def test_bad_options_are_one_line_usage_errors(tmp_path):
    one_line_error(
        run("twin-arms", "-o", tmp_path / "x", "--scenario", "nope"), 2, "--scenario"
    )
    one_line_error(run("twin-arms", "-o", tmp_path / "x", "--runs", "0"), 2, "--runs")
    one_line_error(run("twin-arms", "-o", tmp_path / "x", "--runs", "many"), 2, "--runs")
    (tmp_path / "file").write_text("x")
    one_line_error(run("twin-arms", "-o", tmp_path / "file"), 2, "not a folder")
    assert not (tmp_path / "x").exists()
