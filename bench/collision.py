"""Benchmark: a JACO-like robot (7 capsules + 20 link points) against 32 hulls.

Measured side by side in one run, on one core, over seeded random robot poses around
the hulls:
  (a) ours: `kinect2hull.collision.query` (compiled GJK/EPA + broadphase), one call;
  (b) python-fcl pair by pair from Python (persistent objects, setTransform per pose);
  (c) python-fcl DynamicAABBTreeCollisionManager (hulls registered once, one
      manager.distance per robot primitive with a callback computing every pair).
Fair comparison: every method produces the same set of pair distances. "within
activation" (the controller's query, activation_m from QueryConfig): (b) is given the
same bounding-sphere/AABB prefilter as ours, (c) prunes its tree at the activation
distance through the callback's returned distance; "all_pairs": activation = inf for
all three. The primary figures (top-level keys) are the within-activation ones.
For context only, `fcl_manager_nearest_only_median_us` times FCL's manager with its
default callback (nearest hull per primitive only: less work than the query set).
Disagreement is max |d_ours - d_fcl| over the pairs reported. Every pair where the two
differ by more than 1e-6 m is arbitrated by an independent exact reference (NNLS
closest point of the Minkowski difference): FCL's GJK (libccd) sometimes stops early
and returns a distance up to ~1e-4..1e-2 m too large, mostly at long range, which
dominates the disagreement figures; the error of each engine on those pairs is printed.

    OMP_NUM_THREADS=1 .venv/bin/python bench/collision.py --json
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import fcl  # noqa: E402
import numpy as np  # noqa: E402
from scipy.optimize import nnls  # noqa: E402

from kinect2hull.collision import HullSet, QueryConfig, lower_bounds, query  # noqa: E402
from kinect2hull.collision.fcl_backend import _z_to, convex_geometry  # noqa: E402

# JACO-like link chain (m): base column, upper arm, forearm, wrist segments, hand
LINK_LENGTHS_M = np.array([0.16, 0.41, 0.21, 0.10, 0.10, 0.08, 0.12])
LINK_RADII_M = np.array([0.050, 0.045, 0.045, 0.040, 0.037, 0.037, 0.045])
N_POINTS = 20


def make_hulls(rng: np.random.Generator, n: int = 32) -> list[np.ndarray]:
    """n convex hulls of 20-64 vertices (points on ellipsoids: all are hull vertices)
    scattered in a 1.2 x 1.2 x 0.8 m workspace."""
    hulls = []
    for _ in range(n):
        k = int(rng.integers(20, 65))
        u = rng.normal(size=(k, 3))
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        v = (u * rng.uniform(0.03, 0.12, 3)) @ q.T
        hulls.append(v + rng.uniform([-0.6, -0.6, 0.0], [0.6, 0.6, 0.8]))
    return hulls


def make_pose(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Random JACO-like chain near the hulls: capsules (7, 2, 3), points (20, 3)."""
    p = rng.uniform([-0.5, -0.5, 0.0], [0.5, 0.5, 0.6])
    d = rng.normal(size=3)
    joints = [p]
    for length in LINK_LENGTHS_M:
        d = d / np.linalg.norm(d) + rng.normal(scale=0.8, size=3)  # bend at each joint
        d /= np.linalg.norm(d)
        p = p + length * d
        joints.append(p)
    joints = np.array(joints)
    caps = np.stack([joints[:-1], joints[1:]], axis=1)
    # link points evenly spread along the chain (the seed's collision points)
    s = np.linspace(0.0, LINK_LENGTHS_M.sum(), N_POINTS)
    cum = np.concatenate([[0.0], np.cumsum(LINK_LENGTHS_M)])
    seg = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(LINK_LENGTHS_M) - 1)
    t = (s - cum[seg]) / LINK_LENGTHS_M[seg]
    pts = joints[seg] + t[:, None] * (joints[seg + 1] - joints[seg])
    return caps, pts


class FclScene:
    """Persistent FCL objects: hulls (centred, translation = identity key) + robot."""

    def __init__(self, hulls: list[np.ndarray]):
        self.request = fcl.DistanceRequest(
            enable_nearest_points=True, enable_signed_distance=True
        )
        self.hulls = []
        self.key = {}
        for j, v in enumerate(hulls):
            c = v.mean(axis=0)
            obj = fcl.CollisionObject(convex_geometry(v - c), fcl.Transform(c))
            self.hulls.append(obj)
            self.key[tuple(np.round(c, 12))] = j
        # robot cores: zero-radius capsules (segments) and zero-radius spheres (points);
        # the radii are subtracted afterwards, as the fcl backend does (exact)
        self.caps = [fcl.CollisionObject(fcl.Capsule(0.0, L)) for L in LINK_LENGTHS_M]
        self.pts = [fcl.CollisionObject(fcl.Sphere(0.0)) for _ in range(N_POINTS)]
        self.manager = fcl.DynamicAABBTreeCollisionManager()
        self.manager.registerObjects(self.hulls)
        self.manager.setup()

    def place(self, caps: np.ndarray, pts: np.ndarray) -> None:
        for obj, (a, b) in zip(self.caps, caps, strict=True):
            axis = b - a
            obj.setTransform(
                fcl.Transform(_z_to(axis / np.linalg.norm(axis)), 0.5 * (a + b))
            )
        for obj, p in zip(self.pts, pts, strict=True):
            obj.setTranslation(p)

    def robot(self) -> list:
        return self.caps + self.pts

    def pairwise(self, radii: np.ndarray, todo: np.ndarray | None) -> np.ndarray:
        """(P, H) signed distances; pairs not in `todo` stay +inf."""
        robot = self.robot()
        out = np.full((len(robot), len(self.hulls)), np.inf)
        for p, obj in enumerate(robot):
            r = radii[p]
            for h, hull in enumerate(self.hulls):
                if todo is not None and not todo[p, h]:
                    continue
                res = fcl.DistanceResult()
                out[p, h] = fcl.distance(obj, hull, self.request, res) - r
        return out

    def managed(self, radii: np.ndarray, activation_m: float) -> np.ndarray:
        """(P, H) distances from the broadphase manager, tree pruned at activation."""
        robot = self.robot()
        out = np.full((len(robot), len(self.hulls)), np.inf)
        request, key = self.request, self.key
        for p, obj in enumerate(robot):
            r = radii[p]
            # the tree prunes nodes whose AABB distance >= the returned distance
            prune = activation_m + r

            def callback(o1, o2, _data, p=p, r=r, prune=prune):
                hull = o2 if o2.getNodeType() == fcl.NODE_TYPE.GEOM_CONVEX else o1
                res = fcl.DistanceResult()
                d = fcl.distance(o1, o2, request, res) - r
                out[p, key[tuple(np.round(hull.getTranslation(), 12))]] = d
                return False, prune

            self.manager.distance(obj, None, callback)
        return out


def exact_core_distance(core: np.ndarray, verts: np.ndarray, w: float = 1e5) -> float:
    """Independent reference for separated cores: the closest point of the Minkowski
    difference conv(core - verts) to the origin by non-negative least squares (the
    weighted last row asks sum(lambda) = 1; lambda is then renormalised, so the value
    is the distance of an actual point of the difference: an upper bound that NNLS
    makes tight)."""
    md = (core[:, None, :] - verts[None, :, :]).reshape(-1, 3)
    a = np.vstack([md.T, w * np.ones(len(md))])
    lam, _ = nnls(a, np.array([0.0, 0.0, 0.0, w]), maxiter=100_000)
    return float(np.linalg.norm(md.T @ (lam / lam.sum())))


def nearest_only(scene: FclScene) -> list[float]:
    """FCL's own manager query with its default callback: only the nearest hull per
    primitive (less than the full query set; reported for context, not compared)."""
    out = []
    for obj in scene.robot():
        data = fcl.DistanceData(request=scene.request)
        scene.manager.distance(obj, data, fcl.defaultDistanceCallback)
        out.append(data.result.min_distance)
    return out


def median_us(fn, reps: int) -> float:
    times = []
    for _ in range(reps):
        t0 = time.perf_counter_ns()
        fn()
        times.append(time.perf_counter_ns() - t0)
    return float(np.median(times) / 1e3)


def run(n_poses: int, seed: int) -> dict:
    rng = np.random.default_rng(seed)
    hulls = make_hulls(rng)
    hs = HullSet.from_vertices(hulls)
    scene = FclScene(hulls)
    poses = [make_pose(rng) for _ in range(n_poses)]
    radii = np.concatenate([LINK_RADII_M, np.zeros(N_POINTS)])
    prims_of = [np.concatenate([c, np.repeat(p[:, None], 2, axis=1)]) for c, p in poses]
    # warm-up: numba compile / cache load outside the timed region
    query(hs, poses[0][0], LINK_RADII_M, poses[0][1], None, 0.2)

    report = {}
    for label, act in (
        ("within_activation", QueryConfig.activation_m),
        ("all_pairs", np.inf),
    ):
        t_ours, t_pair, t_mgr, disagree, n_pairs = [], [], [], 0.0, []
        n_arbitrated, err_ours, err_fcl, t_near = 0, 0.0, 0.0, []
        for (caps, pts), prims in zip(poses, prims_of, strict=True):
            res = query(hs, caps, LINK_RADII_M, pts, None, act)

            def ours(caps=caps, pts=pts, act=act):
                return query(hs, caps, LINK_RADII_M, pts, None, act)

            t_ours.append(median_us(ours, 5))

            def pairwise(caps=caps, pts=pts, prims=prims, act=act):
                scene.place(caps, pts)
                todo = None
                if np.isfinite(act):  # same prefilter as ours
                    todo = lower_bounds(hs, prims, radii) <= act
                return scene.pairwise(radii, todo)

            def managed(caps=caps, pts=pts, act=act):
                scene.place(caps, pts)
                return scene.managed(radii, act)

            scene.place(caps, pts)
            t_near.append(median_us(lambda: nearest_only(scene), 3))
            d_pair = pairwise()
            d_mgr = managed()
            t_pair.append(median_us(pairwise, 3))
            t_mgr.append(median_us(managed, 3))
            within = res.distance <= act
            # every method must report the same pairs within activation, same values
            for other in (d_pair, d_mgr):
                assert np.array_equal(within, other <= act), "pair sets differ"
                if within.any():
                    gap = np.abs(res.distance[within] - other[within])
                    disagree = max(disagree, float(gap.max()))
            # arbitrate every disagreement > 1e-6 m with the exact reference
            diff = np.where(within, res.distance - np.where(within, d_pair, 0.0), 0.0)
            bad = np.abs(diff) > 1e-6
            for p, h in zip(*np.nonzero(bad), strict=True):
                n_arbitrated += 1
                core = prims[p] if p < len(LINK_LENGTHS_M) else prims[p][:1]
                if res.distance[p, h] + radii[p] <= 0:
                    continue  # cores overlap: no NNLS reference (never seen here)
                exact = exact_core_distance(core, hulls[h]) - radii[p]
                err_ours = max(err_ours, abs(res.distance[p, h] - exact))
                err_fcl = max(err_fcl, abs(d_pair[p, h] - exact))
            n_pairs.append(int(within.sum()))
        ours, pair, mgr = (float(np.median(t)) for t in (t_ours, t_pair, t_mgr))
        report[label] = {
            "activation_m": act if np.isfinite(act) else "inf",
            "ours_median_us": round(ours, 1),
            "fcl_pairwise_median_us": round(pair, 1),
            "fcl_manager_median_us": round(mgr, 1),
            "speedup_vs_best_fcl": round(min(pair, mgr) / ours, 2),
            "fcl_manager_nearest_only_median_us": round(float(np.median(t_near)), 1),
            "max_abs_disagreement_m": disagree,
            "pairs_disagreeing_over_1e-6": n_arbitrated,
            "on_those_max_abs_error_vs_exact_m": {"ours": err_ours, "fcl": err_fcl},
            "pairs_compared": int(np.sum(n_pairs)),
            "pairs_reported_median": float(np.median(n_pairs)),
            "pairs_total": int(len(radii) * len(hulls)),
        }
    out = dict(report["within_activation"])
    out.update(
        {
            "all_pairs": report["all_pairs"],
            "n_poses": n_poses,
            "seed": seed,
            "n_hulls": len(hulls),
            "hull_vertices_range": [int(min(map(len, hulls))), int(max(map(len, hulls)))],
            "primitives": {"capsules": len(LINK_LENGTHS_M), "points": N_POINTS},
            "python": sys.version.split()[0],
        }
    )
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print the JSON figures only")
    ap.add_argument("--poses", type=int, default=200, help="random robot poses")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    out = run(args.poses, args.seed)
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        for k, v in out.items():
            print(f"{k}: {v}")


if __name__ == "__main__":
    main()
