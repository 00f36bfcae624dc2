"""UR5 model against ros-industrial ur_description's URDF (tests/data/robots)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from kinect2hull.exchange.urdf_chain import link_transform, read_urdf
from kinect2hull.robots import collision_geometry, get_robot
from kinect2hull.robots import ur5 as ur5_mod
from kinect2hull.robots.capsules import distance_to_segments
from kinect2hull.robots.dh import ee_pose, forward_kinematics, jacobian, within_limits

DATA = Path(__file__).parent / "data" / "robots" / "ur5"
MODEL = get_robot("ur5")
CHAIN = read_urdf(DATA / "ur5_flattened.urdf")


def random_q(rng: np.random.Generator, count: int) -> np.ndarray:
    return rng.uniform(MODEL.lower_rad, MODEL.upper_rad, size=(count, MODEL.n_joints))


def rotation_angle_deg(r: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip((np.trace(r) - 1.0) / 2.0, -1.0, 1.0))))


def urdf_pose(q: np.ndarray, tip: str) -> np.ndarray:
    values = dict(zip(ur5_mod.URDF_JOINTS, q, strict=True))
    return link_transform(CHAIN, ur5_mod.URDF_ROOT, tip, values)


def test_fk_matches_urdf_tool0_full_pose():
    # documented: base_transform = Rz(pi) (DH base → URDF base_link), tool = identity
    rz = np.eye(4)
    rz[:2, :2] = [[-1.0, 0.0], [0.0, -1.0]]
    np.testing.assert_allclose(MODEL.base_transform, rz, atol=1e-15)
    np.testing.assert_array_equal(MODEL.tool_transform, np.eye(4))
    qs = random_q(np.random.default_rng(11), 200)
    poses = ee_pose(MODEL, qs)
    pos_err, rot_err = [], []
    for q, pose in zip(qs, poses, strict=True):
        ref = urdf_pose(q, ur5_mod.URDF_TIP)
        pos_err.append(np.linalg.norm(pose[:3, 3] - ref[:3, 3]))
        rot_err.append(rotation_angle_deg(pose[:3, :3].T @ ref[:3, :3]))
    assert max(pos_err) < 1e-6
    assert max(rot_err) < 1e-4


def test_urdf_base_is_dh_base_rotated_by_pi():
    # the URDF 'base' link (UR controller Base frame) is DH frame 0
    np.testing.assert_allclose(
        urdf_pose(np.zeros(6), "base"), np.eye(4) @ MODEL.base_transform, atol=1e-12
    )


def test_urdf_link_frames_are_rigid_with_dh_frames():
    qs = random_q(np.random.default_rng(12), 20)
    for i, link in enumerate(ur5_mod.URDF_LINKS):
        offsets = [
            np.linalg.inv(forward_kinematics(MODEL, q)[i]) @ urdf_pose(q, link)
            for q in qs
        ]
        assert np.max(np.abs(np.array(offsets) - offsets[0])) < 1e-6, link


def test_limits():
    np.testing.assert_allclose(MODEL.lower_rad, -2 * np.pi)
    np.testing.assert_allclose(MODEL.upper_rad, 2 * np.pi)
    np.testing.assert_allclose(MODEL.velocity_limit_rad_s, 3.14, atol=2e-3)
    for name in ur5_mod.URDF_JOINTS:
        assert CHAIN.joint(name).velocity == pytest.approx(np.pi)


def test_named_configurations():
    for name in ("zero", "up", "home"):
        assert within_limits(MODEL, MODEL.configuration(name))
    smin = {
        name: np.linalg.svd(jacobian(MODEL, MODEL.configuration(name)), compute_uv=False)[
            -1
        ]
        for name in ("zero", "up", "home")
    }
    assert smin["zero"] < 1e-9 and smin["up"] < 1e-9 and smin["home"] > 0.05
    up = ee_pose(MODEL, MODEL.configuration("up"))
    # upright: the tool sits d1 - a2 - a3 + d5 above the base
    assert up[2, 3] == pytest.approx(ur5_mod.D1 - ur5_mod.A2 - ur5_mod.A3 + ur5_mod.D5)
    home = ee_pose(MODEL, MODEL.configuration("home"))
    assert home[2, 2] == pytest.approx(-1.0)  # tool points down
    assert 0.4 < np.hypot(home[0, 3], home[1, 3]) < 0.6


def test_capsules_enclose_the_link_meshes():
    samples = np.load(DATA / "link_vertices.npz")
    for q in random_q(np.random.default_rng(13), 10):
        geo = collision_geometry(MODEL, q)
        for key in samples.files:
            cap_name, urdf_link = key.split("|")
            link = next(c.link for c in MODEL.capsules if c.name == cap_name)
            pose = urdf_pose(q, urdf_link)
            world = samples[key].astype(np.float64) @ pose[:3, :3].T + pose[:3, 3]
            mine = geo.capsule_link == link
            d = distance_to_segments(world, geo.capsules[mine, 0], geo.capsules[mine, 1])
            slack = np.min(d - geo.radii[mine][None, :], axis=1)
            assert slack.max() <= 1e-4, (key, slack.max())


def test_collision_points():
    assert 15 <= len(MODEL.collision_points) <= 40
    radius = {c.name: c.radius_m for c in MODEL.capsules}
    for p in MODEL.collision_points:
        assert p.min_distance_m == pytest.approx(2 * radius[p.name.split(".")[0]])
    # ur_description's hand-measured link radii are 0.04-0.075 m; ours enclose meshes
    assert np.all((MODEL.capsule_radii_m > 0.039) & (MODEL.capsule_radii_m < 0.09))
