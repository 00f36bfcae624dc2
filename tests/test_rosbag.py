"""ROS bags in: bags written with rosbags' own writers (ROS 1 .bag, ROS 2 MCAP) from the
sample sequence give the same hulls as the frame folders they were made from; frames
without CameraInfo or TF are reported; the TF tree interpolates as tf2 and refuses to
extrapolate."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from kinect2hull.cli import main
from kinect2hull.errors import DataError
from kinect2hull.exchange.camera_json import read_camera
from kinect2hull.exchange.hulls_json import read_hulls
from kinect2hull.exchange.images import read_color, read_depth_raw
from kinect2hull.exchange.rosbag import BagFrame, BagSelection, read_bag_frames
from kinect2hull.exchange.rosbag_write import write_bag
from kinect2hull.tftree import TfTree, matrix_to_quat, quat_to_matrix
from kinect2hull.transforms import rotation_about_axis

pytest.importorskip("rosbags")

SEQ = Path(__file__).resolve().parents[1] / "data" / "sample_scans" / "box_bottle_seq"
N = 3  # frames used (each costs ~0.5 s per pipeline run)
TOPIC = "/camera/depth/image_raw"


@pytest.fixture(scope="module")
def seq(tmp_path_factory):
    """The first N frames as frame folders, their arrays, and their batch result."""
    root = tmp_path_factory.mktemp("seq")
    folders = root / "frames"
    frames = []
    for k in range(N):
        src = SEQ / f"frame_{k:03d}"
        shutil.copytree(src, folders / f"{k:06d}")
        frames.append(
            (
                read_depth_raw(src / "depth.png"),
                read_camera(src / "camera.json"),
                read_color(src / "color.png"),
            )
        )
    out = root / "batch"
    r = CliRunner().invoke(main, ["batch", str(folders), "-o", str(out)])
    assert r.exit_code == 0, r.output
    return folders, frames, out


def _assert_same_hulls(a_json: Path, b_json: Path, exact: bool) -> None:
    """exact: the same ids, vertices within the file's 1e-9 m rounding. Else the same
    obstacles within what a 1e-13 change of the camera pose can do to the pipeline:
    it can flip a discrete choice (a vertex-cap plane, a k-NN tie, a thin-split cut:
    `bench/real_frames.py --perturb` changes 10 of 13 real frames' hull sets for a
    1e-12 m shift), so the pieces may differ; per object, the hulls' total volume
    stays within 6 % and their bounds within 5 mm (the sample sequence's bottle cut
    in two by a small-piece hull cut in one and not the other: 2.7 %, 3.1 mm)."""
    a, _ = read_hulls(a_json)
    b, _ = read_hulls(b_json)
    assert len(a) >= 2 and len(b) >= 2
    if exact:
        assert [h.id for h in a] == [h.id for h in b]
        for x, y in zip(a, b, strict=True):
            assert x.vertices.shape == y.vertices.shape
            assert np.abs(x.vertices - y.vertices).max() <= 1e-9
        return

    def by_object(hulls):
        out = {}
        for h in hulls:
            out.setdefault(h.object, []).append(h)
        return out

    oa, ob = by_object(a), by_object(b)
    assert sorted(oa) == sorted(ob)
    for o in oa:
        va = sum(h.volume_m3 for h in oa[o])
        vb = sum(h.volume_m3 for h in ob[o])
        assert va == pytest.approx(vb, rel=0.06)
        lo_a = np.min([h.vertices.min(axis=0) for h in oa[o]], axis=0)
        lo_b = np.min([h.vertices.min(axis=0) for h in ob[o]], axis=0)
        hi_a = np.max([h.vertices.max(axis=0) for h in oa[o]], axis=0)
        hi_b = np.max([h.vertices.max(axis=0) for h in ob[o]], axis=0)
        assert np.abs(lo_a - lo_b).max() < 5e-3 and np.abs(hi_a - hi_b).max() < 5e-3


def test_ros2_mcap_batch_gives_the_frame_folders_hulls(seq, tmp_path):
    folders, frames, ref = seq
    bag = write_bag(tmp_path / "rec", frames, ros=2, storage="mcap")
    out = tmp_path / "out"
    r = CliRunner().invoke(main, ["batch", str(bag), "--topic", TOPIC, "-o", str(out)])
    assert r.exit_code == 0, r.output
    summary = json.loads((out / "summary.json").read_text())
    assert summary["n_ok"] == N and summary["bag"]["topic"] == TOPIC
    index = json.loads((out / "bag_frames" / "bag_index.json").read_text())
    assert [f["world_frame"] for f in index["frames"]] == ["world"] * N
    for k in range(N):
        fid = f"{k:06d}"
        # camera_to_world from /tf + /tf_static equals the frame's camera.json pose
        got = read_camera(out / "bag_frames" / fid / "camera.json")
        assert np.abs(got.camera2world - frames[k][1].camera2world).max() < 1e-12
        # TF carries the pose as a quaternion, so camera_to_world comes back within
        # 1e-13 (above), not bit-exact; the exact check is in the ROS 1 test
        _assert_same_hulls(
            out / "frames" / fid / "hulls.json",
            ref / "frames" / fid / "hulls.json",
            False,
        )


def test_ros1_bags_32fc1_and_16uc1_with_colour(seq, tmp_path):
    folders, frames, _ = seq
    # 32FC1 metres: the frames come back to 1e-12 m (0.1 mm units hold mm exactly)
    bag32 = write_bag(tmp_path / "rec32.bag", frames, ros=1, encoding="32FC1")
    sel = BagSelection(TOPIC, color_topic="/camera/color/image_raw")
    got = list(read_bag_frames(bag32, sel))
    assert all(isinstance(f, BagFrame) for f in got) and len(got) == N
    for f, (depth, cam, color) in zip(got, frames, strict=True):
        z = f.depth_raw * (1 / f.camera.depth_scale)  # 0.1 mm units: mm exactly
        assert np.allclose(z, depth * 1e-3, rtol=0, atol=1e-12)
        assert np.array_equal(f.color, color) and f.camera.fx == cam.fx
    # 16UC1 + colour through scan-to-hulls
    bag = write_bag(tmp_path / "rec.bag", frames, ros=1)
    got = list(read_bag_frames(bag, sel))
    out, ref = tmp_path / "scan", tmp_path / "ref"
    args = ["scan-to-hulls", str(bag), "--topic", TOPIC, "--index", "1", "-o", str(out)]
    r = CliRunner().invoke(main, [*args, "--color-topic", "/camera/color/image_raw"])
    assert r.exit_code == 0, r.output
    # the frame folder with the pose as TF carries it: the same hulls to the file's
    # rounding (the pipeline is that sensitive: a 1e-13 change of the pose can flip a
    # vertex-cap near-tie by mm, so only identical inputs are compared exactly)
    shutil.copytree(folders / "000001", tmp_path / "f1")
    doc = json.loads((tmp_path / "f1" / "camera.json").read_text())
    doc["camera_to_world"] = got[1].camera.camera2world.tolist()
    (tmp_path / "f1" / "camera.json").write_text(json.dumps(doc))
    r = CliRunner().invoke(main, ["scan-to-hulls", str(tmp_path / "f1"), "-o", str(ref)])
    assert r.exit_code == 0, r.output
    _assert_same_hulls(out / "hulls.json", ref / "hulls.json", True)
    man = json.loads((out / "manifest.json").read_text())
    assert man["config"]["bag"]["index"] == 1 and man["config"]["bag"]["color"]
    # --time selects by seconds from the bag start (frames are 1/30 s apart)
    r = CliRunner().invoke(
        main,
        ["--json", "scan-to-hulls", str(bag), "--topic", TOPIC, "--time", "0.05",
         "-o", str(tmp_path / "t"), "--no-preview"],
    )  # fmt: skip
    assert r.exit_code == 0, r.output
    assert json.loads(r.output)["bag"]["index"] == 2


def test_compressed_depth_decodes_exactly(seq, tmp_path):
    _, frames, _ = seq
    # ROS 2 SQLite storage, opened by its .db3 file (its metadata.yaml beside it)
    bag = write_bag(tmp_path / "c", frames[:2], ros=2, storage="sqlite3",
                    encoding="compressedDepth")  # fmt: skip
    db3 = next(bag.glob("*.db3"))
    got = list(read_bag_frames(db3, BagSelection(TOPIC + "/compressedDepth")))
    assert [f.index for f in got] == [0, 1]
    for f, (depth, _, _) in zip(got, frames[:2], strict=True):
        assert f.depth_raw.dtype == np.uint16 and np.array_equal(f.depth_raw, depth)
        assert f.camera.depth_scale == 1000.0


def test_missing_camera_info_and_tf_are_reported_not_guessed(seq, tmp_path):
    _, frames, _ = seq
    bag = write_bag(tmp_path / "bad", frames, omit={"info": {0}, "tf": {2}})
    out = tmp_path / "out"
    r = CliRunner().invoke(main, ["batch", str(bag), "--topic", TOPIC, "-o", str(out)])
    assert r.exit_code == 1
    rows = {
        f["frame_id"]: f for f in json.loads((out / "summary.json").read_text())["frames"]
    }
    assert rows["000000"]["status"] == "failed"
    assert "no CameraInfo" in rows["000000"]["error"]
    assert rows["000001"]["status"] == "ok"
    assert rows["000002"]["status"] == "failed"
    assert "not extrapolated" in rows["000002"]["error"]
    # no TF at all for the image frame: say so, and how to keep camera coordinates
    r = CliRunner().invoke(
        main,
        ["scan-to-hulls", str(bag), "--topic", TOPIC, "--index", "1", "--world-frame",
         "nowhere", "-o", str(tmp_path / "s")],
    )  # fmt: skip
    assert r.exit_code == 1 and "'nowhere' is not in the transform tree" in r.output
    with pytest.raises(DataError, match="no message 7"):
        list(read_bag_frames(bag, BagSelection(TOPIC), index=7))
    r = CliRunner().invoke(main, ["batch", str(bag), "-o", str(tmp_path / "x")])
    assert r.exit_code == 2 and "--topic" in r.output


def test_tf_tree_interpolates_and_composes():
    tree = TfTree()
    r0 = rotation_about_axis([0, 0, 1], 0.0)
    r1 = rotation_about_axis([0, 0, 1], 1.0)
    tree.add("/world", "base", 0, [0, 0, 0], matrix_to_quat(r0))
    tree.add("world", "base", 10, [1.0, 2.0, 0.0], matrix_to_quat(r1))
    tree.add("base", "cam", 0, [0.5, 0, 0], [0, 0, 0, 1], static=True)
    tree.add("world", "marker", 0, [0, 0, 3.0], [0, 0, 0, 1], static=True)
    t = tree.lookup("world", "cam", 5)
    half = rotation_about_axis([0, 0, 1], 0.5)
    assert np.allclose(t[:3, :3], half, atol=1e-12)
    assert np.allclose(t[:3, 3], [0.5, 1.0, 0.0] + half @ [0.5, 0, 0], atol=1e-12)
    # across branches: cam -> marker = (marker -> world)^-1 (cam -> world)
    m = tree.lookup("marker", "cam", 10)
    assert np.allclose(m[:3, 3], tree.lookup("world", "cam", 10)[:3, 3] - [0, 0, 3.0])
    assert tree.root("cam") == "world"
    with pytest.raises(DataError, match="not extrapolated"):
        tree.lookup("world", "cam", 11)
    tree.add("elsewhere", "other", 0, [0, 0, 0], [0, 0, 0, 1], static=True)
    with pytest.raises(DataError, match="unconnected"):
        tree.lookup("world", "other", 0)
    with pytest.raises(DataError, match="two parents"):
        tree.add("marker", "base", 3, [0, 0, 0], [0, 0, 0, 1])
    rng = np.random.default_rng(0)
    for _ in range(20):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        q = q if q[3] >= 0 else -q
        assert np.allclose(matrix_to_quat(quat_to_matrix(q)), q, atol=1e-12)


def test_compressed_depth_32fc1_inverse_depth_quantisation():
    import struct
    from types import SimpleNamespace

    import cv2

    from kinect2hull.exchange.rosbag import decode_depth

    # image_transport's compressed_depth: v = A / z + B (uint16), z = A / (v - B)
    q, z_max = 100.0, 10.0
    a = q * (q + 1.0)
    b = 1.0 - a / z_max
    z = np.linspace(0.5, 3.0, 640 * 4).reshape(4, 640)
    z[0, :10] = 0.0  # no measurement
    v = np.where(z > 0, np.rint(a / np.where(z > 0, z, 1.0) + b), 0).astype(np.uint16)
    png = cv2.imencode(".png", v)[1].tobytes()
    data = np.frombuffer(struct.pack("<iff", 1, a, b) + png, np.uint8)
    msg = SimpleNamespace(format="32FC1; compressedDepth png", data=data)
    raw, scale = decode_depth(msg, "sensor_msgs/msg/CompressedImage", "test")
    got = raw / scale
    assert np.all(got[0, :10] == 0)
    ok = z > 0
    # error: the quantisation step z^2 / A (plus the 0.1 mm storage step)
    assert np.all(np.abs(got[ok] - z[ok]) <= 0.5 * z[ok] ** 2 / a + 1e-4)
    with pytest.raises(DataError, match="not compressedDepth"):
        decode_depth(SimpleNamespace(format="jpeg", data=msg.data),
                     "sensor_msgs/msg/CompressedImage", "test")  # fmt: skip
