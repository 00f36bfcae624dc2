"""Hull sets as files for physics engines, planners and viewers.

- OBJ: one `o <hull id>` object per hull, global 1-based indices (PyBullet's compound
  convention: `createCollisionShape(GEOM_MESH, fileName=...)` makes one convex part per
  object), and one material per hull (`usemtl <hull id>`, colour of its object, in
  `<stem>.mtl` beside it) so that trimesh's *default* `trimesh.load` keeps one geometry
  per hull, keyed by hull id, instead of merging them.
- MJCF: MuJoCo convexifies every mesh geom and ignores OBJ groups, so each hull is its
  own `<mesh>` asset with inline `vertex="..."` data (no side files) and one `<geom>`
  in a static body. Vertices are exact; MuJoCo recomputes the hull (the same one).
- URDF: a root link fixed in the world and one link per hull (or per object with
  `group="object"`), each joined to the root by a fixed joint and carrying a zero-mass
  inertial, so loaders neither warn about missing inertia nor let obstacles fall
  (PyBullet treats mass 0 as static). Each hull is a binary STL in `<stem>_meshes/`.
- MoveIt scene (`moveit-scene`): MoveIt's planning-scene text format (`.scene`, as
  `PlanningScene::saveGeometryToStream` writes it, with object poses), one collision
  object per hull (or per object) holding mesh shapes, identity poses.
- GLB: a trimesh scene with one node per hull (viewers).
- JSON: `hulls_json.write_hulls` (the native format).

Planar obstacles (walls, floors, table tops of hulls.json's "planes") become thin boxes
in MJCF (one box geom each) and URDF (one link with a box each): the rectangle around
the plane's polygon, `PLANE_BOX_THICKNESS_M` thick, behind the surface (on the inside
side, `normal . x + offset <= 0`), so its front face is the measured surface.

File and element names are the hull ids made safe (`[A-Za-z0-9_.-]`) and unique
(case-insensitively, so no two STL files collide on any file system). All coordinates
are world frame, metres. Every file is written atomically.
"""

from __future__ import annotations

from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from ..errors import ConfigError, DataError
from ..hulls import Hull, PlanarObstacle
from ..validate import check_choice
from .atomic import write_atomic, write_bytes_atomic, write_text_atomic
from .hulls_json import write_hulls

FORMATS = ("json", "obj", "mjcf", "urdf", "glb", "moveit-scene")
#: how URDF links and MoveIt collision objects group the hulls
GROUPS = ("hull", "object")

#: Thickness of the box a planar obstacle is exported as: thin against a room, thick
#: enough for physics engines' contact margins (MuJoCo's default 1 mm, Bullet's 4 cm is
#: for dynamic bodies; these are static).
PLANE_BOX_THICKNESS_M = 0.02


def plane_box(p: PlanarObstacle, thickness_m: float = PLANE_BOX_THICKNESS_M):
    """(centre (3,), rotation (3, 3) box axes as columns, half extents (3,)) of the thin
    box of a planar obstacle: the rectangle around its polygon along the polygon's
    principal axes, with the box's z axis the plane normal, lying behind the surface."""
    n = np.asarray(p.normal, dtype=np.float64)
    poly = np.asarray(p.polygon, dtype=np.float64).reshape(-1, 3)
    a = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
    a /= np.linalg.norm(a)
    b = np.cross(n, a)
    uv = np.stack([poly @ a, poly @ b], axis=1)
    c = uv.mean(axis=0)
    w, v = np.linalg.eigh(np.cov((uv - c).T) if len(uv) > 2 else np.eye(2))
    e1 = v[:, 1] if v[0, 1] >= 0 or abs(v[0, 1]) < 1e-12 else -v[:, 1]
    e2 = np.array([-e1[1], e1[0]])
    r = (uv - c) @ np.stack([e1, e2], axis=1)
    lo, hi = r.min(axis=0), r.max(axis=0)
    mid = c + ((lo + hi) / 2) @ np.stack([e1, e2])
    x = e1[0] * a + e1[1] * b
    y = e2[0] * a + e2[1] * b
    on_plane = mid[0] * a + mid[1] * b - float(p.offset) * n
    centre = on_plane - n * (thickness_m / 2)
    rot = np.stack([x, y, n], axis=1)
    half = np.array([(hi - lo)[0] / 2, (hi - lo)[1] / 2, thickness_m / 2])
    return centre, rot, np.maximum(half, 1e-4)


def _quat_wxyz(rot: np.ndarray) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    x, y, z, w = Rotation.from_matrix(rot).as_quat()
    return np.array([w, x, y, z])


def _rpy(rot: np.ndarray) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return Rotation.from_matrix(rot).as_euler("xyz")  # URDF: fixed-axis roll, pitch, yaw


def _plane_geoms_mjcf(planes, rgba: str = "0.6 0.6 0.6 0.3") -> list[str]:
    out = []
    names = safe_names([p.id for p in planes])
    for p, name in zip(planes, names, strict=True):
        c, rot, half = plane_box(p)
        out.append(
            f'      <geom name={quoteattr(name)} type="box" '
            f'size="{" ".join(_num(v) for v in half)}" '
            f'pos="{" ".join(_num(v) for v in c)}" '
            f'quat="{" ".join(_num(v) for v in _quat_wxyz(rot))}" '
            f'rgba="{rgba}" contype="1" conaffinity="1"/>'
        )
    return out


# 1e-9 m, as hulls.json: far below sensor precision, byte-stable across platforms
_FMT = "{:.9f}"


def _num(x: float) -> str:
    s = _FMT.format(float(x)).rstrip("0").rstrip(".")
    return "0" if s in ("-0", "") else s


def object_rgb(objects: np.ndarray) -> np.ndarray:
    """(n, 3) float colours in [0, 1], one per object index: distinct, deterministic
    (golden-ratio hues), the same in every export and the viewer."""
    import colorsys

    hues = (np.asarray(objects, dtype=np.float64).reshape(-1) * 0.618033988749895) % 1.0
    return np.array(
        [colorsys.hsv_to_rgb(h, 0.75, 0.9) for h in hues], dtype=np.float64
    ).reshape(-1, 3)


def safe_names(ids: list[str]) -> list[str]:
    """Hull ids as unique file/element names: characters outside `[A-Za-z0-9_.-]`
    become `_`, and a name equal (ignoring case) to an earlier one gets `_2`, `_3`..."""
    out: list[str] = []
    seen: set[str] = set()
    for hid in ids:
        base = "".join(c if c.isalnum() or c in "-_." else "_" for c in str(hid)) or "_"
        base = base.lstrip(".") or "_"  # no hidden files or '..'
        name, k = base, 1
        while name.lower() in seen:
            k += 1
            name = f"{base}_{k}"
        seen.add(name.lower())
        out.append(name)
    return out


def obj_text(hulls: list[Hull], mtllib: str | None = None) -> str:
    """OBJ text: one object per hull, outward CCW triangles, 1-based global indices;
    with `mtllib`, one `usemtl <name>` per hull (see `mtl_text`)."""
    names = safe_names([h.id for h in hulls])
    lines = ["# kinect2hull convex hulls (world frame, metres); one object per hull"]
    if mtllib:
        lines.append(f"mtllib {mtllib}")
    base = 1
    for h, name in zip(hulls, names, strict=True):
        lines.append(f"o {name}")
        if mtllib:
            lines.append(f"usemtl {name}")
        lines += ["v " + " ".join(_num(c) for c in v) for v in h.vertices]
        lines += ["f " + " ".join(str(int(i) + base) for i in f) for f in h.faces]
        base += len(h.vertices)
    return "\n".join(lines) + "\n"


def mtl_text(hulls: list[Hull]) -> str:
    """MTL text: one material per hull (named as in `obj_text`), its object's colour."""
    names = safe_names([h.id for h in hulls])
    rgb = object_rgb(np.array([h.object for h in hulls]))
    lines = ["# kinect2hull: one material per hull, coloured by object"]
    for name, c in zip(names, rgb, strict=True):
        lines += [f"newmtl {name}", "Kd " + " ".join(_num(x) for x in c), "d 1", ""]
    return "\n".join(lines)


def mjcf_text(
    hulls: list[Hull],
    model: str = "kinect2hull_obstacles",
    rgba: str = "0.8 0.3 0.2 0.5",
    planes: tuple | list = (),
) -> str:
    """MJCF text: one mesh asset (inline vertices) and one geom per hull, one box geom
    per planar obstacle."""
    assets, geoms = [], []
    for h, name in zip(hulls, safe_names([h.id for h in hulls]), strict=True):
        vert = " ".join(_num(c) for c in h.vertices.reshape(-1))
        face = " ".join(str(int(i)) for i in h.faces.reshape(-1))
        assets.append(f'    <mesh name={quoteattr(name)} vertex="{vert}" face="{face}"/>')
        geoms.append(
            f'      <geom name={quoteattr(name)} type="mesh" mesh={quoteattr(name)} '
            f'rgba="{rgba}" contype="1" conaffinity="1"/>'
        )
    return (
        "\n".join(
            [
                f"<mujoco model={quoteattr(model)}>",
                "  <!-- hulls, world, metres: one mesh + geom per hull -->",
                "  <asset>",
                *assets,
                "  </asset>",
                "  <worldbody>",
                '    <body name="obstacles">',
                *geoms,
                *_plane_geoms_mjcf(planes),
                "    </body>",
                "  </worldbody>",
                "</mujoco>",
            ]
        )
        + "\n"
    )


def _stl_bytes(h: Hull) -> bytes:
    import trimesh

    tm = trimesh.Trimesh(h.vertices, h.faces, process=False)
    return tm.export(file_type="stl")


#: zero-mass inertial: loaders stop warning about a missing one (PyBullet otherwise
#: assumes 1 kg and lets the obstacle fall) and mass 0 marks the link static.
_STATIC_INERTIAL = (
    '    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0"/>'
    '<inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>'
)


def _link_groups(hulls: list[Hull], group: str) -> list[tuple[str, list[int]]]:
    """(link name, hull indices) per URDF link / MoveIt object, in first-seen order."""
    check_choice(group, GROUPS, "--group")
    if group == "hull":
        return [(n, [i]) for i, n in enumerate(safe_names([h.id for h in hulls]))]
    order: dict[int, list[int]] = {}
    for i, h in enumerate(hulls):
        order.setdefault(int(h.object), []).append(i)
    names = safe_names([f"object{k}" for k in order])
    return list(zip(names, order.values(), strict=True))


def urdf_text(
    hulls: list[Hull],
    mesh_dir: str,
    name: str = "kinect2hull_obstacles",
    group: str = "hull",
    planes: tuple | list = (),
) -> str:
    """URDF text: root link `world_root` and one link per hull (or per object), each
    fixed to the root, with a zero-mass inertial and one collision + visual per hull
    STL (`<mesh_dir>/<safe hull id>.stl`); one link with a box per planar obstacle."""
    files = safe_names([h.id for h in hulls])
    rgb = object_rgb(np.array([h.object for h in hulls]))
    body = [
        f'  <material name="obj{int(h.object)}"><color rgba="'
        + " ".join(_num(x) for x in rgb[i])
        + ' 0.6"/></material>'
        for i, h in enumerate(hulls)
        if all(g.object != h.object for g in hulls[:i])
    ]
    body += ['  <link name="world_root">', _STATIC_INERTIAL, "  </link>"]
    for link, idx in _link_groups(hulls, group):
        body += [f"  <link name={quoteattr(link)}>", _STATIC_INERTIAL]
        for i in idx:
            h = hulls[i]
            geom = (
                f"<geometry><mesh filename={quoteattr(f'{mesh_dir}/{files[i]}.stl')}/>"
                "</geometry>"
            )
            body.append(
                f'    <visual name={quoteattr(h.id)}><origin xyz="0 0 0"/>{geom}'
                f'<material name="obj{int(h.object)}"/></visual>'
            )
            body.append(
                f'    <collision name={quoteattr(h.id)}><origin xyz="0 0 0"/>{geom}'
                "</collision>"
            )
        body += [
            "  </link>",
            f'  <joint name={quoteattr(link + "_fixed")} type="fixed">'
            f'<parent link="world_root"/><child link={quoteattr(link)}/>'
            '<origin xyz="0 0 0" rpy="0 0 0"/></joint>',
        ]
    used = {link for link, _ in _link_groups(hulls, group)} | {"world_root"}
    pnames = safe_names([p.id for p in planes])
    for p, link in zip(planes, pnames, strict=True):
        while link in used:
            link += "_plane"
        used.add(link)
        c, rot, half = plane_box(p)
        org = (
            f'<origin xyz="{" ".join(_num(v) for v in c)}" '
            f'rpy="{" ".join(_num(v) for v in _rpy(rot))}"/>'
        )
        geom = f'<geometry><box size="{" ".join(_num(2 * v) for v in half)}"/></geometry>'
        body += [
            f"  <link name={quoteattr(link)}>",
            _STATIC_INERTIAL,
            f"    <visual name={quoteattr(p.id)}>{org}{geom}</visual>",
            f"    <collision name={quoteattr(p.id)}>{org}{geom}</collision>",
            "  </link>",
            f'  <joint name={quoteattr(link + "_fixed")} type="fixed">'
            f'<parent link="world_root"/><child link={quoteattr(link)}/>'
            '<origin xyz="0 0 0" rpy="0 0 0"/></joint>',
        ]
    return (
        "\n".join(
            [
                '<?xml version="1.0"?>',
                f"<robot name={quoteattr(name)}>",
                f"  <!-- hulls, world, metres: one link per {group}, fixed to world_root;"
                " zero mass = static -->",
                *body,
                "</robot>",
            ]
        )
        + "\n"
    )


def moveit_scene_text(
    hulls: list[Hull], name: str = "kinect2hull_obstacles", group: str = "hull"
) -> str:
    """MoveIt `.scene` text: one collision object per hull (or per object), each a set
    of mesh shapes at identity pose (vertices are world frame), coloured by object."""
    rgb = object_rgb(np.array([h.object for h in hulls]))
    lines = [name]
    for obj, idx in _link_groups(hulls, group):
        lines += [f"* {obj}", "0 0 0", "0 0 0 1", str(len(idx))]
        for i in idx:
            h = hulls[i]
            lines += ["mesh", f"{len(h.vertices)} {len(h.faces)}"]
            lines += [" ".join(_num(c) for c in v) for v in h.vertices]
            lines += [" ".join(str(int(j)) for j in f) for f in h.faces]
            lines += ["0 0 0", "0 0 0 1", " ".join(_num(x) for x in rgb[i]) + " 0.6"]
        lines.append("0")  # no subframes
    lines.append(".")
    return "\n".join(lines) + "\n"


def glb_bytes(hulls: list[Hull]) -> bytes:
    """Binary glTF of the hulls (one node per hull)."""
    import trimesh

    scene = trimesh.Scene()
    for h in hulls:
        scene.add_geometry(
            trimesh.Trimesh(h.vertices, h.faces, process=False),
            node_name=h.id,
            geom_name=h.id,
        )
    return scene.export(file_type="glb")


def write_hull_file(
    path: str | Path,
    hulls: list[Hull],
    fmt: str,
    group: str = "hull",
    planes: tuple | list = (),
    **extra,
) -> list[Path]:
    """Write `hulls` to `path` in format `fmt`; returns every file written.

    group : "hull" or "object", how URDF links and MoveIt objects group the hulls.
    planes : planar obstacles, written by json (as they are), mjcf and urdf (thin
        boxes); the other formats hold hulls only.
    """
    path = Path(path)
    hulls = list(hulls)
    if not hulls:
        raise DataError(f"{path}: no hulls to export")
    check_choice(group, GROUPS, "--group")
    if fmt == "json":
        return [write_hulls(path, hulls, planes, **extra)]
    if fmt == "obj":
        mtl = write_text_atomic(path.with_suffix(".mtl"), mtl_text(hulls))
        return [write_text_atomic(path, obj_text(hulls, mtllib=mtl.name)), mtl]
    if fmt == "mjcf":
        return [write_text_atomic(path, mjcf_text(hulls, planes=planes))]
    if fmt == "urdf":
        mesh_dir = f"{path.stem}_meshes"
        written = []
        for h, fn in zip(hulls, safe_names([h.id for h in hulls]), strict=True):
            written.append(
                write_bytes_atomic(path.parent / mesh_dir / f"{fn}.stl", _stl_bytes(h))
            )
        written.append(
            write_text_atomic(
                path, urdf_text(hulls, mesh_dir, group=group, planes=planes)
            )
        )
        return written
    if fmt == "moveit-scene":
        return [write_text_atomic(path, moveit_scene_text(hulls, group=group))]
    if fmt == "glb":
        data = glb_bytes(hulls)
        return [write_atomic(path, lambda p: p.write_bytes(data))]
    raise ConfigError(f"--format: expected one of {', '.join(FORMATS)}, got {fmt!r}")


#: file name suffix per format (MJCF is XML)
SUFFIX = {
    "json": ".json",
    "obj": ".obj",
    "mjcf": ".xml",
    "urdf": ".urdf",
    "glb": ".glb",
    "moveit-scene": ".scene",
}


def export_hulls(hulls_path: str | Path, fmt: str, out_dir: str | Path) -> Path:
    """Read `hulls_path` (hulls.json) and write `out_dir/hulls<suffix>` in `fmt`.

    Returns the main file (the URDF for "urdf"; its STL files sit beside it).
    """
    from .hulls_json import planes_from_doc, read_hulls

    if fmt not in FORMATS:
        raise ConfigError(
            f"export format: expected one of {', '.join(FORMATS)}, got {fmt!r}"
        )
    hulls, doc = read_hulls(hulls_path)
    out = Path(out_dir) / f"{Path(hulls_path).stem}{SUFFIX[fmt]}"
    if fmt == "json" and out.resolve() == Path(hulls_path).resolve():
        return out
    planes = planes_from_doc(doc, str(hulls_path))
    skip = ("schema", "frame", "units", "planes")
    extra = {k: v for k, v in doc.items() if k not in skip}
    write_hull_file(out, hulls, fmt, planes=planes, **(extra if fmt == "json" else {}))
    return out
