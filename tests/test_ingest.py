"""Back-projection, depth units, camera JSON layouts, clouds and real frames."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from kinect2hull.camera import Camera
from kinect2hull.config import IngestConfig
from kinect2hull.errors import ConfigError, DataError
from kinect2hull.exchange.camera_json import camera_from_dict, read_camera
from kinect2hull.exchange.clouds import read_cloud, write_ply
from kinect2hull.ingest import (
    backproject,
    cloud_from_depth,
    depth_to_m,
    estimate_intrinsics,
)
from kinect2hull.pipeline import load_frame, resolve_frame

ROOT = Path(__file__).resolve().parents[1]
SAMPLES = ROOT / "data" / "sample_scans"


def test_backprojection_matches_hand_computed_pixels():
    cam = Camera(4, 3, fx=2.0, fy=4.0, cx=1.5, cy=1.0, depth_scale=1000.0)
    raw = np.zeros((3, 4), np.uint16)
    raw[0, 0] = 1000  # u=0, v=0, z=1 m -> x=(0-1.5)/2=-0.75, y=(0-1)/4=-0.25
    raw[2, 3] = 2500  # u=3, v=2, z=2.5 -> x=(3-1.5)*2.5/2=1.875, y=(2-1)*2.5/4=0.625
    pts, pix = backproject(depth_to_m(raw, cam), cam)
    assert pix.tolist() == [0, 11]
    np.testing.assert_allclose(
        pts, [[-0.75, -0.25, 1.0], [1.875, 0.625, 2.5]], atol=1e-12
    )


def test_world_transform_and_depth_scale_applied_once():
    c2w = np.eye(4)
    c2w[:3, :3] = [[0, 0, 1], [-1, 0, 0], [0, -1, 0]]  # optical z -> world x
    c2w[:3, 3] = [0.1, 0.2, 0.3]
    cam = Camera(2, 2, 1.0, 1.0, 0.5, 0.5, depth_scale=5000.0, camera2world=c2w)
    raw = np.full((2, 2), 5000, np.uint16)  # 1 m in TUM units
    cloud = cloud_from_depth(raw, cam)
    z_cam = np.ones(4)
    np.testing.assert_allclose(cloud.points_world[:, 0], 0.1 + z_cam)
    assert cloud.depth_m.max() == pytest.approx(1.0)


def test_depth_beyond_truncation_is_invalid():
    cam = Camera(2, 1, 1.0, 1.0, 0.5, 0.0, depth_trunc_m=2.0)
    d = depth_to_m(np.array([[1500, 2500]], np.uint16), cam)
    assert d.tolist() == [[1.5, 0.0]]


def test_open3d_intrinsic_json_is_column_major():
    doc = {
        "width": 640,
        "height": 480,
        "intrinsic_matrix": [525.0, 0.0, 0.0, 0.0, 520.0, 0.0, 319.5, 239.5, 1.0],
    }
    cam = camera_from_dict(doc)
    assert (cam.fx, cam.fy, cam.cx, cam.cy) == (525.0, 520.0, 319.5, 239.5)


@pytest.mark.parametrize(
    "doc, match",
    [
        (
            {"width": 640, "height": 480, "fx": 525, "fy": 525, "cx": 1},
            "missing field 'cy'",
        ),
        ({"width": 0, "height": 480, "fx": 1, "fy": 1, "cx": 1, "cy": 1}, "width"),
        (
            {"width": 64, "height": 48, "fx": "a", "fy": 1, "cx": 1, "cy": 1},
            "'fx' must be a number",
        ),
        (
            {
                "width": 64,
                "height": 48,
                "fx": 1,
                "fy": 1,
                "cx": 1,
                "cy": 1,
                "depth_scale": -1,
            },
            "depth_scale",
        ),
        (
            {
                "width": 64,
                "height": 48,
                "fx": 1,
                "fy": 1,
                "cx": 1,
                "cy": 1,
                "camera_to_world": [
                    [2, 0, 0, 0],
                    [0, 1, 0, 0],
                    [0, 0, 1, 0],
                    [0, 0, 0, 1],
                ],
            },
            "not a proper rotation",
        ),
        ([1, 2], "expected a JSON object"),
    ],
)
def test_bad_camera_json(doc, match):
    with pytest.raises(ConfigError, match=match):
        camera_from_dict(doc)


def test_intrinsics_recovered_from_organised_cloud():
    cam = Camera(64, 48, 60.0, 61.0, 31.5, 23.0)
    z = np.linspace(1.0, 2.0, 64 * 48).reshape(48, 64)
    pts, _ = backproject(z, cam)
    fx, fy, cx, cy = estimate_intrinsics(pts.reshape(48, 64, 3))
    np.testing.assert_allclose([fx, fy, cx, cy], [60.0, 61.0, 31.5, 23.0], atol=1e-6)


def test_ply_roundtrip_and_nan_rejection(tmp_path):
    pts = np.random.default_rng(0).random((50, 3))
    write_ply(tmp_path / "a.ply", pts)
    back = read_cloud(tmp_path / "a.ply")
    assert back.grid is None
    np.testing.assert_allclose(back.points, pts, atol=1e-6)  # float32 on disk
    bad = pts.copy()
    bad[3] = np.nan
    write_ply(tmp_path / "b.ply", bad)
    with pytest.raises(DataError, match="NaN"):
        read_cloud(tmp_path / "b.ply")


def _write_pcd(path: Path, grid: np.ndarray, w: int, h: int, binary: bool) -> None:
    head = (
        "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n"
        f"WIDTH {w}\nHEIGHT {h}\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {w * h}\n"
        f"DATA {'binary' if binary else 'ascii'}\n"
    )
    if binary:
        body = grid.astype("<f4").tobytes()
    else:
        body = (
            "\n".join(
                " ".join("nan" if np.isnan(v) else f"{v:.6f}" for v in row)
                for row in grid
            ).encode()
            + b"\n"
        )
    path.write_bytes(head.encode() + body)


@pytest.mark.parametrize("binary", [False, True])
def test_organised_pcd_keeps_grid(tmp_path, binary):
    h, w = 6, 8
    cam = Camera(w, h, 10.0, 10.0, 3.5, 2.5)
    z = np.full((h, w), 1.5) + np.arange(w) * 0.01
    z[2, 3] = 0.0
    pts, pix = backproject(z, cam)
    grid = np.full((h * w, 3), np.nan)
    grid[pix] = pts
    path = tmp_path / "o.pcd"
    _write_pcd(path, grid, w, h, binary)
    raw = read_cloud(path)
    assert raw.grid == (h, w)
    assert np.isnan(raw.points[2 * w + 3]).all()
    cloud = load_frame(resolve_frame(path), IngestConfig())
    assert cloud.depth_m.shape == (h, w)  # image-space filters can run
    assert cloud.camera.fx == pytest.approx(10.0, abs=1e-3)
    assert len(cloud.points_world) == h * w - 1
    np.testing.assert_allclose(cloud.depth_m, z, atol=1e-6)


def test_bad_pcd_headers(tmp_path):
    p = tmp_path / "bad.pcd"
    p.write_bytes(
        b"VERSION 0.7\nFIELDS x y\nSIZE 4 4\nTYPE F F\nCOUNT 1 1\nWIDTH 2\n"
        b"HEIGHT 1\nPOINTS 2\nDATA ascii\n1 2\n3 4\n"
    )
    with pytest.raises(DataError, match="no x y z fields"):
        read_cloud(p)
    p.write_bytes(
        b"VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n"
        b"WIDTH 3\nHEIGHT 2\nPOINTS 5\nDATA ascii\n"
    )
    with pytest.raises(DataError, match="WIDTH\\*HEIGHT"):
        read_cloud(p)
    t = tmp_path / "trunc.pcd"
    t.write_bytes(
        b"VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n"
        b"WIDTH 100\nHEIGHT 1\nPOINTS 100\nDATA binary\n" + b"\0" * 40
    )
    with pytest.raises(DataError, match="trunc|no points|promises"):
        read_cloud(t)


def test_tum_desk_frame_is_metric_and_the_desk_plane_is_08_m_away():
    from kinect2hull.filters import fit_plane_ransac
    from kinect2hull.transforms import invert_transform, transform_points

    cloud = load_frame(resolve_frame(SAMPLES / "tum_fr2_desk"), IngestConfig())
    cam = cloud.camera
    pts_cam = transform_points(invert_transform(cam.camera2world), cloud.points_world)
    plane = fit_plane_ransac(pts_cam[::7], 0.01, np.random.default_rng(0))
    assert plane is not None and len(plane.inliers) > 5000
    assert 0.7 < abs(plane.d) < 0.9  # the desk top, seen from ~0.8 m
    # with the ground-truth pose (z up) the same plane is horizontal
    n_world = cam.camera2world[:3, :3] @ plane.normal
    assert abs(n_world[2]) > 0.98


def test_pcl_pcd_matches_its_depth_png():
    a = load_frame(
        resolve_frame(SAMPLES / "pcl_milk_bottles" / "cloud.pcd"), IngestConfig()
    )
    b = load_frame(resolve_frame(SAMPLES / "pcl_milk_bottles"), IngestConfig())
    assert a.camera.fx == pytest.approx(525.0, rel=1e-3)
    both = (a.depth_m > 0) & (b.depth_m > 0)
    assert np.abs(a.depth_m[both] - b.depth_m[both]).max() < 0.0011  # mm rounding


def test_intrinsics_override(tmp_path):
    inp = resolve_frame(SAMPLES / "box_bottle")
    c1 = load_frame(inp, IngestConfig())
    c2 = load_frame(
        inp, IngestConfig(intrinsics=(600.0, 600.0, 319.5, 239.5), depth_scale=2000.0)
    )
    assert c2.camera.fx == 600.0 and c2.camera.depth_scale == 2000.0
    assert c2.depth_m.max() == pytest.approx(c1.depth_m.max() / 2)


def test_camera_file_roundtrip(tmp_path):
    cam = read_camera(SAMPLES / "box_bottle" / "camera.json")
    doc = json.loads((SAMPLES / "box_bottle" / "camera.json").read_text())
    assert doc["depth_scale"] == 1000.0
    assert np.allclose(cam.camera2world, doc["camera_to_world"])
