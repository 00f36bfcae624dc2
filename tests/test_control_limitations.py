"""gather (vectorised) against a straightforward per-pair reference loop.

The reference is the original formulation: one row per (primitive, hull) pair and per
capsule end on a plane, a = J_pᵀ n with the point Jacobian from the public
`points_jacobians_world`, joint limits per joint, singularities from
`singularity_states`. Random configurations, wide gathering ranges so that every kind
of row occurs.
"""

import numpy as np
import pytest

from kinect2hull.collision import HullSet, query
from kinect2hull.control import Environment, HalfSpace, table, upright_zone
from kinect2hull.control.limitations import (
    KIND_JOINT,
    KIND_OBSTACLE,
    KIND_PLANE,
    KIND_SINGULAR,
    LimitationConfig,
    gather,
    kinematics,
)
from kinect2hull.robots import get_robot
from kinect2hull.robots.dh import (
    _joint_axes,
    _linear_jacobians,
    _rows_along,
    forward_kinematics,
    jacobian,
    points_jacobians_world,
)
from kinect2hull.robots.singularities import singularity_gradients, singularity_states


def _box(lo, hi):
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    c = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float)
    return lo + c * (hi - lo)


def _reference(model, q, env, cfg, kin):
    """The per-pair loop gather replaced (same row order)."""
    n = model.n_joints
    frames = kin.frames
    labels, kinds, dists, dmins, rows, nrm3 = [], [], [], [], [], []
    min_d, near_n = np.inf, np.zeros(3)
    k = len(model.capsules)
    caps = np.array(
        [
            [
                frames[c.link, :3, :3] @ np.array(p) + frames[c.link, :3, 3]
                for p in (c.p0_m, c.p1_m)
            ]
            for c in model.capsules
        ]
    )
    radii = np.array([c.radius_m for c in model.capsules])

    def obstacle_row(link, p, nrm):
        jp = points_jacobians_world(model, q, np.array([link]), p[None], frames)[0]
        return nrm @ jp

    if env.hullset is not None and len(env.hullset):
        cp = model.collision_points if cfg.use_collision_points else ()
        cpts = (
            np.array(
                [
                    frames[c.link, :3, :3] @ np.array(c.p_m) + frames[c.link, :3, 3]
                    for c in cp
                ]
            )
            if cp
            else None
        )
        res = query(
            env.hullset, caps, radii, cpts, np.zeros(len(cp)) if cp else None,
            cfg.gather_m,
        )  # fmt: skip
        dist = res.distance
        if dist.size and np.isfinite(dist.min()):
            flat = int(np.argmin(dist))
            min_d = float(dist.flat[flat])
            near_n = res.normal.reshape(-1, 3)[flat]
        for p in range(dist.shape[0]):
            for h in range(dist.shape[1]):
                if not dist[p, h] < cfg.gather_m:
                    continue
                nrm = res.normal[p, h]
                if p < k:
                    c = model.capsules[p]
                    core, link, name, dm = (
                        res.point_robot[p, h] - c.radius_m * nrm, c.link, c.name,
                        cfg.clearance_m,
                    )  # fmt: skip
                else:
                    c = cp[p - k]
                    core, link, name, dm = (
                        res.point_robot[p, h],
                        c.link,
                        c.name,
                        c.min_distance_m,
                    )
                labels.append(f"{name}:{env.hullset.ids[h]}")
                kinds.append(KIND_OBSTACLE)
                dists.append(dist[p, h])
                dmins.append(dm)
                rows.append(obstacle_row(link, core, nrm))
                nrm3.append(nrm)
    for plane in env.planes:
        for c_i, c in enumerate(model.capsules):
            for e in range(2):
                if c.link in plane.exclude_links:
                    continue
                p = caps[c_i, e]
                d = float(p @ plane.normal + plane.offset_m - c.radius_m)
                if d < min_d:
                    min_d, near_n = d, plane.normal
                if d < cfg.gather_m:
                    labels.append(f"{c.name}.{'ab'[e]}:{plane.name}")
                    kinds.append(KIND_PLANE)
                    dists.append(d)
                    dmins.append(cfg.clearance_m)
                    rows.append(obstacle_row(c.link, p, plane.normal))
                    nrm3.append(plane.normal)
    for j in range(n):
        for d, sgn, side in (
            (q[j] - model.lower_rad[j], 1.0, "lower"),
            (model.upper_rad[j] - q[j], -1.0, "upper"),
        ):
            if d < cfg.joint_margin_rad + cfg.joint_gather_rad:
                labels.append(f"{model.joint_names[j]}:{side}")
                kinds.append(KIND_JOINT)
                dists.append(d)
                dmins.append(cfg.joint_margin_rad)
                rows.append(sgn * np.eye(n)[j])
                nrm3.append(np.full(3, np.nan))
    smin = dict(cfg.singularity_min)
    for s in singularity_states(model, q, frames, kin.jac):
        if s.name in smin and abs(s.measure) < smin[s.name] + cfg.singularity_gather:
            labels.append(f"singularity:{s.name}")
            kinds.append(KIND_SINGULAR)
            dists.append(abs(s.measure))
            dmins.append(smin[s.name])
            rows.append((1.0 if s.measure >= 0 else -1.0) * s.gradient)
            nrm3.append(np.full(3, np.nan))
    return dict(
        labels=tuple(labels),
        kind=np.array(kinds, dtype=np.int8),
        dist=np.array(dists),
        dmin=np.array(dmins),
        rows_q=np.array(rows).reshape(-1, n),
        normal3=np.array(nrm3).reshape(-1, 3),
        min_distance_m=min_d,
        nearest_normal=near_n,
    )


def _scene():
    hulls = HullSet.from_vertices(
        [
            _box([0.35, -0.25, 0.0], [0.55, -0.05, 0.25]),
            _box([0.30, 0.10, 0.0], [0.40, 0.20, 0.35]),
            _box([-0.1, 0.45, 0.2], [0.1, 0.6, 0.5]),
        ],
        ["box", "bottle", "shelf"],
    )
    wall = HalfSpace(np.array([-1.0, 0.0, 0.0]), 0.7, (0,), "wall")
    zone = upright_zone(np.array([-1.0, -1.0, -0.5]), np.array([1.0, 1.0, 1.5]))
    return Environment(hulls, (table(), wall), (zone,))


@pytest.mark.parametrize("robot", ["jaco", "ur5"])
@pytest.mark.parametrize("points", [False, True])
def test_gather_matches_reference_loop(robot, points):
    model = get_robot(robot)
    env = _scene()
    cfg = LimitationConfig(
        gather_m=0.4, use_collision_points=points, joint_gather_rad=1.5,
        singularity_gather=0.6,
    )  # fmt: skip
    rng = np.random.default_rng(7)
    lo = np.maximum(model.lower_rad, -2 * np.pi)
    hi = np.minimum(model.upper_rad, 2 * np.pi)
    seen = set()
    for _ in range(60):
        q = rng.uniform(lo, hi)
        kin = kinematics(model, q, cfg)
        got = gather(model, q, env, cfg, kin)
        ref = _reference(model, q, env, cfg, kin)
        assert got.labels == ref["labels"]
        assert got.kind.dtype == np.int8 and np.array_equal(got.kind, ref["kind"])
        for f in ("dist", "dmin", "rows_q", "normal3"):
            a, b = getattr(got, f), ref[f]
            assert a.shape == b.shape, f
            assert np.allclose(a, b, rtol=0, atol=1e-13, equal_nan=True), f
        assert got.min_distance_m == pytest.approx(ref["min_distance_m"], abs=1e-15)
        assert np.array_equal(got.nearest_normal, ref["nearest_normal"])
        assert got.zone_rows.shape[1] == 6
        seen.update(got.kind.tolist())
    assert seen == {KIND_OBSTACLE, KIND_PLANE, KIND_JOINT, KIND_SINGULAR}


def test_gather_without_hulls_or_limits():
    model = get_robot("jaco")
    cfg = LimitationConfig()
    q = model.configuration("home")
    kin = kinematics(model, q, cfg)
    lim = gather(model, q, Environment(None, ()), cfg, kin, with_limits=False)
    assert len(lim) == 0 and lim.rows_q.shape == (0, 6) and lim.normal3.shape == (0, 3)
    assert lim.dist.dtype == np.float64 and lim.kind.dtype == np.int8
    assert lim.min_distance_m == np.inf


@pytest.mark.parametrize("robot", ["jaco", "ur5"])
def test_point_jacobians_rows_and_singularity_gradients(robot):
    model = get_robot(robot)
    rng = np.random.default_rng(3)
    n = model.n_joints
    for _ in range(30):
        q = rng.uniform(-np.pi, np.pi, n)
        frames = forward_kinematics(model, q)
        li = rng.integers(0, n + 1, 5)
        pts = rng.normal(size=(5, 3))
        dirs = rng.normal(size=(5, 3))
        jp = _linear_jacobians(model, frames, li, pts)
        # column j: sign_j z_j × (p - o_j) for the joints that move the link
        z, o = frames[:-1, :3, 2], frames[:-1, :3, 3]
        for m in range(5):
            for j in range(n):
                ref = model.sign[j] * np.cross(z[j], pts[m] - o[j]) if j < li[m] else 0
                assert np.allclose(jp[m, :, j], ref, atol=1e-14)
        axes = _joint_axes(frames)
        assert np.allclose(
            _rows_along(model, frames, li, pts, dirs, axes),
            np.einsum("kj,kjn->kn", dirs, jp), atol=1e-14,
        )  # fmt: skip
        states = singularity_states(model, q, frames, jacobian(model, q, frames))
        fam = singularity_gradients(model, frames, {s.name: 10.0 for s in states})
        assert [f[0] for f in fam] == [s.name for s in states]
        for (_, m, g), s in zip(fam, states, strict=True):
            assert m == s.measure and np.array_equal(g, s.gradient)
        # shoulder gradient = n · J_w with J_w from the public point Jacobian
        spec = [s for s in model.singularities if s.kind == "shoulder"][0]
        (link, p_local), j1 = spec.points[0], spec.joints[0] - 1
        w = frames[link, :3, :3] @ np.array(p_local) + frames[link, :3, 3]
        z1, z2 = z[spec.joints[0] - 1], z[spec.joints[1] - 1]
        nrm = np.cross(z1, z2) / np.linalg.norm(np.cross(z1, z2))
        ref = nrm @ points_jacobians_world(model, q, np.array([link]), w[None], frames)[0]
        ref[: j1 + 1] = 0.0
        got = [s for s in states if s.kind == "shoulder"][0].gradient
        assert np.allclose(got, ref, atol=1e-14)
        # a family outside its range is left out
        far = singularity_gradients(
            model, frames, {s.name: abs(s.measure) for s in states}
        )
        assert far == ()
