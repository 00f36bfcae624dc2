"""Sliding filter: eq. 3.11 transfer, joint-limit/singularity normals, the corner case."""

import numpy as np
import pytest

from kinect2hull.collision import HullSet
from kinect2hull.control import (
    ControlInputs,
    Environment,
    HalfSpace,
    sliding,
    upright_zone,
)
from kinect2hull.control.limitations import (
    KIND_JOINT,
    LimitationConfig,
    eq31_normal,
    gather,
    kinematics,
    twist_rows,
)
from kinect2hull.robots import collision_geometry, get_robot
from kinect2hull.robots.dh import (
    ee_pose,
    forward_kinematics,
    jacobian,
    point_jacobian,
    points_positions,
)
from kinect2hull.robots.singularities import singularity_states
from kinect2hull.sim.replay import start_configuration

JACO = get_robot("jaco")
CFG = LimitationConfig()


def _box(lo, hi):
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    c = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float)
    return lo + c * (hi - lo)


def test_eq311_transfer_against_finite_differences():
    rng = np.random.default_rng(1)
    q = JACO.configuration("home") + rng.normal(scale=0.2, size=6)
    kin = kinematics(JACO, q, CFG)
    assert kin.damping == 0.0  # well conditioned: J# = J⁻¹, the seed's formula
    link, p_local = 3, np.array([0.0, 0.0, -0.1])  # a point on the forearm
    jp = point_jacobian(JACO, q, link, p_local)
    n = rng.normal(size=3)
    n /= np.linalg.norm(n)
    l_vp = (jp @ np.linalg.inv(kin.jac)).T @ n  # eq. 3.11 literally
    assert np.allclose(l_vp, (n @ jp) @ kin.pinv, atol=1e-10)
    eps = 1e-6
    for _ in range(5):
        v = rng.normal(size=6)
        v -= min(0.0, l_vp @ v) * l_vp / (l_vp @ l_vp)  # make it satisfy l_vp·v >= 0
        qdot = kin.pinv @ v
        p0 = points_positions(JACO, q, np.array([link]), p_local[None])[0]
        p1 = points_positions(JACO, q + eps * qdot, np.array([link]), p_local[None])[0]
        rate = n @ (p1 - p0) / eps  # finite-difference rate of the point along n
        assert rate == pytest.approx(l_vp @ v, abs=1e-5)
        assert rate >= -1e-5  # the limitation at P is respected


def test_transfer_holds_through_damping_near_a_singularity():
    q = JACO.configuration("home").copy()
    q[4] = np.pi + 0.02  # JACO wrist nearly singular (q5 = π)
    kin = kinematics(JACO, q, CFG)
    assert kin.damping > 0
    a = np.array([0.3, -0.2, 0.5, 0.1, 0.0, 0.2])
    row = a @ kin.pinv
    v = np.array([0.05, -0.02, 0.01, 0.1, 0.3, -0.2])
    assert row @ v == pytest.approx(a @ (kin.pinv @ v), rel=1e-12)


def test_joint_limit_normals():
    q = JACO.configuration("home").copy()
    q[1] = JACO.lower_rad[1] + 0.1  # j2 near its lower limit
    kin = kinematics(JACO, q, CFG)
    lim = gather(JACO, q, Environment(), CFG, kin)
    i = lim.labels.index("j2:lower")
    assert lim.kind[i] == KIND_JOINT and lim.dist[i] == pytest.approx(0.1)
    assert np.array_equal(lim.rows_q[i], np.eye(6)[1])
    # transfer mode: row · v is exactly q̇_2 of the joint motion sent
    row = twist_rows(lim, kin)[i]
    v = np.array([0.02, 0.01, -0.03, 0.1, 0.0, 0.05])
    assert row @ v == pytest.approx((kin.pinv @ v)[1])
    # eq. 3.1 mode: the row is along -l, l = J θ̇ / ||J θ̇|| with θ̇ = -e_2
    row31 = twist_rows(lim, kin, "eq3.1")[i]
    l_ = eq31_normal(JACO, q, -np.eye(6)[1])
    assert np.allclose(l_, jacobian(JACO, q) @ -np.eye(6)[1] / np.linalg.norm(
        jacobian(JACO, q)[:, 1]))  # fmt: skip
    assert np.allclose(row31 / np.linalg.norm(row31), -l_)
    # motion along l reaches the limit at the rate the row predicts
    assert row31 @ l_ == pytest.approx(-1.0 / np.linalg.norm(jacobian(JACO, q)[:, 1]))


def test_singularity_normal_is_eq31():
    q = JACO.configuration("home").copy()
    q[4] = np.pi + 0.1
    for s in singularity_states(JACO, q):
        assert np.allclose(s.normal, eq31_normal(JACO, q, s.qdot_toward))


def _drive(q, twist, env, steps, params=None):
    params = params or sliding.SlidingParams(JACO)
    state = sliding.initial_state(params, q)
    outs = []
    for _ in range(steps):
        out, state = sliding.step(params, state, ControlInputs(q, twist, env))
        q = q + out.qdot * CFG.dt_s
        outs.append(out)
    return q, outs


def test_joint_limit_is_never_crossed():
    q = JACO.configuration("home").copy()
    q[1] = JACO.lower_rad[1] + 0.12
    # the twist that drives j2 down at 0.5 rad/s
    twist = jacobian(JACO, q) @ (-0.5 * np.eye(6)[1])
    q_end, outs = _drive(q, twist, Environment(), 60)
    assert q_end[1] >= JACO.lower_rad[1] + CFG.joint_margin_rad - 1e-4
    assert any("j2:lower" in o.active for o in outs)


def test_singularity_is_not_entered():
    q = JACO.configuration("home").copy()
    q[4] = np.pi + 0.3  # wrist measure ~0.3, d_min 0.05
    twist = jacobian(JACO, q) @ (-0.6 * np.eye(6)[4])
    q_end, outs = _drive(q, twist, Environment(), 80)
    wrist = [s for s in singularity_states(JACO, q_end) if s.name == "wrist"][0]
    assert abs(wrist.measure) >= 0.05 - 1e-3
    assert any("singularity:wrist" in o.active for o in outs)


def test_corner_between_box_and_table_slides_along_the_line():
    q = start_configuration(JACO, np.array([0.40, 0.0, 0.10]))
    geo = collision_geometry(JACO, q)
    use = ~np.isin(geo.capsule_link, (0, 1))
    low = (geo.capsules[use, :, 2].min(axis=1) - geo.radii[use]).min()
    front = (geo.capsules[use, :, 0].max(axis=1) + geo.radii[use]).max()
    c = CFG.clearance_m
    table_z = low - c - 0.002
    box = _box([front + c + 0.002, -0.3, table_z], [front + 0.2, 0.3, table_z + 0.2])
    env = Environment(
        HullSet.from_vertices([box], ["box"]),
        (HalfSpace(np.array([0.0, 0.0, 1.0]), -table_z, (0, 1), "table"),),
    )
    twist = np.array([0.05, 0.05, -0.05, 0.0, 0.0, 0.0])  # into box, into table, along
    p0 = ee_pose(JACO, q)[:3, 3]
    q_end, outs = _drive(q, twist, env, 100)
    late = outs[20:]
    assert all(any(a.endswith(":box") for a in o.active) for o in late)
    assert all(any(a.endswith(":table") for a in o.active) for o in late)
    assert min(o.n_active for o in late) >= 2
    d = min(o.min_distance_m for o in outs)
    assert d >= c - 1e-4
    ex = np.array([o.twist_executed[:3] for o in late])
    # motion along the box/table intersection line (y), kept at full speed
    assert np.all(np.abs(ex[:, 1] - 0.05) < 0.005)
    assert np.all(np.abs(ex[:, [0, 2]]) < 0.005)
    p1 = ee_pose(JACO, q_end)[:3, 3]
    assert p1[1] - p0[1] == pytest.approx(0.05, abs=0.01)  # 1 s at 5 cm/s


def test_virtual_zone_forbids_tilting():
    q = JACO.configuration("home")
    p = ee_pose(JACO, q)[:3, 3]
    env = Environment(zones=(upright_zone(p - 0.2, p + 0.2),))
    out, _ = sliding.step(sliding.SlidingParams(JACO), sliding.SlidingState(),
                          ControlInputs(q, np.array([0.02, 0, 0, 0.3, -0.2, 0.1]), env))  # fmt: skip
    assert np.allclose(out.twist_filtered[3:5], 0.0, atol=1e-9)
    assert out.twist_filtered[5] == pytest.approx(0.1)
    assert out.twist_filtered[0] == pytest.approx(0.02)


def test_velocity_limits_and_infeasible_modes():
    q = JACO.configuration("home")
    out, _ = sliding.step(sliding.SlidingParams(JACO), sliding.SlidingState(),
                          ControlInputs(q, np.array([2.0, 0, 0, 0, 0, 0])))  # fmt: skip
    assert np.all(np.abs(out.qdot) <= JACO.velocity_limit_rad_s + 1e-12)
    assert out.scale < 1.0
    cmd = np.array([0.1, 0.0, 0.0, 0.0, 0.0, 0.0])
    assert np.allclose(out.twist_executed / np.linalg.norm(out.twist_executed),
                       jacobian(JACO, q) @ (out.qdot / out.scale) /
                       np.linalg.norm(jacobian(JACO, q) @ (out.qdot / out.scale)))  # fmt: skip
    # two walls already inside the clearance on both sides: infeasible
    frames = forward_kinematics(JACO, q)
    geo = collision_geometry(JACO, q, frames)
    hand = geo.capsules[6].mean(axis=0)
    walls = (HalfSpace(np.array([1.0, 0, 0]), -(hand[0] - 0.07), (0, 1, 2, 3, 4, 5), "w1"),
             HalfSpace(np.array([-1.0, 0, 0]), hand[0] + 0.07, (0, 1, 2, 3, 4, 5), "w2"))  # fmt: skip
    env = Environment(planes=walls)
    stop = sliding.SlidingParams(JACO, sliding.SlidingConfig(on_infeasible="stop"))
    out, _ = sliding.step(stop, sliding.SlidingState(), ControlInputs(q, cmd, env))
    assert out.status == "stopped" and np.allclose(out.qdot, 0.0)
    out, _ = sliding.step(sliding.SlidingParams(JACO), sliding.SlidingState(),
                          ControlInputs(q, cmd, env))  # fmt: skip
    assert out.status == "infeasible"
    with pytest.raises(ValueError, match="on_infeasible"):
        sliding.SlidingParams(JACO, sliding.SlidingConfig(on_infeasible="bounce"))
