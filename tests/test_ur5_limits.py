"""UR5 limitations in 6-D: derived tolerances, joint limits, singularities (eq. 3.1),
obstacles anywhere on the links (eq. 3.11), virtual objects with > 3 components,
sliding options (slide vs stop), and several at once."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from kinect2hull.collision import HullSet
from kinect2hull.control import ControlInputs, Environment, sliding, upright_zone
from kinect2hull.control import options as opt
from kinect2hull.control.limitations import gather, kinematics, twist_rows
from kinect2hull.control.ur5_limits import (
    BAND_SAFETY,
    UR5_DT_S,
    _to_measure,
    ur5_limitation_config,
)
from kinect2hull.robots import get_robot
from kinect2hull.robots.dh import ee_pose, jacobian
from kinect2hull.robots.singularities import singular_values, singularity_states
from kinect2hull.sim.experiment import box_hull, clearance

UR5 = get_robot("ur5")
HOME = UR5.configuration("home")
#: home with the elbow and wrist off their extremes (their measures' gradients vanish
#: at |m| = 1), a start for Newton steps on the measures
BENT = HOME + np.array([0.0, 0.0, -0.4, 0.0, 0.5, 0.0])
LC = ur5_limitation_config()
LC31 = ur5_limitation_config(limit_normals="eq3.1")


def _params(option="all", lc=LC, model=UR5):
    return opt.OptionsParams(model, opt.options_config(option, sliding.SlidingConfig(lc)))


def _run(params, q, twist, env=None, steps=80, each=None):
    env = Environment() if env is None else env
    q = np.array(q, dtype=np.float64)
    for _ in range(steps):
        tw = twist(q) if callable(twist) else twist
        out, _ = opt.step(params, opt.OptionsState(), ControlInputs(q, tw, env))
        q = q + out.qdot * params.limits.dt_s
        if each is not None:
            each(q, out)
    return q, out


def test_derived_tolerances_follow_period_and_conditioning():
    smin = dict(LC.singularity_min)
    assert set(smin) == {"wrist", "elbow", "shoulder"}
    for d in smin.values():
        assert 0.01 < d < 0.3
    # one period at the fastest joint, times the safety factor
    assert LC.joint_gather_rad == pytest.approx(BAND_SAFETY * np.pi * UR5_DT_S)
    assert LC.singularity_gather >= BAND_SAFETY * np.pi * UR5_DT_S  # wrist: |∇m| <= 1
    assert LC.gather_m > LC.clearance_m
    # a slower controller needs a wider band (same conditioning)
    slow = ur5_limitation_config(dt_s=2 * UR5_DT_S)
    assert slow.joint_gather_rad == pytest.approx(2 * LC.joint_gather_rad)
    assert dict(slow.singularity_min) == pytest.approx(smin)
    # at the wrist d_min, the home arm is still conditioned above the DLS onset
    q = _to_measure(UR5, BENT, 0, smin["wrist"])
    s = singular_values(jacobian(UR5, q), LC.length_m)
    assert s[-1] >= LC.sigma_damping * 0.999


def test_joint_limit_slides_and_is_never_crossed(lc=LC):
    hi = UR5.upper_rad.copy()
    hi[0] = 0.1  # a cell limit on the base joint, 0.1 rad from home
    model = replace(UR5, upper_rad=hi)
    jac = jacobian(model, HOME)
    tang = jac[:3, 0] / np.linalg.norm(jac[:3, 0])  # tool direction of q1 > 0
    tw = np.r_[0.1 * tang + np.array([0.0, 0.0, -0.05]), 0, 0, 0]
    seen = []
    q, _ = _run(_params("all", lc, model), HOME, tw, steps=60,
                each=lambda q, o: seen.append(q[0]))  # fmt: skip
    assert max(seen) <= hi[0] - lc.joint_margin_rad + 1e-6
    assert max(seen) > hi[0] - lc.joint_margin_rad - 0.01  # it went up to the margin
    # sliding: the downward part of the command still moves the tool
    assert ee_pose(model, q)[2, 3] < ee_pose(model, HOME)[2, 3] - 0.05


def test_eq31_normal_of_the_wrist_is_j_times_unit_q5():
    q = HOME.copy()
    q[4] = -0.3
    st = {s.name: s for s in singularity_states(UR5, q)}["wrist"]
    td = np.zeros(6)
    td[4] = 1.0 if q[4] < 0 else -1.0  # toward θ5 = 0 (eq. 3.4: [0,0,0,0,∓1,0])
    w = jacobian(UR5, q) @ td
    np.testing.assert_allclose(st.normal, w / np.linalg.norm(w), atol=1e-9)


@pytest.mark.parametrize(
    "family, lc",
    [(0, LC), (1, LC), (2, LC), (0, LC31)],
    ids=["wrist", "elbow", "shoulder", "wrist-eq3.1"],
)
def test_singularity_is_kept_at_its_derived_distance(family, lc):
    # (the seed's eq. 3.1 normals hold the wrist, whose measure depends on q5 only;
    # for the elbow and shoulder they let the measure through d_min once the DLS
    # damping is on — measured, see the report — so "transfer" is the default)
    name = UR5.singularities[family].name
    d_min = dict(lc.singularity_min)[name]
    q0 = _to_measure(UR5, BENT, family, d_min + lc.singularity_gather + 0.02)
    assert q0 is not None

    def toward(q):  # the operator drives straight at the singularity (eq. 3.1)
        st = singularity_states(UR5, q)[family]
        return 0.5 * jacobian(UR5, q) @ st.qdot_toward

    ms = []

    def each(q, o):
        ms.append(abs(singularity_states(UR5, q)[family].measure))

    _run(_params("all", lc), q0, toward, steps=60, each=each)
    assert min(ms) >= 0.95 * d_min
    assert min(ms) < d_min + lc.singularity_gather  # it did get close


def test_obstacle_on_the_forearm_is_transferred_with_eq_3_11():
    # a box under the forearm; the effector command lowers the whole arm
    frames_q = HOME.copy()
    fore = [i for i, c in enumerate(UR5.capsules) if c.name == "forearm"][0]
    hull = box_hull((0.25, 0.10, 0.30), (0.12, 0.12, 0.12), "b", 0)
    env = Environment(hullset=HullSet.from_hulls([hull]))
    lc = replace(LC, sigma_damping=1e-6)  # no damping: J# = J⁻¹ exactly
    kin = kinematics(UR5, frames_q, lc)
    lim = gather(UR5, frames_q, env, lc, kin)
    rows = twist_rows(lim, kin)
    assert len(lim) > 0
    i = int(np.argmin(lim.dist))
    assert lim.labels[i].startswith("forearm") or lim.labels[i].startswith("upper_arm")
    # eq. 3.11: l_vp = (J_p J⁻¹)ᵀ l_p with l_p the 3-D normal at the closest point
    # eq. 3.11: l_vp = (J_p J⁻¹)ᵀ l_p = J⁻ᵀ (J_pᵀ l_p) = J⁻ᵀ a_i, exactly
    np.testing.assert_allclose(rows[i], np.linalg.inv(kin.jac).T @ lim.rows_q[i],
                               atol=1e-9)  # fmt: skip
    # and a_i is J_pᵀ l_p at a point of the link's capsule core (not the effector)
    _closest_core(lim, i, UR5, env, kin)
    assert fore >= 0


def _closest_core(lim, i, model, env, kin):
    # recompute the row's application point from the gathered joint-space row: the
    # point p on the link with J_pᵀ n = a_i; solve in the least-squares sense over the
    # capsule's core segment by sampling
    from kinect2hull.robots.dh import _linear_jacobians

    link = 3 if lim.labels[i].startswith("forearm") else 2
    cap = [c for c in model.capsules if lim.labels[i].startswith(c.name + ":")][0]
    fr = kin.frames[link]
    best, best_e = None, np.inf
    for t in np.linspace(0, 1, 401):
        pl = (1 - t) * np.asarray(cap.p0_m) + t * np.asarray(cap.p1_m)
        p = fr[:3, :3] @ pl + fr[:3, 3]
        jp = _linear_jacobians(model, kin.frames, np.array([link]), p[None])[0]
        e = np.linalg.norm(jp.T @ lim.normal3[i] - lim.rows_q[i])
        if e < best_e:
            best, best_e = p, e
    assert best_e < 1e-3
    return best


def test_obstacle_anywhere_on_the_links_is_never_penetrated():
    hull = box_hull((0.25, 0.10, 0.30), (0.12, 0.12, 0.12), "b", 0)
    hs = HullSet.from_hulls([hull])
    env = Environment(hullset=hs)
    d = []

    def each(q, o):
        d.append(clearance(UR5, hs, -np.inf, kinematics(UR5, q, LC).frames))

    _run(_params(), HOME, np.r_[-0.05, 0.0, -0.1, 0, 0, 0], env, steps=80, each=each)
    assert min(d) >= LC.clearance_m - 1e-3
    assert min(d) < LC.clearance_m + 2e-3  # the forearm reached the box and slid


def test_upright_zone_forbids_rotations_about_x_and_y_only():
    p = ee_pose(UR5, HOME)[:3, 3]
    zone = upright_zone(p - 0.2, p + 0.2)
    env = Environment(zones=(zone,))
    tw = np.array([0.05, 0.02, -0.03, 0.4, -0.3, 0.5])
    out, _ = opt.step(_params(), opt.OptionsState(), ControlInputs(HOME, tw, env))
    np.testing.assert_allclose(out.twist_executed[3:5], 0.0, atol=1e-9)
    np.testing.assert_allclose(out.twist_executed[[0, 1, 2, 5]], tw[[0, 1, 2, 5]],
                               atol=1e-9)  # fmt: skip
    assert sum(a.startswith("upright") for a in out.active) >= 2
    # outside the zone nothing is filtered
    far = Environment(zones=(upright_zone(p + 1.0, p + 1.2),))
    out2, _ = opt.step(_params(), opt.OptionsState(), ControlInputs(HOME, tw, far))
    np.testing.assert_allclose(out2.twist_executed, tw, atol=1e-9)


def test_several_limitations_at_once_translation_and_orientation():
    hi = UR5.upper_rad.copy()
    hi[0] = 0.12
    model = replace(UR5, upper_rad=hi)
    hull = box_hull((0.25, 0.10, 0.30), (0.12, 0.12, 0.12), "b", 0)
    hs = HullSet.from_hulls([hull])
    p = ee_pose(model, HOME)[:3, 3]
    env = Environment(hullset=hs, zones=(upright_zone(p - 0.5, p + 0.5),))
    jac = jacobian(model, HOME)
    tang = jac[:3, 0] / np.linalg.norm(jac[:3, 0])
    tw = np.r_[0.08 * tang + np.array([-0.04, 0.0, -0.08]), 0.3, 0.3, 0.2]
    rec = {"d": [], "q1": [], "wxy": [], "n_active": []}

    def each(q, o):
        rec["d"].append(clearance(model, hs, -np.inf, kinematics(model, q, LC).frames))
        rec["q1"].append(q[0])
        rec["wxy"].append(np.abs(o.twist_executed[3:5]).max())
        rec["n_active"].append(o.n_active)

    q, _ = _run(_params("all", LC, model), HOME, tw, env, steps=100, each=each)
    assert min(rec["d"]) >= LC.clearance_m - 1e-3
    assert max(rec["q1"]) <= hi[0] - LC.joint_margin_rad + 1e-6
    assert max(rec["wxy"]) < 1e-8
    assert max(rec["n_active"]) >= 3  # joint limit, obstacle and zone rows together


def test_options_all_equals_the_sliding_filter():
    hull = box_hull((0.25, 0.10, 0.30), (0.12, 0.12, 0.12), "b", 0)
    env = Environment(hullset=HullSet.from_hulls([hull]))
    tw = np.array([-0.05, 0.0, -0.1, 0.1, 0.0, 0.2])
    a, _ = opt.step(_params(), opt.OptionsState(), ControlInputs(HOME, tw, env))
    b, _ = sliding.step(sliding.SlidingParams(UR5, sliding.SlidingConfig(LC)),
                        sliding.SlidingState(), ControlInputs(HOME, tw, env))  # fmt: skip
    np.testing.assert_allclose(a.qdot, b.qdot, atol=1e-12)


def test_stop_option_scales_along_the_command_slide_option_redirects():
    hi = UR5.upper_rad.copy()
    hi[0] = 0.052  # inside the gathering band, 2 mrad of joint travel left
    model = replace(UR5, upper_rad=hi)
    jac = jacobian(model, HOME)
    tang = jac[:3, 0] / np.linalg.norm(jac[:3, 0])
    tw = np.r_[0.1 * tang + np.array([0.0, 0.0, -0.1]), 0, 0, 0]
    stop, _ = opt.step(_params("obstacles", LC, model), opt.OptionsState(),
                       ControlInputs(HOME, tw, Environment()))  # fmt: skip
    slide, _ = opt.step(_params("all", LC, model), opt.OptionsState(),
                        ControlInputs(HOME, tw, Environment()))  # fmt: skip
    # stop: same direction, shorter
    cos = (
        stop.twist_filtered
        @ tw
        / np.linalg.norm(stop.twist_filtered)
        / np.linalg.norm(tw)
    )
    assert cos == pytest.approx(1.0, abs=1e-9)
    assert np.linalg.norm(stop.twist_filtered) < 0.5 * np.linalg.norm(tw)
    assert stop.status in ("scaled", "stopped")
    # slide: keeps the downward part of the command in full
    assert slide.twist_executed[2] == pytest.approx(-0.1, abs=0.02)
    for out in (stop, slide):
        assert HOME[0] + out.qdot[0] * LC.dt_s <= hi[0] - LC.joint_margin_rad + 1e-9


def test_stop_scale_cases():
    rows = np.array([[1.0, 0, 0, 0, 0, 0]])
    v = np.array([-2.0, 1, 0, 0, 0, 0])
    s, i = opt.stop_scale(rows, np.array([-1.0]), v)
    assert (s, i) == (0.5, 0)
    s, i = opt.stop_scale(rows, np.array([-3.0]), v)
    assert (s, i) == (1.0, -1)
    s, _ = opt.stop_scale(rows, np.array([0.5]), v)  # already inside: hold
    assert s == 0.0
    with pytest.raises(ValueError, match="unknown limitation types"):
        opt.OptionsConfig(slide=("walls",))
    with pytest.raises(ValueError, match="option"):
        opt.options_config("some")
