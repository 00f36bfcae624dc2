"""Replay of the box-bottle demo: no penetration, contour following, baselines."""

import subprocess
import sys

import numpy as np
import pytest

from kinect2hull.errors import ConfigError
from kinect2hull.exchange.hulls_json import read_hulls
from kinect2hull.exchange.replay_plots import write_arm_gif, write_replay_png
from kinect2hull.exchange.trajectory_csv import read_trajectory_csv, write_trajectory_csv
from kinect2hull.hulls import Hull
from kinect2hull.replay_stage import replay_runs, run_replay
from kinect2hull.robots import get_robot
from kinect2hull.sim import replay as sim

CLEARANCE = 0.02


@pytest.fixture(scope="module")
def hulls(tmp_path_factory):
    out = tmp_path_factory.mktemp("scan")
    cmd = [sys.executable, "-m", "kinect2hull", "scan-to-hulls",
           "data/sample_scans/box_bottle", "-o", str(out), "--support-up", "0,0,1",
           "--no-preview"]  # fmt: skip
    subprocess.run(cmd, check=True, capture_output=True)
    return read_hulls(out / "hulls.json")[0]  # the sample scan


@pytest.fixture(scope="module")
def runs(hulls):
    # the short script (first object's contour); servo given a bit more time than
    # sliding needs, to show it stalls rather than being slow
    _, r1, m1 = replay_runs(hulls, ("sliding", "spring-damper"), phases="first")
    _, r2, m2 = replay_runs(hulls, ("servo",), phases="first", max_time_s=45.0)
    return {**r1, **r2}, {**m1, **m2}


def test_script_from_the_hulls(hulls):
    model = sim.demo_model()
    script = sim.build_script(model, hulls)
    kinds = [p.kind for p in script.phases]
    assert kinds.count("contour") == 3  # box, bottle, both
    assert script.skipped == ()
    assert script.contours == ("object0", "object1", "all")
    assert script.start_clearance_m >= CLEARANCE + 0.005
    # an object far out of reach is reported and skipped, the rest kept
    far = hulls[0].vertices + np.array([1.5, 0.0, 0.0])
    extra = Hull("far", 9, far, hulls[0].faces, hulls[0].planes, far.mean(0), 0.0, 0, {})
    script = sim.build_script(model, [*hulls, extra])
    skipped9 = [s for s in script.skipped if s["object"] == 9]
    assert len(skipped9) == 1 and "whole contour unreachable" in skipped9[0]["reason"]
    assert [p.kind for p in script.phases].count("contour") >= 3


def test_sliding_never_penetrates_and_follows_the_contour(runs):
    run, m = runs[0]["sliding"], runs[1]["sliding"]
    assert m["penetrations"] == 0
    assert run.min_all_m.min() >= 0.0
    assert m["min_clearance_m"] >= CLEARANCE - 0.001
    assert m["start_clearance_m"] >= CLEARANCE  # the start is outside the band
    assert m["completed"] and m["contours_completed"] == 1 == m["contours_attempted"]
    assert m["fraction_of_contour_followed"] >= 0.98
    assert m["time_sliding_s"] > 10.0
    # the tool point keeps clearance + tool radius (54 mm) from the contour
    assert m["contour_error_median_m"] <= 0.005
    assert m["contour_error_max_m"] <= 0.025
    assert m["tangential_speed_retention"] >= 0.9
    assert m["oscillation_per_s"] < 1.0  # the operator lifts/lowers the hand in the gap


@pytest.fixture(scope="module")
def full_runs(hulls):
    # the whole demo script (box, bottle, both): where the seed's comparison shows
    _, r, m = replay_runs(hulls, ("sliding", "spring-damper"), phases="full")
    return r, m


def test_full_demo_and_the_spring_damper_baseline(full_runs):
    # Measured on this hull set: sliding 105.6 s, spring-damper 110.3 s, both all 3
    # contours. The spring-damper keeps its hand ~5 mm off the clearance (never within
    # the 5 mm contact band) instead of sliding along it.
    _, m = full_runs
    ms, md = m["sliding"], m["spring-damper"]
    assert ms["completed"] and md["completed"]
    assert ms["contours_completed"] == 3 == ms["contours_attempted"]
    assert ms["fraction_of_contour_followed"] >= 0.98
    assert ms["time_sliding_s"] > 10.0 * max(md["time_sliding_s"], 0.1)
    assert md["min_clearance_m"] > ms["min_clearance_m"] + 0.003
    assert md["penetrations"] == 0 and ms["penetrations"] == 0


def test_servo_stops_at_contact_where_sliding_keeps_moving(runs):
    run, m = runs[0]["servo"], runs[1]["servo"]
    ms = runs[1]["sliding"]
    assert not m["completed"] and m["contours_completed"] == 0
    assert m["status"] == "stopped at contact"
    assert ms["completed"]  # sliding finishes the same script
    near = run.min_all_m < CLEARANCE + 0.02
    speed = np.linalg.norm(run.twist_exec[near, :3], axis=1)
    assert near.sum() > 300 and np.median(speed) < 0.006  # creeping at the box
    assert m["stall_time_s"] > 5.0 > ms["stall_time_s"]


def test_outputs_written(runs, hulls, tmp_path):
    run = runs[0]["sliding"]
    p = write_trajectory_csv(tmp_path / "sliding" / "trajectory.csv", run)
    cols, data = read_trajectory_csv(p)
    assert cols[:7] == ["t_s", "q1_rad", "q2_rad", "q3_rad", "q4_rad", "q5_rad", "q6_rad"]
    assert {"ee_x_m", "ee_y_m", "ee_z_m", "cmd_vx_m_s", "exe_wz_rad_s", "min_distance_m",
            "n_active"} <= set(cols)  # fmt: skip
    assert data.shape == (len(run.t_s), len(cols))
    assert np.allclose(data[:, 1:7], run.q, atol=1e-6)
    png = write_replay_png(tmp_path / "replay.png", hulls, runs[0], CLEARANCE)
    assert png.read_bytes()[:4] == b"\x89PNG"
    gif = write_arm_gif(tmp_path / "arm.gif", get_robot("jaco"), hulls, run, n_frames=3)
    assert gif.read_bytes()[:3] == b"GIF"


def test_bad_options(tmp_path):
    with pytest.raises(ConfigError, match="--demo"):
        run_replay(tmp_path / "x.json", tmp_path / "out", demo="maze")
    with pytest.raises(ConfigError, match="--controller"):
        run_replay(tmp_path / "x.json", tmp_path / "out", controllers=("pid",))
    res = subprocess.run(
        [sys.executable, "-m", "kinect2hull", "replay", str(tmp_path / "missing.json"),
         "-o", str(tmp_path / "o")], capture_output=True, text=True)  # fmt: skip
    assert res.returncode == 1 and "not found" in res.stderr
