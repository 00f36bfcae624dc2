"""Singularity measures, their joint motions and Jacobian conditioning."""

from __future__ import annotations

import numpy as np
import pytest

from kinect2hull.robots import get_robot
from kinect2hull.robots import ur5 as ur5_mod
from kinect2hull.robots.dh import jacobian
from kinect2hull.robots.singularities import (
    condition_number,
    manipulability,
    singular_values,
    singularity_measures,
    singularity_states,
)

UR5 = get_robot("ur5")
JACO = get_robot("jaco")


def test_ur5_measures_are_the_analytic_factors_of_det_j():
    rng = np.random.default_rng(21)
    for q in rng.uniform(-np.pi, np.pi, (50, 6)):
        m = singularity_measures(UR5, q)
        c2, c23, s234 = np.cos(q[1]), np.cos(q[1] + q[2]), np.sin(q[1] + q[2] + q[3])
        rho = ur5_mod.A2 * c2 + ur5_mod.A3 * c23 + ur5_mod.D5 * s234
        assert abs(m["wrist"]) == pytest.approx(abs(np.sin(q[4])), abs=1e-12)
        assert m["elbow"] == pytest.approx(np.sin(q[2]), abs=1e-12)
        assert abs(m["shoulder"]) == pytest.approx(abs(rho), abs=1e-12)
        det = np.linalg.det(jacobian(UR5, q))
        product = ur5_mod.A2 * ur5_mod.A3 * m["wrist"] * m["elbow"] * m["shoulder"]
        assert det == pytest.approx(product, abs=1e-12)


def test_ur5_wrist_motion_is_the_seeds_unit_joint_vector():
    # eq. 3.2-3.4: θ̇ = [0, 0, 0, 0, ∓1, 0], toward the nearer of q5 ∈ {0, π}
    for q5, sign in ((0.3, -1.0), (-0.3, 1.0), (np.pi - 0.3, 1.0), (-np.pi + 0.3, -1.0)):
        q = np.array([0.1, -1.2, 1.1, -0.5, q5, 0.2])
        wrist = singularity_states(UR5, q)[0]
        assert wrist.name == "wrist"
        np.testing.assert_allclose(wrist.qdot_toward, [0, 0, 0, 0, sign, 0], atol=1e-12)
        j = jacobian(UR5, q)
        np.testing.assert_allclose(wrist.normal, j[:, 4] * sign / np.linalg.norm(j[:, 4]))


@pytest.mark.parametrize("model", [UR5, JACO], ids=["ur5", "jaco"])
def test_gradients_match_finite_differences_and_motion_reduces_measure(model):
    rng = np.random.default_rng(22)
    h = 1e-6
    for q in rng.uniform(0.5, 5.0, (10, 6)):
        states = singularity_states(model, q)
        for k, st in enumerate(states):
            fd = np.zeros(6)
            for j in range(6):
                dq = np.zeros(6)
                dq[j] = h
                fd[j] = (
                    singularity_states(model, q + dq)[k].measure
                    - singularity_states(model, q - dq)[k].measure
                ) / (2 * h)
            np.testing.assert_allclose(st.gradient, fd, atol=1e-7)
            assert np.linalg.norm(st.qdot_toward) == pytest.approx(1.0)
            after = singularity_states(model, q + 1e-3 * st.qdot_toward)[k].measure
            assert abs(after) < abs(st.measure)
            assert np.linalg.norm(st.normal) == pytest.approx(1.0)


def test_ur5_singular_sets_are_rank_losses():
    q = np.array([0.4, -1.0, 1.3, -0.8, 1.0, 0.5])
    for k, joint in ((0, 4), (1, 2)):  # wrist s5 = 0, elbow s3 = 0
        qs = q.copy()
        qs[joint] = 0.0
        assert singularity_states(UR5, qs)[k].measure == pytest.approx(0.0, abs=1e-15)
        assert singular_values(jacobian(UR5, qs))[-1] < 1e-12
        assert condition_number(jacobian(UR5, qs)) > 1e12
    # shoulder: put q2 where a2 c2 + a3 c23 + d5 s234 = 0 by bisection
    from scipy.optimize import brentq

    def rho(x):
        return singularity_measures(UR5, np.r_[q[0], x, q[2:]])["shoulder"]

    xs = np.linspace(-np.pi, np.pi, 73)
    vals = [rho(x) for x in xs]
    k = next(i for i in range(72) if vals[i] * vals[i + 1] < 0)
    qs = np.r_[q[0], brentq(rho, xs[k], xs[k + 1], xtol=1e-14), q[2:]]
    assert singular_values(jacobian(UR5, qs))[-1] < 1e-9


def test_jaco_measures_find_its_near_singular_sets():
    # the 60° wrist is not spherical: q5 = 0 (axes 4 and 6 parallel) and the
    # stretched/over-the-base arm are near-singular, not exact rank losses
    rng = np.random.default_rng(23)
    qs = rng.uniform(0.0, 2 * np.pi, (60, 6))
    qs[:, 1] = rng.uniform(JACO.lower_rad[1], JACO.upper_rad[1], 60)
    qs[:, 2] = rng.uniform(JACO.lower_rad[2], JACO.upper_rad[2], 60)
    free = [singular_values(jacobian(JACO, q))[-1] for q in qs]
    wrist = []
    for q in qs:
        q = q.copy()
        q[4] = 0.0
        assert singularity_measures(JACO, q)["wrist"] == pytest.approx(0.0, abs=1e-12)
        wrist.append(singular_values(jacobian(JACO, q))[-1])
    assert np.median(wrist) < 0.3 * np.median(free)
    candle = JACO.configuration("candle")
    assert all(abs(v) < 1e-9 for v in singularity_measures(JACO, candle).values())


def test_conditioning_helpers():
    j = np.diag([2.0, 1.0, 1.0, 0.5, 1.0, 1.0])
    assert manipulability(j) == pytest.approx(1.0)
    assert condition_number(j) == pytest.approx(4.0)
    # L scales only the translational rows
    assert singular_values(j, length_m=2.0) == pytest.approx(
        [1.0, 1.0, 1.0, 0.5, 0.5, 0.5]
    )
    j_home = jacobian(UR5, UR5.configuration("home"))
    assert manipulability(j_home) == pytest.approx(abs(np.linalg.det(j_home)))
    assert condition_number(np.zeros((6, 6))) == float("inf")
    with pytest.raises(ValueError, match="length_m"):
        singular_values(j, length_m=0.0)
