"""`kinect2hull check HULLS`: signed distances of points, spheres, capsules or a robot
to every hull; exit code 4 when something collides."""

from __future__ import annotations

from pathlib import Path

import click
import numpy as np

from ..collision import BACKENDS, HullSet, QueryConfig, query
from ..errors import CollisionFound, ConfigError
from ..exchange.hulls_json import read_hulls
from ..exchange.points_file import read_points
from ..validate import check_nonnegative, parse_floats
from . import emit, main


def _spheres(texts: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
    vals = [parse_floats(t, 4, "--sphere") for t in texts]
    arr = np.array(vals, dtype=np.float64).reshape(-1, 4)
    if np.any(arr[:, 3] < 0):
        raise ConfigError("--sphere: radius must be >= 0")
    return arr[:, :3], arr[:, 3]


def _capsules(texts: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
    vals = [parse_floats(t, 7, "--capsule") for t in texts]
    arr = np.array(vals, dtype=np.float64).reshape(-1, 7)
    if np.any(arr[:, 6] < 0):
        raise ConfigError("--capsule: radius must be >= 0")
    return arr[:, :6].reshape(-1, 2, 3), arr[:, 6]


def _robot(name: str, q_text: str | None, base_text: str | None):
    """(capsules, radii, points, capsule labels, point labels) of a robot model."""
    from ..robots import collision_geometry, get_robot, with_base

    model = get_robot(name)
    if q_text is None:
        raise ConfigError(f"--q: joint values are required with --robot {name}")
    q = parse_floats(q_text, model.n_joints, "--q")
    if base_text is not None:
        b2w = np.eye(4)
        b2w[:3, 3] = parse_floats(base_text, 3, "--robot-base")
        model = with_base(model, b2w)
    geo = collision_geometry(model, np.array(q))
    links = model.link_names
    cap_labels = [
        f"{name}.capsule[{i}]({links[k]})" for i, k in enumerate(geo.capsule_link)
    ]
    pt_labels = [f"{name}.point[{i}]({links[k]})" for i, k in enumerate(geo.point_link)]
    return geo.capsules, geo.radii, geo.points, cap_labels, pt_labels


def _mounted(name: str, q_text: str | None) -> np.ndarray:
    """(capsules,), (points,) bool: robot primitives on its base and shoulder links."""
    from ..robots import collision_geometry, get_robot

    model = get_robot(name)
    q = parse_floats(q_text, model.n_joints, "--q")
    geo = collision_geometry(model, np.array(q))
    return np.isin(geo.capsule_link, (0, 1)), np.isin(geo.point_link, (0, 1))


def _fmt(v: np.ndarray) -> str:
    return "(" + ", ".join(f"{x:+.6f}" for x in v) + ")"


@main.command("check")
@click.argument("hulls", type=click.Path(dir_okay=False, path_type=Path))
@click.option(
    "--points",
    "points_file",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="Query points: .npy (n, 3), .csv/.txt 'x,y,z' per line, or .ply (metres).",
)
@click.option(
    "--sphere", "spheres", multiple=True, metavar="X,Y,Z,R", help="A sphere (repeatable)."
)
@click.option(
    "--capsule",
    "capsules",
    multiple=True,
    metavar="X0,Y0,Z0,X1,Y1,Z1,R",
    help="A capsule: segment end points and radius (repeatable).",
)
@click.option(
    "--robot",
    type=click.Choice(["jaco", "ur5"]),
    default=None,
    help="Check a robot model's link capsules and collision points (needs --q).",
)
@click.option(
    "--q", "q_text", default=None, metavar="Q1,...,Q6", help="Joint values, rad."
)
@click.option(
    "--robot-base",
    "base_text",
    default=None,
    metavar="X,Y,Z",
    help="Robot base position in the hulls' frame, metres (default: origin).",
)
@click.option(
    "--backend",
    type=click.Choice(BACKENDS),
    default=QueryConfig.backend,
    show_default=True,
    help="gjk: own compiled GJK/EPA; fcl: python-fcl.",
)
@click.option(
    "--activation-m",
    type=float,
    default=QueryConfig.activation_m,
    show_default=True,
    help="Report pairs closer than this (metres); farther pairs are skipped.",
)
@click.pass_context
def check_cmd(
    ctx: click.Context,
    hulls: Path,
    points_file: Path | None,
    spheres: tuple[str, ...],
    capsules: tuple[str, ...],
    robot: str | None,
    q_text: str | None,
    base_text: str | None,
    backend: str,
    activation_m: float,
) -> None:
    """Signed distances from points, spheres, capsules or a robot to the hulls HULLS
    (hulls.json): per pair within --activation-m, the distance (negative: overlap by
    that depth), the witness points on both and whether they collide (distance <= 0).

    Exit codes: 0 nothing collides, 4 something collides, 1 unreadable input,
    2 bad option.
    """
    activation_m = check_nonnegative(activation_m, "--activation-m")
    hull_list, doc = read_hulls(hulls)
    from ..exchange.hulls_json import planes_from_doc

    plane_list = planes_from_doc(doc, str(hulls))
    caps_list, cap_r_list, cap_labels = [], [], []
    pts_list, pt_r_list, pt_labels = [], [], []
    if points_file is not None:
        pts = read_points(points_file)
        pts_list.append(pts)
        pt_r_list.append(np.zeros(len(pts)))
        pt_labels += [f"point[{i}]" for i in range(len(pts))]
    if spheres:
        c, r = _spheres(spheres)
        pts_list.append(c)
        pt_r_list.append(r)
        pt_labels += [f"sphere[{i}]" for i in range(len(c))]
    if capsules:
        c, r = _capsules(capsules)
        caps_list.append(c)
        cap_r_list.append(r)
        cap_labels += [f"capsule[{i}]" for i in range(len(c))]
    if robot is not None:
        rc, rr, rp, rcl, rpl = _robot(robot, q_text, base_text)
        caps_list.append(rc)
        cap_r_list.append(rr)
        cap_labels += rcl
        pts_list.append(rp)
        pt_r_list.append(np.zeros(len(rp)))
        pt_labels += rpl
    elif q_text is not None or base_text is not None:
        raise ConfigError("--q/--robot-base: only meaningful with --robot")
    labels = cap_labels + pt_labels
    if not labels:
        raise ConfigError("check: give --points, --sphere, --capsule or --robot")

    hs = HullSet.from_hulls(hull_list)
    res = query(
        hs,
        np.concatenate(caps_list) if caps_list else None,
        np.concatenate(cap_r_list) if cap_r_list else None,
        np.concatenate(pts_list) if pts_list else None,
        np.concatenate(pt_r_list) if pt_r_list else None,
        activation_m=activation_m,
        backend=backend,
    )
    pairs = []
    for i, j in zip(*np.nonzero(res.evaluated), strict=True):
        pairs.append(
            {
                "primitive": labels[i],
                "hull": hs.ids[j],
                "distance_m": float(res.distance[i, j]),
                "point_robot": res.point_robot[i, j].tolist(),
                "point_hull": res.point_hull[i, j].tolist(),
                "normal": res.normal[i, j].tolist(),
                "collides": bool(res.colliding[i, j]),
            }
        )
    if plane_list:
        from ..collision.plane_pairs import plane_pairs

        # a robot's base and shoulder sit on the support: not checked against planes
        exclude = np.zeros(len(labels), dtype=bool)
        if robot is not None:
            on_caps, on_pts = _mounted(robot, q_text)
            exclude[len(cap_labels) - len(rcl) : len(cap_labels)] = on_caps
            exclude[len(labels) - len(rpl) :] = on_pts
        for pp in plane_pairs(
            plane_list,
            np.concatenate(caps_list) if caps_list else None,
            np.concatenate(cap_r_list) if cap_r_list else None,
            np.concatenate(pts_list) if pts_list else None,
            np.concatenate(pt_r_list) if pt_r_list else None,
            activation_m,
            exclude,
        ):
            pairs.append(
                {
                    "primitive": labels[pp.primitive],
                    "hull": plane_list[pp.plane].id,
                    "plane_kind": plane_list[pp.plane].kind,
                    "distance_m": pp.distance_m,
                    "point_robot": pp.point_robot.tolist(),
                    "point_hull": pp.point_plane.tolist(),
                    "normal": pp.normal.tolist(),
                    "collides": pp.distance_m <= 0.0,
                }
            )
    pairs.sort(key=lambda p: (p["distance_m"], p["primitive"], p["hull"]))
    colliding = [p for p in pairs if p["collides"]]
    summary = {
        "hulls": str(hulls),
        "backend": backend,
        "activation_m": activation_m,
        "n_primitives": len(labels),
        "n_hulls": len(hs),
        "n_planes": len(plane_list),
        "n_pairs_reported": len(pairs),
        "n_colliding": len(colliding),
        "clear": not colliding,
        "pairs": pairs,
    }
    lines = [
        f"{p['primitive']:<28} {p['hull']:<14} d={p['distance_m']:+.6f} m  "
        f"robot={_fmt(p['point_robot'])} hull={_fmt(p['point_hull'])}  "
        + ("COLLIDES" if p["collides"] else "clear")
        for p in pairs
    ]
    lines.append(
        f"{len(labels)} primitive(s) x {len(hs)} hull(s)"
        + (f" + {len(plane_list)} plane(s)" if plane_list else "")
        + f": {len(pairs)} pair(s) within "
        f"{activation_m:g} m, {len(colliding)} colliding"
    )
    emit(ctx, summary, "\n".join(lines))
    if colliding:
        worst = colliding[0]
        raise CollisionFound(
            f"{len(colliding)} pair(s) collide; deepest: {worst['primitive']} vs hull "
            f"{worst['hull']} at {worst['distance_m']:+.6f} m"
        )
