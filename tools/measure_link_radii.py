"""Measure enclosing link capsules of the JACO j2n6s300 and the UR5 from their meshes.

Reads the URDFs and STL meshes in ../shared/robots (or --robots DIR), places every
collision mesh of a link in that link's DH frame (URDF link frame → DH frame i is a
constant transform, found from the model's FK and the URDF chain at one
configuration and checked at a second), fits one enclosing capsule per piece
(`kinect2hull.robots.capsules.fit_capsule`: smallest volume over the principal and
frame axes, radius = largest vertex distance from the axis), and prints the capsules
as Python data to paste into kinect2hull/robots/{jaco,ur5}.py. With --samples DIR it
also writes, per robot, <robot>_link_vertices.npz: up to 200 vertices per piece
(convex-hull vertices, seeded choice) in the *URDF link frame*, for the enclosure
test.

    .venv/bin/python tools/measure_link_radii.py [--robots ../shared/robots]
        [--samples tests/data/robots]
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import numpy as np
import trimesh
from scipy.spatial import ConvexHull

from kinect2hull.exchange.urdf_chain import chain_joints, link_transform, read_urdf
from kinect2hull.robots import jaco, ur5
from kinect2hull.robots.capsules import fit_capsule
from kinect2hull.robots.dh import forward_kinematics


def _say(text: str) -> None:
    sys.stdout.write(text + "\n")


# finger joint values the hand envelope must hold: open, half, closed (URDF limits)
FINGER_STATES = [(0.0, 0.0), (0.75, 1.0), (1.51, 2.0)]

ROBOTS = {
    "jaco": dict(
        model=jaco.JACO,
        urdf="kinova_j2n6s300/j2n6s300_flattened.urdf",
        meshes="kinova_j2n6s300/meshes",
        root=jaco.URDF_ROOT,
        arm_joints=jaco.URDF_JOINTS,
        # capsule name, DH link, URDF links whose collision meshes it holds
        pieces=[
            ("base", 0, ["j2n6s300_link_base"]),
            ("shoulder", 1, ["j2n6s300_link_1"]),
            ("arm", 2, ["j2n6s300_link_2"]),
            ("forearm", 3, ["j2n6s300_link_3"]),
            ("wrist1", 4, ["j2n6s300_link_4"]),
            ("wrist2", 5, ["j2n6s300_link_5"]),
            ("hand", 6, ["j2n6s300_link_6"]),
            ("finger1", 6, ["j2n6s300_link_finger_1", "j2n6s300_link_finger_tip_1"]),
            ("finger2", 6, ["j2n6s300_link_finger_2", "j2n6s300_link_finger_tip_2"]),
            ("finger3", 6, ["j2n6s300_link_finger_3", "j2n6s300_link_finger_tip_3"]),
        ],
    ),
    "ur5": dict(
        model=ur5.UR5,
        urdf="ur5/ur5_flattened.urdf",
        meshes="ur5/meshes",
        root=ur5.URDF_ROOT,
        arm_joints=ur5.URDF_JOINTS,
        pieces=[
            ("base", 0, ["base_link_inertia"]),
            ("shoulder", 1, ["shoulder_link"]),
            # the upper arm and forearm carry wide joint housings at their ends: one
            # capsule per housing (cut by distance along the link) and one for the tube
            ("upper_arm_shoulder", 2, ["upper_arm_link"], lambda v: v[:, 0] > 0.365),
            (
                "upper_arm",
                2,
                ["upper_arm_link"],
                lambda v: (v[:, 0] >= 0.06) & (v[:, 0] <= 0.365),
            ),
            ("upper_arm_elbow", 2, ["upper_arm_link"], lambda v: v[:, 0] < 0.06),
            ("forearm_elbow", 3, ["forearm_link"], lambda v: v[:, 0] > 0.34),
            ("forearm", 3, ["forearm_link"], lambda v: v[:, 0] <= 0.34),
            ("wrist1", 4, ["wrist_1_link"]),
            ("wrist2", 5, ["wrist_2_link"]),
            ("wrist3", 6, ["wrist_3_link"]),
        ],
    ),
}


def _mesh_file(mesh_dir: Path, uri: str) -> Path:
    stem = os.path.splitext(os.path.basename(uri))[0]
    for name in sorted(os.listdir(mesh_dir)):
        if os.path.splitext(name)[0] == stem:
            return mesh_dir / name
    raise FileNotFoundError(f"{mesh_dir}: no mesh for {uri}")


def link_vertices(cfg: dict, robots_dir: Path, urdf_link: str) -> list[np.ndarray]:
    """Vertex sets (URDF `urdf_link` frame of its arm link) for each finger state."""
    chain = read_urdf(robots_dir / cfg["urdf"])
    joints = chain_joints(chain, cfg["root"], urdf_link)
    arm_links = [j.child for j in joints if j.name in cfg["arm_joints"]]
    parent = arm_links[-1] if arm_links else cfg["root"]
    extra = [j for j in joints if j.type != "fixed" and j.name not in cfg["arm_joints"]]
    states = FINGER_STATES if extra else [()]
    out = []
    for state in states:
        values = {j.name: v for j, v in zip(extra, state[: len(extra)], strict=True)}
        link2parent = link_transform(chain, parent, urdf_link, values)
        for mesh in chain.collision_meshes:
            if mesh.link != urdf_link:
                continue
            tm = trimesh.load(_mesh_file(robots_dir / cfg["meshes"], mesh.filename))
            v = np.asarray(tm.vertices, dtype=np.float64) * mesh.scale
            t = link2parent @ mesh.origin
            out.append(v @ t[:3, :3].T + t[:3, 3])
    return out, parent


def urdf_link_to_dh(
    cfg: dict, robots_dir: Path, urdf_link: str, dh_link: int
) -> np.ndarray:
    """Constant (4, 4) URDF link frame → DH frame `dh_link`, checked at two configs."""
    chain = read_urdf(robots_dir / cfg["urdf"])
    model = cfg["model"]
    found = []
    for q in (np.full(model.n_joints, 0.3), np.linspace(-1.0, 1.2, model.n_joints) + 2.0):
        frames = forward_kinematics(model, q)
        values = dict(zip(cfg["arm_joints"], q, strict=True))
        link2root = link_transform(chain, cfg["root"], urdf_link, values)
        found.append(np.linalg.inv(frames[dh_link]) @ link2root)
    if not np.allclose(found[0], found[1], atol=2e-4):
        raise RuntimeError(f"{urdf_link}: URDF→DH link transform is not constant")
    return found[0]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--robots", default=str(Path(__file__).resolve().parents[2] / "shared/robots")
    )
    ap.add_argument(
        "--samples", default=None, help="write <robot>_link_vertices.npz here"
    )
    args = ap.parse_args()
    robots_dir = Path(args.robots)
    if not robots_dir.is_dir():
        sys.stderr.write(f"{robots_dir}: not found (pass --robots)\n")
        return 1
    rng = np.random.default_rng(0)
    for name, cfg in ROBOTS.items():
        _say(
            f"# {name}: capsules in DH link frames (metres), fit_capsule on all vertices"
        )
        _say("CAPSULES = (")
        samples = {}
        for piece in cfg["pieces"]:
            cap_name, dh_link, urdf_links = piece[:3]
            select = piece[3] if len(piece) > 3 else None
            verts_dh = []
            for ul in urdf_links:
                sets, parent = link_vertices(cfg, robots_dir, ul)
                x = urdf_link_to_dh(cfg, robots_dir, parent, dh_link)
                for v in sets:
                    verts_dh.append(v @ x[:3, :3].T + x[:3, 3])
                    # samples in the URDF frame of the arm link, hull vertices first
                    hull = v[ConvexHull(v).vertices]
                    pick = hull[rng.choice(len(hull), min(200, len(hull)), replace=False)]
                    samples.setdefault(f"{cap_name}|{parent}", []).append(pick)
            verts = np.vstack(verts_dh)
            if select is not None:
                verts = verts[select(verts)]
            p0, p1, r = fit_capsule(verts)
            n_v = len(verts)
            _say(
                f"    ({cap_name!r}, {dh_link}, ({p0[0]:.4f}, {p0[1]:.4f}, {p0[2]:.4f}), "
                f"({p1[0]:.4f}, {p1[1]:.4f}, {p1[2]:.4f}), {r + 0.0005:.4f}),"
                f"  # r_fit {r * 1e3:.1f} mm, {n_v} vertices"
            )
        _say(")")
        if args.samples:
            out = Path(args.samples)
            out.mkdir(parents=True, exist_ok=True)
            arrays = {}
            for key, parts in samples.items():
                allp = np.vstack(parts)
                idx = rng.choice(len(allp), min(200, len(allp)), replace=False)
                arrays[key] = allp[np.sort(idx)].astype(np.float32)
            np.savez_compressed(out / f"{name}_link_vertices.npz", **arrays)
            _say(f"# wrote {out / f'{name}_link_vertices.npz'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
