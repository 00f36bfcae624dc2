"""JACO j2n6s300 model against kinova_description's URDF (tests/data/robots)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from kinect2hull.exchange.urdf_chain import link_transform, read_urdf
from kinect2hull.robots import collision_geometry, get_robot
from kinect2hull.robots import jaco as jaco_mod
from kinect2hull.robots.capsules import distance_to_segments
from kinect2hull.robots.dh import ee_pose, forward_kinematics, jacobian, within_limits

DATA = Path(__file__).parent / "data" / "robots" / "kinova_j2n6s300"
MODEL = get_robot("jaco")
CHAIN = read_urdf(DATA / "j2n6s300_flattened.urdf")


def random_q(rng: np.random.Generator, count: int) -> np.ndarray:
    """Seeded configurations inside the limits (continuous joints over [-2π, 2π])."""
    lo = np.where(np.isfinite(MODEL.lower_rad), MODEL.lower_rad, -2 * np.pi)
    hi = np.where(np.isfinite(MODEL.upper_rad), MODEL.upper_rad, 2 * np.pi)
    return rng.uniform(lo, hi, size=(count, MODEL.n_joints))


def rotation_angle_deg(r: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip((np.trace(r) - 1.0) / 2.0, -1.0, 1.0))))


def urdf_pose(q: np.ndarray, tip: str) -> np.ndarray:
    return link_transform(
        CHAIN, jaco_mod.URDF_ROOT, tip, dict(zip(jaco_mod.URDF_JOINTS, q, strict=True))
    )


def test_fk_matches_urdf_effector_full_pose():
    # documented: base_transform = tool_transform = identity
    np.testing.assert_array_equal(MODEL.base_transform, np.eye(4))
    np.testing.assert_array_equal(MODEL.tool_transform, np.eye(4))
    qs = random_q(np.random.default_rng(5), 200)
    poses = ee_pose(MODEL, qs)  # batched FK
    pos_err, rot_err = [], []
    for q, pose in zip(qs, poses, strict=True):
        ref = urdf_pose(q, jaco_mod.URDF_TIP)
        pos_err.append(np.linalg.norm(pose[:3, 3] - ref[:3, 3]))
        rot_err.append(rotation_angle_deg(pose[:3, :3].T @ ref[:3, :3]))
    assert max(pos_err) < 1e-4  # REFERENCE §6: < 0.1 mm
    assert max(rot_err) < 0.01
    # the fixed transform is really identity, not just close: mean offset tiny
    assert np.mean(pos_err) < 1e-4


def test_urdf_link_frames_are_rigid_with_dh_frames():
    qs = random_q(np.random.default_rng(6), 20)
    for i, link in enumerate(jaco_mod.URDF_LINKS):
        offsets = [
            np.linalg.inv(forward_kinematics(MODEL, q)[i]) @ urdf_pose(q, link)
            for q in qs
        ]
        spread = np.max(np.abs(np.array(offsets) - offsets[0]))
        assert spread < 2e-4, link


def test_limits_come_from_the_urdf():
    for k, name in enumerate(jaco_mod.URDF_JOINTS):
        joint = CHAIN.joint(name)
        assert MODEL.lower_rad[k] == joint.lower
        assert MODEL.upper_rad[k] == joint.upper
        assert MODEL.velocity_limit_rad_s[k] == pytest.approx(joint.velocity)
    assert np.isinf(MODEL.lower_rad[[0, 3, 4, 5]]).all()


def test_named_configurations_are_sensible():
    for name in ("home", "candle", "retract"):
        assert within_limits(MODEL, MODEL.configuration(name)), name
    home = MODEL.configuration("home")
    p = ee_pose(MODEL, home)[:3, 3]
    assert 0.25 < np.hypot(p[0], p[1]) < 0.45 and 0.4 < p[2] < 0.6
    assert np.linalg.svd(jacobian(MODEL, home), compute_uv=False)[-1] > 0.05
    candle = ee_pose(MODEL, MODEL.configuration("candle"))
    # straight up: tool at the full height D1 + D2 + D3 + wrist, pointing up
    assert candle[2, 3] == pytest.approx(1.181, abs=2e-3)
    assert candle[2, 2] == pytest.approx(1.0, abs=1e-9)
    assert (
        np.linalg.svd(jacobian(MODEL, MODEL.configuration("candle")), compute_uv=False)[
            -1
        ]
        < 1e-9
    )
    retract = ee_pose(MODEL, MODEL.configuration("retract"))[:3, 3]
    assert np.linalg.norm(retract - [0, 0, jaco_mod.D1]) < np.linalg.norm(
        p - [0, 0, jaco_mod.D1]
    )


def test_capsules_enclose_the_link_meshes():
    samples = np.load(DATA / "link_vertices.npz")
    qs = random_q(np.random.default_rng(7), 10)
    for q in qs:
        geo = collision_geometry(MODEL, q)
        for key in samples.files:
            cap_name, urdf_link = key.split("|")
            link = next(c.link for c in MODEL.capsules if c.name == cap_name)
            pts = samples[key].astype(np.float64)
            world = (
                pts @ urdf_pose(q, urdf_link)[:3, :3].T + urdf_pose(q, urdf_link)[:3, 3]
            )
            mine = geo.capsule_link == link
            d = distance_to_segments(world, geo.capsules[mine, 0], geo.capsules[mine, 1])
            slack = np.min(d - geo.radii[mine][None, :], axis=1)
            assert slack.max() <= 1e-4, (key, slack.max())


def test_collision_points_use_the_link_diameter():
    assert 20 <= len(MODEL.collision_points) <= 40
    radius = {c.name: c.radius_m for c in MODEL.capsules}
    for p in MODEL.collision_points:
        assert p.min_distance_m == pytest.approx(2 * radius[p.name.split(".")[0]])
        assert p.link != 0
    # measured tube radii of the JACO (mm): 40-60
    assert np.all((MODEL.capsule_radii_m > 0.035) & (MODEL.capsule_radii_m < 0.06))
