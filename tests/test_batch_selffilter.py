"""`batch --robot`: the self-filter offline on a recorded sequence, each frame at its
joint state from joint_states.csv (frames rendered with the JACO in view at known q)."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from kinect2hull.batch import BatchConfig, run_batch
from kinect2hull.batch_robot import BatchRobot
from kinect2hull.config import FilterConfig, IngestConfig
from kinect2hull.errors import DataError
from kinect2hull.exchange.hulls_json import read_hulls
from kinect2hull.live.run import arm_phantoms
from kinect2hull.live.selffilter import RobotInView
from kinect2hull.robots import get_robot
from kinect2hull.segment import SegmentConfig

N_FRAMES = 3
FPS = 30.0


def _qs() -> np.ndarray:
    home = get_robot("jaco").configuration("home")
    # the arm moves between frames (shoulder and elbow), so a wrong q would miss it
    return np.array([home + [0.0, 0.04 * k, -0.04 * k, 0.0, 0.0, 0.0]
                     for k in range(N_FRAMES)])  # fmt: skip


@pytest.fixture(scope="module")
def sequence(tmp_path_factory):
    """3 frame folders of the static box-bottle scene with the JACO at q_k, and the
    same scene without the arm (its hull count is the reference)."""
    from kinect2hull.exchange.camera_json import write_camera
    from kinect2hull.exchange.images import write_depth_png
    from kinect2hull.live.scene import LiveScene, LiveSceneConfig

    root = tmp_path_factory.mktemp("bsf")
    cfg = LiveSceneConfig(scenario="box-bottle-static")
    with_arm = LiveScene(cfg, robot=RobotInView.named("jaco"))
    seq = root / "seq"
    for k, q in enumerate(_qs()):
        r = with_arm.render(k / FPS, q, np.random.default_rng(k))
        write_depth_png(seq / f"frame_{k:03d}" / "depth.png", r.depth_raw)
        write_camera(seq / f"frame_{k:03d}" / "camera.json", r.camera)
    free = root / "free"
    r = LiveScene(cfg).render(0.0, None, np.random.default_rng(0))
    write_depth_png(free / "frame_000" / "depth.png", r.depth_raw)
    write_camera(free / "frame_000" / "camera.json", r.camera)
    return seq, free, len(with_arm.scene.objects)


def _write_t_csv(seq, qs, times) -> None:
    lines = ["t,q1,q2,q3,q4,q5,q6"]
    lines += [",".join([f"{t:.6f}", *[f"{v:.9f}" for v in q]]) for t, q in zip(
        times, qs, strict=True)]  # fmt: skip
    (seq / "joint_states.csv").write_text("\n".join(lines) + "\n")


def _run(seq, out, robot=None, force=False):
    return run_batch(seq, out, IngestConfig(), FilterConfig(), SegmentConfig(), 0,
                     BatchConfig(force=force), robot=robot)  # fmt: skip


def _hulls(out, fid):
    return read_hulls(out / "frames" / fid / "hulls.json")[0]


def test_batch_robot_removes_the_arm_and_without_it_the_arm_is_an_obstacle(
    sequence, tmp_path
):
    seq, free, n_objects = sequence
    qs = _qs()
    # 100 Hz joint states: the frames (1/30 s apart) fall between samples
    t = np.arange(0.0, 0.1, 0.01)
    dense = np.array([np.interp(t, np.arange(N_FRAMES) / FPS, qs[:, j])
                      for j in range(6)]).T  # fmt: skip
    _write_t_csv(seq, dense, t)
    ref = _run(free, tmp_path / "ref")
    n_free = ref["frames"][0]["hulls"]
    v_free = sum(h.volume_m3 for h in _hulls(tmp_path / "ref", "frame_000"))
    p = subprocess.run(
        [sys.executable, "-m", "kinect2hull", "--json", "batch", str(seq), "-o",
         str(tmp_path / "robot"), "--robot", "jaco"],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert p.returncode == 0, p.stderr
    filt = json.loads(p.stdout)
    plain = _run(seq, tmp_path / "plain")
    view = RobotInView.named("jaco")
    for k, (rf, rp) in enumerate(zip(filt["frames"], plain["frames"], strict=True)):
        fid = f"frame_{k:03d}"
        assert rf["status"] == rp["status"] == "ok"
        assert rf["robot_points_removed"] > 1000
        # with --robot: the objects of the arm-free render and their volume (the
        # renders' noise differs, so a small piece may be cut in one and not the
        # other: hull counts may differ by that), no hull on the arm
        hf = _hulls(tmp_path / "robot", fid)
        assert rf["objects"] == n_objects and rf["hulls"] >= n_free
        assert abs(sum(h.volume_m3 for h in hf) / v_free - 1.0) < 0.1
        assert arm_phantoms(hf, view, qs[k]) == 0
        # without: the arm becomes an obstacle
        hp = _hulls(tmp_path / "plain", fid)
        assert arm_phantoms(hp, view, qs[k]) >= 1 and rp["hulls"] > n_free
    man = json.loads((tmp_path / "robot" / "frames" / "frame_001" / "manifest.json")
                     .read_text())  # fmt: skip
    np.testing.assert_allclose(man["config"]["robot_filter"]["q"], qs[1], atol=1e-9)
    assert filt["robot_filter"]["robot"] == "jaco"


def test_frame_without_joint_state_fails_and_q_is_in_the_hash(sequence, tmp_path):
    seq, _, _ = sequence
    qs = _qs()
    hdr = "frame_id,q1,q2,q3,q4,q5,q6\n"

    def rows(ks, bump=0.0):
        return "".join(
            ",".join([f"frame_{k:03d}", *[f"{v + bump * (k == 0):.9f}" for v in qs[k]]])
            + "\n"
            for k in ks
        )

    (seq / "joint_states.csv").write_text(hdr + rows([0, 2]))
    robot = BatchRobot("jaco")
    s = _run(seq, tmp_path / "o", robot)
    st = [r["status"] for r in s["frames"]]
    assert st == ["ok", "failed", "ok"] and s["n_failed"] == 1
    err = s["frames"][1]["error"]
    assert "no joint state for frame frame_001" in err and "\n" not in err
    assert not (tmp_path / "o" / "frames" / "frame_001").exists()
    # same q: cached; frame_000's q changed: only it is recomputed
    (seq / "joint_states.csv").write_text(hdr + rows([0, 1, 2], bump=0.01))
    s2 = _run(seq, tmp_path / "o", robot)
    assert [r["status"] for r in s2["frames"]] == ["ok", "ok", "cached"]
    # a time column that does not cover a frame: failed, not extrapolated
    _write_t_csv(seq, qs[:2], [0.0, 1 / FPS])
    s3 = _run(seq, tmp_path / "o3", robot)
    assert [r["status"] for r in s3["frames"]] == ["ok", "ok", "failed"]
    assert "no joint state at t = 0.067 s" in s3["frames"][2]["error"]


def test_joint_state_file_problems_are_one_clear_error(sequence, tmp_path):
    seq, _, _ = sequence
    (seq / "joint_states.csv").write_text("t,q1,q2\n0.0,0.1,0.2\n")
    with pytest.raises(DataError, match="2 joint column.*jaco has 6 joints"):
        _run(seq, tmp_path / "o", BatchRobot("jaco"))
    missing = tmp_path / "none.csv"
    with pytest.raises(DataError, match="joint states not found"):
        _run(seq, tmp_path / "o", BatchRobot("jaco", joint_states=str(missing)))
