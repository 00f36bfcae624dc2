"""Borgolte's Virtual Hindrance Robot: geometry, safety distances, z rules, limits."""

from __future__ import annotations

import math

import numpy as np
import pytest

from kinect2hull import vhr
from kinect2hull.errors import ConfigError
from kinect2hull.vhr import CylindricalRobot, PairState, VhrParams

R2 = math.sqrt(2.0)


def pair():
    """Robot j at the origin facing +x, robot k 2 m away facing -x (a_kj = 2 m)."""
    rj = CylindricalRobot(name="j", base_xy_m=(0.0, 0.0), base_yaw_rad=0.0)
    rk = CylindricalRobot(name="k", base_xy_m=(2.0, 0.0), base_yaw_rad=math.pi)
    return rj, rk


def exact_xy_distance(rj, qj, rk, qk) -> float:
    (a0, a1), (b0, b1) = vhr.arm_segment_world(rj, qj), vhr.arm_segment_world(rk, qk)
    flat = [(p[0], p[1], 0.0) for p in (a0, a1, b0, b1)]
    return vhr.segment_distance_3d(*flat)[0]


# -- characteristic triangle, hand-computed example ------------------------------------


def test_normal_triangle_hand_computed():
    # Arm j at 45 deg, arm k at 135 deg (world): lines meet at the apex (1, 1); both
    # interior angles 45 deg, alpha = 90 deg, lateral lengths a sin45 / sin90 = sqrt 2.
    rj, rk = pair()
    g = vhr.vhr_geometry(
        rj, (math.radians(45), 1.0, 1.0), rk, (math.radians(-45), 1.3, 1.0)
    )
    assert g.triangle and not g.parallel and not g.crossing
    assert g.a_kj_m == pytest.approx(2.0)
    assert g.phi_kj_rad == pytest.approx(math.radians(45))  # eq. 1
    assert g.phi_jk_rad == pytest.approx(math.radians(-45))
    assert g.phi_p_kj_rad == pytest.approx(math.radians(45))  # eq. 2: TCP half
    assert g.alpha_kj_rad == pytest.approx(math.pi / 2)  # eq. 5
    assert g.r_lat_kj_m == pytest.approx(R2)  # eq. 4
    assert g.r_lat_jk_m == pytest.approx(R2)
    assert g.r_p_kj_m == pytest.approx(1.0)  # eq. 3
    assert g.r_star_kj_m == pytest.approx(R2 - 1.0)  # eq. 6
    # shortest distance: the two TCPs (0.7071, 0.7071) and (1.2929, 0.7071)
    assert g.case == "end-end"
    assert g.d_xy_m == pytest.approx(2.0 - R2)
    # eq. 7-10 closed forms: e' = sqrt(5 - 2 sqrt 2), chi = 28.675 deg, l = sqrt2 - 1
    f = vhr.fig2_distances(g, rj, rk)
    assert f["e_p_kj_m"] == pytest.approx(math.sqrt(5 - 2 * R2))
    assert f["chi_kj_rad"] == pytest.approx(math.atan2(1 / R2, 2 - 1 / R2))
    assert f["d_kj_m"] == pytest.approx(2.0 - R2)
    # perpendicular to the line of arm j, its foot off the arm
    assert f["l_kj_m"] == pytest.approx(R2 - 1.0)
    # VHR (eq. 9-14): aims at k's TCP, r = e', z = z_k
    assert g.phi_vhr_rad == pytest.approx(f["chi_kj_rad"])
    assert g.r_vhr_m == pytest.approx(f["e_p_kj_m"])
    assert g.z_vhr_m == pytest.approx(1.3)
    assert g.dphi_rad == pytest.approx(f["chi_kj_rad"] - math.radians(45))
    assert g.dr_m == pytest.approx(f["e_p_kj_m"] - 1.0)
    assert g.dz_m == pytest.approx(0.3)


def test_backpoint_half_in_triangle():
    # Arm j points away from k (225 deg): its backpoint half (r^t - r = 0.6 m) faces
    # the apex; eq. 2 gives N(phi - pi) and eq. 3 r^t - r.
    rj, rk = pair()
    g = vhr.vhr_geometry(
        rj, (math.radians(-135), 1.0, 1.0), rk, (math.radians(-45), 1.0, 1.0)
    )
    assert g.triangle
    assert g.phi_p_kj_rad == pytest.approx(math.radians(45))
    assert g.r_p_kj_m == pytest.approx(rj.arm_length_m - 1.0)


def test_crossing_arms_aim_at_apex():
    rj, rk = pair()
    g = vhr.vhr_geometry(
        rj, (math.radians(45), 1.0, 1.5), rk, (math.radians(-45), 1.0, 1.5)
    )
    assert g.crossing and g.case == "crossing"
    assert g.r_star_kj_m < 0 and g.r_star_jk_m < 0
    assert g.d_xy_m == 0.0
    assert g.point_k_xy_m == pytest.approx((1.0, 1.0))
    assert g.dphi_rad == pytest.approx(0.0, abs=1e-12)
    assert g.dr_m == pytest.approx(R2 - 1.5)


def test_parallel_third_axes_use_baseline():
    rj, rk = pair()
    # both arms point up (+y): parallel, 2 m apart; the seed aims the VHR along a_kj
    g = vhr.vhr_geometry(rj, (math.pi / 2, 1.0, 1.0), rk, (-math.pi / 2, 1.0, 1.0))
    assert g.parallel and not g.triangle and not g.crossing
    assert g.case == "parallel"
    assert g.phi_vhr_rad == pytest.approx(g.psi_kj_rad)
    assert g.d_xy_m == pytest.approx(2.0)
    # collinear and overlapping (pointing at each other): crossing
    g2 = vhr.vhr_geometry(rj, (0.0, 1.0, 1.2), rk, (0.0, 1.0, 1.2))
    assert g2.parallel and g2.crossing and g2.d_xy_m == 0.0
    assert g2.dphi_rad == pytest.approx(0.0)
    # collinear, not reaching: d = 2 - 0.7 - 0.7
    g3 = vhr.vhr_geometry(rj, (0.0, 1.0, 0.7), rk, (0.0, 1.0, 0.7))
    assert g3.parallel and not g3.crossing
    assert g3.d_xy_m == pytest.approx(0.6)
    assert g3.dphi_rad == pytest.approx(0.0) and g3.dr_m == pytest.approx(0.6)


def test_axis_aligned_with_baseline():
    rj, rk = pair()
    # arm j on a_kj, arm k vertical through its column: perpendicular from j's TCP
    g = vhr.vhr_geometry(rj, (0.0, 1.0, 0.8), rk, (-math.pi / 2, 1.0, 1.2))
    assert g.aligned_j and not g.triangle and not g.crossing
    assert g.case == "perp-on-k"
    assert g.d_xy_m == pytest.approx(1.2)
    assert g.point_k_xy_m == pytest.approx((2.0, 0.0))
    assert g.phi_vhr_rad == pytest.approx(0.0)
    # arm k on the baseline, arm j vertical: perpendicular dropped on arm j
    g2 = vhr.vhr_geometry(rj, (math.pi / 2, 1.0, 1.2), rk, (0.0, 1.0, 0.8))
    assert g2.aligned_k and g2.case == "perp-on-j"
    assert g2.d_xy_m == pytest.approx(1.2)
    # aligned and reaching through the other arm (columns 1 m apart): crossing at k's
    # column, where the VHR aims
    rk1 = CylindricalRobot(name="k", base_xy_m=(1.0, 0.0), base_yaw_rad=math.pi)
    g3 = vhr.vhr_geometry(rj, (0.0, 1.0, 1.4), rk1, (-math.pi / 2, 1.0, 1.2))
    assert g3.aligned_j and g3.crossing and g3.d_xy_m == 0.0
    assert g3.point_k_xy_m == pytest.approx((1.0, 0.0), abs=1e-12)
    assert g3.dr_m == pytest.approx(1.0 - 1.4)


def test_vhr_distance_is_exact_segment_distance_everywhere():
    rng = np.random.default_rng(7)
    rj, rk = pair()
    for _ in range(500):
        qj = (rng.uniform(-3, 3), 1.0, rng.uniform(0.4, 1.4))
        qk = (rng.uniform(-3, 3), 1.0, rng.uniform(0.4, 1.4))
        g = vhr.vhr_geometry(rj, qj, rk, qk)
        assert g.d_xy_m == pytest.approx(exact_xy_distance(rj, qj, rk, qk), abs=1e-12)
        assert g.case in vhr.CASES
        # the VHR point lies on arm k
        (b0, b1) = vhr.arm_segment_world(rk, qk)
        d_on = vhr.segment_distance_3d(
            (*g.point_k_xy_m, 0.0),
            (*g.point_k_xy_m, 0.0),
            (b0[0], b0[1], 0),
            (b1[0], b1[1], 0),
        )[0]
        assert d_on < 1e-9
        assert abs(g.dphi_rad) <= math.pi / 2 + 1e-12  # the facing half


def test_segment_distance_3d_known_cases():
    d, s, t = vhr.segment_distance_3d((0, 0, 0), (1, 0, 0), (0.5, 1, 1), (0.5, -1, 1))
    assert d == pytest.approx(1.0) and s == pytest.approx(0.5) and t == pytest.approx(0.5)
    d, *_ = vhr.segment_distance_3d((0, 0, 0), (1, 0, 0), (2, 0, 0), (3, 0, 0))
    assert d == pytest.approx(1.0)
    d, *_ = vhr.segment_distance_3d((0, 0, 0), (1, 0, 0), (0.5, 0.3, 0), (0.5, 0.3, 0))
    assert d == pytest.approx(0.3)


def test_columns_may_not_coincide():
    rj, _ = pair()
    with pytest.raises(ConfigError, match="columns coincide"):
        vhr.vhr_geometry(rj, (0, 1, 1), rj, (0, 1, 1))


def test_robot_model_validation():
    with pytest.raises(ConfigError, match="arm_length_m"):
        CylindricalRobot(arm_length_m=1.0)
    with pytest.raises(ConfigError, match="z_limits_m"):
        CylindricalRobot(z_limits_m=(1.0, 0.5))
    with pytest.raises(ConfigError, match="a_nominal"):
        CylindricalRobot(a_nominal=(9.0, 1.0, 1.0))
    with pytest.raises(ConfigError, match="delta_0"):
        VhrParams(delta_0=0.5)


# -- T and safety distances ------------------------------------------------------------


def test_danger_time_floor_is_max_velocity():
    assert vhr.danger_time(0.5, 0.1, 1.0) == pytest.approx(0.5)  # slow: |d| / v_max
    assert vhr.danger_time(0.5, -2.0, 1.0) == pytest.approx(0.25)  # fast: |d| / |rate|
    assert vhr.danger_time(0.0, 0.0, 1.0) == 0.0


def test_cosine_ramp_endpoints():
    assert vhr.cosine_ramp(0.0, 0.0, 1.0) == 1.0
    assert vhr.cosine_ramp(-1.0, 0.0, 1.0) == 1.0
    assert vhr.cosine_ramp(1.0, 0.0, 1.0) == 0.0
    assert vhr.cosine_ramp(0.5, 0.0, 1.0) == pytest.approx(0.5)
    xs = np.linspace(0, 1, 101)
    ys = [vhr.cosine_ramp(x, 0.0, 1.0) for x in xs]
    assert np.all(np.diff(ys) <= 1e-15)  # monotone


def test_safety_distance_endpoints_and_interpolation():
    rob = CylindricalRobot()
    p = VhrParams(pythagorean_floor=False)
    d0, dp = p.delta_0, p.delta_prime
    sz, sr = rob.safety_max[1], rob.safety_max[2]
    rho = 1.0
    sp = math.asin(rob.safety_max[0] / rho)
    # maximum: arm j reaches past the VHR (dr <= 0) and points at it
    s = vhr.safety_distances(rob, 0.0, 0.5, -0.1, rho, 0.0, p)
    assert s.z_m == pytest.approx(d0 * sz)
    s = vhr.safety_distances(rob, 0.99 * sp, 0.5, 0.0, rho, 0.0, p)
    assert s.z_m == pytest.approx(d0 * sz)
    # minimum: angular distance beyond delta' delta_phi, or radial beyond delta' delta_r
    assert vhr.safety_distances(rob, dp * sp, 0.0, -0.1, rho, 1.0, p).z_m == 0.0
    assert vhr.safety_distances(rob, 0.0, 0.0, dp * sr, rho, 1.0, p).z_m == 0.0
    # half way along the r ramp: cosine gives one half
    mid = vhr.safety_distances(rob, 0.0, 0.0, 0.5 * dp * sr, rho, 1.0, p)
    assert mid.z_m == pytest.approx(0.5 * d0 * sz)
    # delta_phi and delta_r from the other two axes (eq. 22, 24)
    s = vhr.safety_distances(rob, 0.0, 0.1, -0.1, rho, 0.0, p)
    assert s.phi_rad == pytest.approx(d0 * sp) and s.r_m == pytest.approx(d0 * sr)
    s = vhr.safety_distances(rob, 0.0, dp * sz, -0.1, rho, 0.0, p)
    assert s.phi_rad == 0.0 and s.r_m == 0.0


def test_r_ramp_stays_above_the_safety_circle():
    # why delta_r^max > delta_z^max: the z safety distance along the r ramp must not
    # fall below sqrt(S^2 - dr^2), the z gap needed at horizontal clearance dr.
    rob = CylindricalRobot()
    p = VhrParams(pythagorean_floor=False, delta_0=1.0)
    s_m = rob.safety_max[1]
    for dr in np.linspace(0.0, s_m, 81):
        dz = vhr.safety_distances(rob, 0.0, 0.0, dr, 1.0, 1.0, p).z_m
        assert dz >= math.sqrt(max(0.0, s_m**2 - dr**2)) - 1e-12


def test_pythagorean_floor():
    rob = CylindricalRobot()
    p = VhrParams()
    s = vhr.safety_distances(rob, 1.0, 0.0, 1.0, 1.0, 0.12, p)  # far by (dphi, dr)
    assert s.z_m == pytest.approx(p.delta_0 * math.sqrt(0.2**2 - 0.12**2))


def test_secure_time():
    assert vhr.secure_time(0.3, 0.0, 0.22, 1.5) == 0.0
    assert vhr.secure_time(0.1, 0.0, 0.22, 1.5) == pytest.approx(
        math.sqrt(2 * 0.12 / 1.5)
    )
    # fast approach from outside the target: must brake first, then regain
    assert vhr.secure_time(0.3, -1.0, 0.22, 1.5) > 0.0
    assert vhr.secure_time(0.3, -0.1, 0.22, 1.5) == 0.0  # would stop outside


# -- eq. 32: each rule -----------------------------------------------------------------


def zs(prev, z_j, zd_j, t_phi, t_r, delta_z, z_prog, z_vhr=1.0, zd_vhr=0.0):
    rob = CylindricalRobot()
    return vhr.z_strategy(
        rob, VhrParams(), prev, z_j, zd_j, z_vhr, zd_vhr, t_phi, t_r, delta_z, z_prog
    )


def test_rule_max_when_plane_danger_grows_at_the_last_chance():
    d_max = 1.1 * 0.2
    z, rule, t_kj, zeta = zs(
        PairState(t_phi_s=1.0, t_r_s=0.0), 0.9, 0.0, 0.5, 0.0, 0.2, 1.2
    )
    assert rule == "max" and zeta == 1
    assert t_kj == pytest.approx(math.sqrt(2 * (d_max - 0.1) / 1.5))
    assert z == pytest.approx(1.0 - d_max)  # eq. 31
    # same state, danger not growing: not the max value
    _, rule2, *_ = zs(PairState(t_phi_s=0.5, t_r_s=0.0), 0.9, 0.0, 0.5, 0.0, 0.2, 1.2)
    assert rule2 != "max"
    # growing, but the plane still far compared with 2 t_kj
    _, rule3, *_ = zs(PairState(t_phi_s=9.0, t_r_s=9.0), 0.9, 0.0, 5.0, 5.0, 0.2, 1.2)
    assert rule3 != "max"


def test_rule_keep_for_constant_or_growing_distance_inside_delta():
    prev = PairState(t_phi_s=10.0, t_r_s=10.0)
    z, rule, *_ = zs(prev, 0.9, 0.0, 10.0, 10.0, 0.2, 1.2)  # constant distance
    assert rule == "keep" and z == pytest.approx(1.0 - 0.2)  # eq. 30
    z, rule, *_ = zs(prev, 0.9, -0.1, 10.0, 10.0, 0.2, 1.2)  # growing, not secure
    assert rule == "keep" and z == pytest.approx(0.8)
    # VHR moving: eq. 30 uses its position one cycle ahead
    z, rule, *_ = zs(prev, 0.9, 0.1, 10.0, 10.0, 0.2, 1.2, zd_vhr=0.2)
    assert rule == "keep" and z == pytest.approx(1.0 + 0.2 * 0.01 - 0.2)


def test_rule_normal_for_shrinking_distance():
    prev = PairState(t_phi_s=10.0, t_r_s=10.0)
    z, rule, *_ = zs(prev, 0.75, 0.5, 10.0, 10.0, 0.2, 1.2)
    assert rule == "normal"
    brake = 0.5**2 / (2 * 1.5)
    drift = 0.5 * 0.01
    assert z == pytest.approx(1.0 - (brake + drift + 0.2))  # eq. 29 with T'... zd_vhr = 0
    # with a moving VHR the first term of eq. 29 moves the value by zd_vhr T'
    z2, rule2, *_ = zs(prev, 0.75, 0.5, 0.4, 10.0, 0.2, 1.2, z_vhr=1.0, zd_vhr=-0.1)
    assert rule2 in ("normal", "max")


def test_rule_program_when_safe_or_when_program_is_safer():
    prev = PairState(t_phi_s=10.0, t_r_s=10.0)
    z, rule, *_ = zs(prev, 0.5, 0.0, 10.0, 10.0, 0.0, 0.6)  # no plane danger
    assert rule == "program" and z == 0.6
    z, rule, *_ = zs(prev, 0.9, 0.0, 10.0, 10.0, 0.2, 0.4)  # program goes further away
    assert rule == "program" and z == 0.4
    # robot above the VHR: zeta = -1, the keep value is above
    z, rule, _, zeta = zs(prev, 1.1, 0.0, 10.0, 10.0, 0.2, 0.9)
    assert zeta == -1 and rule == "keep" and z == pytest.approx(1.2)


# -- eq. 33-34: limit clamp and the modified desired vector ----------------------------


def test_clamp_limits():
    assert vhr.clamp_limits(2.0, 0.2, 1.8) == 1.8
    assert vhr.clamp_limits(0.1, 0.2, 1.8) == 0.2
    assert vhr.clamp_limits(1.0, 0.2, 1.8) == 1.0


def test_pair_step_clamps_z_to_the_limit():
    rj, rk = pair()
    # crossing arms, robot j just above the VHR near its upper z limit: the max value
    # 1.75 + 0.22 is cut to 1.8 (eq. 33); the plane strategy then holds the plane
    q_j, q_k = (math.radians(45), 1.78, 1.5), (math.radians(-45), 1.75, 1.5)
    st = PairState(t_phi_s=1.0, t_r_s=1.0)
    out, st2 = vhr.pair_step(
        VhrParams(),
        rj,
        rk,
        st,
        vhr.PairInputs(
            q_j, (0.0, 0.0, 0.0), q_k, (0.0, 0.0, 0.0), (math.radians(45), 1.6, 1.5)
        ),
    )
    assert out.case == "crossing"
    assert out.w_kj[1] == pytest.approx(rj.z_limits_m[1])
    assert out.modified[1]
    assert out.plane_hold and out.modified[2]  # r retracted: both plane axes inside
    assert isinstance(st2, PairState) and st2.held_axis == 2


def test_pair_step_leaves_far_arms_alone():
    rj, rk = pair()
    w = (math.radians(80), 1.0, 0.6)
    out, _ = vhr.pair_step(
        VhrParams(),
        rj,
        rk,
        PairState(),
        vhr.PairInputs(
            w, (0.0, 0.0, 0.0), (math.radians(80), 1.0, 0.6), (0.0, 0.0, 0.0), w
        ),
    )
    assert out.w_kj == w and out.modified == (False, False, False)
    assert out.rule == "program"
    assert len(out.state_vhr) == 6  # eq. 14


def test_cell_step_three_robots_pairwise():
    robots = (
        CylindricalRobot(name="a", base_xy_m=(-1.0, 0.0)),
        CylindricalRobot(name="b", base_xy_m=(1.0, 0.0), base_yaw_rad=math.pi),
        CylindricalRobot(name="c", base_xy_m=(0.0, 1.8), base_yaw_rad=-math.pi / 2),
    )
    q = ((0.0, 1.0, 1.2), (0.0, 0.9, 1.2), (0.0, 1.5, 0.5))
    qd = ((0.0, 0.0, 0.0),) * 3
    w = ((0.0, 1.0, 1.2), (0.0, 1.2, 1.2), (0.0, 1.5, 0.5))
    cmd, outs, st = vhr.cell_step(
        VhrParams(), robots, (False, True, True), vhr.CellState(), q, qd, w
    )
    assert set(outs) == {(1, 0), (1, 2), (2, 0), (2, 1)}  # robot a does not avoid
    assert cmd[0] == w[0]
    assert cmd[1][1] < 1.0 - 0.2  # b's arm crosses a's: b keeps below a
    assert set(st.pairs) == set(outs)


def test_axis_step_limits_velocity_and_acceleration():
    q, qd = 0.0, 0.0
    vs = []
    for _ in range(300):
        q_new, qd_new = vhr.axis_step(q, qd, 1.0, 0.0, 1.0, 3.0, 0.01)
        assert abs(qd_new) <= 1.0 + 1e-12
        assert abs(qd_new - qd) <= 3.0 * 0.01 + 1e-12
        q, qd = q_new, qd_new
        vs.append(qd)
    assert q == pytest.approx(1.0, abs=1e-3) and abs(qd) < 1e-2
    assert max(vs) == pytest.approx(1.0)


def test_hot_path_matches_the_seed_construction():
    # pair_step uses _vhr_fast; vhr_geometry the full construction with the triangle
    rng = np.random.default_rng(3)
    rj, rk = pair()
    for _ in range(500):
        qj = (rng.uniform(-3, 3), rng.uniform(0.2, 1.8), rng.uniform(0.4, 1.4))
        qk = (rng.uniform(-3, 3), rng.uniform(0.2, 1.8), rng.uniform(0.4, 1.4))
        g = vhr.vhr_geometry(rj, qj, rk, qk)
        d_xy, case, px, py, phi_v, z_v, r_v, half, dphi, dz, dr = vhr._vhr_fast(
            rj, qj, rk, qk
        )
        assert d_xy == pytest.approx(g.d_xy_m, abs=1e-12)
        assert (case == "crossing") == g.crossing
        assert (px, py) == pytest.approx(g.point_k_xy_m, abs=1e-9)
        assert math.cos(phi_v - g.phi_vhr_rad) == pytest.approx(1.0)
        assert (z_v, r_v, half) == pytest.approx((g.z_vhr_m, g.r_vhr_m, g.half_j))
        assert (dz, dr) == pytest.approx((g.dz_m, g.dr_m))
        assert math.cos(dphi - g.dphi_rad) == pytest.approx(1.0)
