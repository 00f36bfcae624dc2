"""Generic DH kinematics: FK conventions, Jacobians against finite differences."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from kinect2hull.errors import ConfigError
from kinect2hull.robots import collision_geometry, get_robot
from kinect2hull.robots.dh import (
    DHRow,
    RobotModel,
    ee_pose,
    forward_kinematics,
    jacobian,
    point_jacobian,
    point_position,
    point_twist_jacobian,
    points_positions_and_jacobians,
    with_base,
)

ROBOTS = ("jaco", "ur5")


def toy_rpp() -> RobotModel:
    """Cylindrical R-P-P arm (Borgolte style) with a flipped sign and an offset."""
    rows = (
        DHRow(a_m=0.0, d_m=0.1, alpha_rad=0.0, theta_offset_rad=0.3, sign=-1.0),
        DHRow(a_m=0.0, d_m=0.2, alpha_rad=-np.pi / 2, joint_type="prismatic"),
        DHRow(a_m=0.0, d_m=0.05, alpha_rad=0.0, sign=-1.0, joint_type="prismatic"),
    )
    return RobotModel(
        name="toy",
        dh=rows,
        joint_names=("phi", "z", "r"),
        lower_rad=[-np.inf, 0.0, 0.0],
        upper_rad=[np.inf, 1.0, 0.5],
        velocity_limit_rad_s=[1.0, 0.2, 0.2],
        base_transform=np.eye(4),
        tool_transform=np.eye(4),
        configurations={"zero": (0.0, 0.0, 0.0)},
    )


def fd_point(model, q, link, p, h=1e-6):
    cols = []
    for j in range(model.n_joints):
        dq = np.zeros(model.n_joints)
        dq[j] = h
        cols.append(
            (
                point_position(model, q + dq, link, p)
                - point_position(model, q - dq, link, p)
            )
            / (2 * h)
        )
    return np.array(cols).T


def fd_twist(model, q, h=1e-6):
    cols = []
    for j in range(model.n_joints):
        dq = np.zeros(model.n_joints)
        dq[j] = h
        tp, tm = ee_pose(model, q + dq), ee_pose(model, q - dq)
        v = (tp[:3, 3] - tm[:3, 3]) / (2 * h)
        dr = (tp[:3, :3] - tm[:3, :3]) / (2 * h) @ ee_pose(model, q)[:3, :3].T
        w = np.array([dr[2, 1], dr[0, 2], dr[1, 0]])
        cols.append(np.r_[v, w])
    return np.array(cols).T


@pytest.mark.parametrize("name", ROBOTS)
def test_jacobian_matches_finite_differences(name):
    model = get_robot(name)
    rng = np.random.default_rng(1)
    for _ in range(10):
        q = rng.uniform(-3, 3, model.n_joints)
        np.testing.assert_allclose(jacobian(model, q), fd_twist(model, q), atol=1e-7)


@pytest.mark.parametrize("name", ROBOTS)
def test_point_jacobians_match_finite_differences_and_zero_beyond_link(name):
    model = get_robot(name)
    rng = np.random.default_rng(2)
    q = rng.uniform(-3, 3, model.n_joints)
    for link in range(model.n_joints + 1):
        p = rng.uniform(-0.2, 0.2, 3)
        jp = point_jacobian(model, q, link, p)
        np.testing.assert_allclose(jp, fd_point(model, q, link, p), atol=1e-8)
        assert np.all(jp[:, link:] == 0.0)
        jt = point_twist_jacobian(model, q, link, p)
        np.testing.assert_allclose(jt[:3], jp)
        assert np.all(jt[3:, link:] == 0.0)


def test_prismatic_and_signs_on_a_toy_robot():
    model = toy_rpp()
    q = np.array([0.4, 0.3, 0.2])
    frames = forward_kinematics(model, q)
    phi = -0.4 + 0.3  # theta = sign q + offset
    # z: joint 2 slides along z0 by 0.2 + q2; r: slides along z2 by 0.05 - q3
    expected = np.array([0.0, 0.0, 0.1 + 0.2 + 0.3])
    expected += (0.05 - 0.2) * frames[2][:3, 2]
    np.testing.assert_allclose(frames[-1][:3, 3], expected, atol=1e-12)
    np.testing.assert_allclose(frames[1][:2, 0], [np.cos(phi), np.sin(phi)], atol=1e-12)
    np.testing.assert_allclose(jacobian(model, q), fd_twist(model, q), atol=1e-7)
    p = np.array([0.01, 0.02, 0.03])
    np.testing.assert_allclose(
        point_jacobian(model, q, 3, p), fd_point(model, q, 3, p), atol=1e-8
    )


@pytest.mark.parametrize("name", ROBOTS)
def test_batched_points_equal_single_points(name):
    model = get_robot(name)
    rng = np.random.default_rng(3)
    q = rng.uniform(-3, 3, model.n_joints)
    links = rng.integers(0, model.n_joints + 1, 30)
    p = rng.uniform(-0.3, 0.3, (30, 3))
    pos, jac = points_positions_and_jacobians(model, q, links, p)
    assert pos.shape == (30, 3) and jac.shape == (30, 3, model.n_joints)
    for k in range(30):
        np.testing.assert_allclose(pos[k], point_position(model, q, links[k], p[k]))
        np.testing.assert_allclose(jac[k], point_jacobian(model, q, links[k], p[k]))
    empty_pos, empty_jac = points_positions_and_jacobians(
        model, q, np.zeros(0, dtype=int), np.zeros((0, 3))
    )
    assert empty_pos.shape == (0, 3) and empty_jac.shape == (0, 3, model.n_joints)


@pytest.mark.parametrize("name", ROBOTS)
def test_batched_fk_equals_loop_and_frame0_is_base(name):
    model = get_robot(name)
    qs = np.random.default_rng(4).uniform(-3, 3, (5, model.n_joints))
    batch = forward_kinematics(model, qs)
    assert batch.shape == (5, model.n_joints + 1, 4, 4)
    for q, frames in zip(qs, batch, strict=True):
        np.testing.assert_allclose(frames, forward_kinematics(model, q), atol=1e-14)
        np.testing.assert_array_equal(frames[0], model.base_transform)


def test_with_base_moves_everything_rigidly():
    model = get_robot("jaco")
    b2w = np.eye(4)
    b2w[:3, :3] = [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]
    b2w[:3, 3] = [0.5, -0.2, 0.7]
    placed = with_base(model, b2w)
    q = model.configuration("home")
    np.testing.assert_allclose(ee_pose(placed, q), b2w @ ee_pose(model, q), atol=1e-14)
    j, jp = jacobian(model, q), jacobian(placed, q)
    np.testing.assert_allclose(jp[:3], b2w[:3, :3] @ j[:3], atol=1e-14)
    np.testing.assert_allclose(jp[3:], b2w[:3, :3] @ j[3:], atol=1e-14)
    assert model.base_transform[0, 3] == 0.0  # original untouched


def test_model_is_immutable():
    model = get_robot("ur5")
    with pytest.raises(dataclasses.FrozenInstanceError):
        model.name = "x"
    with pytest.raises(ValueError):
        model.lower_rad[0] = 0.0
    with pytest.raises(ValueError):
        model.points_local_m[0, 0] = 1.0
    with pytest.raises(TypeError):
        model.configurations["new"] = (0.0,) * 6


def test_errors_name_the_problem():
    with pytest.raises(ConfigError, match="known: jaco, ur5"):
        get_robot("puma")
    model = get_robot("jaco")
    with pytest.raises(ConfigError, match="no configuration 'nope'.*home"):
        model.configuration("nope")
    with pytest.raises(ValueError, match=r"expected shape \(\.\.\., 6\)"):
        forward_kinematics(model, np.zeros(5))
    with pytest.raises(ValueError, match="NaN"):
        jacobian(model, [0, 0, np.nan, 0, 0, 0])
    with pytest.raises(ValueError, match="links: indices must be in 0..6"):
        points_positions_and_jacobians(
            model, np.zeros(6), np.array([7]), np.zeros((1, 3))
        )
    with pytest.raises(ConfigError, match="sign"):
        DHRow(a_m=0.0, d_m=0.0, alpha_rad=0.0, sign=2.0)
    with pytest.raises(ConfigError, match="joint_type"):
        DHRow(a_m=0.0, d_m=0.0, alpha_rad=0.0, joint_type="spherical")


@pytest.mark.parametrize("name", ROBOTS)
def test_collision_geometry_places_primitives(name):
    model = get_robot(name)
    q = model.configuration("home")
    geo = collision_geometry(model, q)
    k, m = len(model.capsules), len(model.collision_points)
    assert geo.capsules.shape == (k, 2, 3) and geo.radii.shape == (k,)
    assert geo.points.shape == (m, 3) and geo.point_min_distance.shape == (m,)
    frames = forward_kinematics(model, q)
    for c, seg in zip(model.capsules, geo.capsules, strict=True):
        np.testing.assert_allclose(seg[0], point_position(model, q, c.link, c.p0_m))
        np.testing.assert_allclose(
            seg[1], frames[c.link, :3, :3] @ c.p1_m + frames[c.link, :3, 3]
        )
    # the points lie on their capsule axes, so at distance 0 from some capsule of the link
    for p, link in zip(geo.points, geo.point_link, strict=True):
        segs = geo.capsules[geo.capsule_link == link]
        t = np.clip(
            np.sum((p - segs[:, 0]) * (segs[:, 1] - segs[:, 0]), axis=1)
            / np.maximum(np.sum((segs[:, 1] - segs[:, 0]) ** 2, axis=1), 1e-30),
            0,
            1,
        )
        d = np.linalg.norm(
            p - (segs[:, 0] + t[:, None] * (segs[:, 1] - segs[:, 0])), axis=1
        )
        assert d.min() < 1e-12
