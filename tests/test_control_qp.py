"""The sliding filter's exact QP: projection, line, cone, infeasible, degenerate."""

import numpy as np
import pytest
from scipy.optimize import minimize

from kinect2hull.control.qp import project_polyhedron


def test_unconstrained_and_satisfied():
    ud = np.array([1.0, 2.0, 3.0])
    r = project_polyhedron(ud, np.zeros((0, 3)), np.zeros(0))
    assert r.feasible and np.array_equal(r.u, ud) and r.active.size == 0
    r = project_polyhedron(ud, np.array([[1.0, 0, 0]]), np.array([0.0]))
    assert r.feasible and np.allclose(r.u, ud) and r.active.size == 0


def test_one_plane_is_the_projection():
    ud = np.array([1.0, -2.0, 0.5, 0.0, 0.0, 0.0])
    n = np.array([[0.0, 1.0, 0.0, 0.0, 0.0, 0.0]])
    r = project_polyhedron(ud, 3.0 * n, np.array([0.0]))  # any row scale
    assert r.feasible and r.active.tolist() == [0]
    assert np.allclose(r.u, [1.0, 0.0, 0.5, 0, 0, 0])
    assert np.allclose(r.multipliers, [2.0])


def test_two_planes_give_the_intersection_line():
    # a box face (normal -x) and the table (normal +z): push diagonally into both
    ud = np.array([0.5, 1.0, -0.3])
    n = np.array([[-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    r = project_polyhedron(ud, n, np.zeros(2))
    assert r.feasible and sorted(r.active.tolist()) == [0, 1]
    assert np.allclose(r.u, [0.0, 1.0, 0.0])  # along the corner line (y)


def test_three_planes_cone_and_full_stop():
    ud = np.array([1.0, 1.0, 1.0])
    r = project_polyhedron(ud, -np.eye(3), np.zeros(3))
    assert r.feasible and len(r.active) == 3 and np.allclose(r.u, 0.0)
    # a cone: two walls at ±45° in x-y, push straight into the apex direction
    n = np.array([[-1.0, -1.0, 0.0], [-1.0, 1.0, 0.0]]) / np.sqrt(2)
    r = project_polyhedron(np.array([1.0, 0.0, 0.7]), n, np.zeros(2))
    assert np.allclose(r.u, [0.0, 0.0, 0.7])


def test_infeasible():
    n = np.array([[1.0, 0.0], [-1.0, 0.0]])
    r = project_polyhedron(np.zeros(2), n, np.array([1.0, 1.0]))  # x >= 1 and x <= -1
    assert r.status == "infeasible" and not r.feasible
    r = project_polyhedron(np.zeros(2), np.zeros((1, 2)), np.array([1.0]))  # 0 >= 1
    assert r.status == "infeasible"


def test_duplicate_and_dependent_constraints():
    n = np.array([[0.0, 1.0], [0.0, 1.0], [0.0, 2.0], [0.0, 1.0]])
    b = np.array([0.0, 0.0, 0.0, 0.5])  # duplicates, a scaled copy, a tighter copy
    r = project_polyhedron(np.array([1.0, -1.0]), n, b)
    assert r.feasible and np.allclose(r.u, [1.0, 0.5])
    assert len(r.active) == 1 and r.active[0] == 3
    # more constraints than variables, all through one point
    ang = np.linspace(0, np.pi, 7)
    n = -np.column_stack((np.cos(ang), np.sin(ang)))
    r = project_polyhedron(np.array([0.3, 2.0]), n, np.zeros(7))
    assert r.feasible and np.allclose(r.u, 0.0, atol=1e-12) and len(r.active) <= 2


def test_rhs_shape_checked():
    with pytest.raises(ValueError, match="rhs"):
        project_polyhedron(np.zeros(2), np.zeros((2, 2)), np.zeros(3))


def test_matches_scipy_on_random_cases():
    rng = np.random.default_rng(0)
    checked = 0
    for _ in range(150):
        k = int(rng.integers(1, 7))
        m = int(rng.integers(1, 12))
        n = rng.normal(size=(m, k))
        b = rng.normal(size=m)
        ud = rng.normal(size=k) * 2
        r = project_polyhedron(ud, n, b)
        s = minimize(
            lambda u, ud=ud: ((u - ud) ** 2).sum(),
            np.zeros(k),
            jac=lambda u, ud=ud: 2 * (u - ud),
            constraints=[
                {
                    "type": "ineq",
                    "fun": lambda u, n=n, b=b: n @ u - b,
                    "jac": lambda u, n=n: n,
                }
            ],  # fmt: skip
            method="SLSQP",
            options={"ftol": 1e-12, "maxiter": 500},
        )
        if not r.feasible:
            # scipy must not find a feasible point either
            assert not (s.success and (n @ s.x - b).min() > -1e-7)
            continue
        assert (n @ r.u - b).min() > -1e-9
        # KKT: u - ud = N_Aᵀ λ, λ >= 0 (rows normalised inside the solver)
        na = n[r.active] / np.linalg.norm(n[r.active], axis=1, keepdims=True)
        assert np.allclose(r.u - ud, na.T @ r.multipliers, atol=1e-8)
        assert np.all(r.multipliers >= -1e-12)
        if s.success:
            assert np.allclose(r.u, s.x, atol=1e-5)
            checked += 1
    assert checked > 60


def test_only_zero_rows():
    # zero rows that hold constrain nothing (was an argmin over an empty set)
    ud = np.array([0.3, -0.1])
    r = project_polyhedron(ud, np.zeros((2, 2)), np.array([0.0, -1.0]))
    assert r.feasible and np.array_equal(r.u, ud) and r.active.size == 0
    # mixed with real rows: indices still refer to the caller's rows
    n = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 0.0]])
    r = project_polyhedron(ud, n, np.array([0.0, 0.5, -0.2]))
    assert r.feasible and r.active.tolist() == [1] and np.allclose(r.u, [0.5, -0.1])
