"""Hull sets as files for physics engines and viewers: OBJ, MJCF, URDF, GLB (and JSON).

- OBJ: one `o <hull id>` object per hull, global 1-based indices (PyBullet's compound
  convention: `createCollisionShape(GEOM_MESH, fileName=...)` makes one convex part per
  object).
- MJCF: MuJoCo convexifies every mesh geom and ignores OBJ groups, so each hull is its
  own `<mesh>` asset with inline `vertex="..."` data (no side files) and one `<geom>`
  in a static body. Vertices are exact; MuJoCo recomputes the hull (the same one).
- URDF: one link `obstacles` with one `<collision>` (and `<visual>`) per hull, each a
  binary STL written next to the URDF in `<stem>_meshes/`.
- GLB: a trimesh scene with one node per hull (viewers).
- JSON: `hulls_json.write_hulls` (the native format).

All coordinates are world frame, metres. Every file is written atomically.
"""

from __future__ import annotations

from pathlib import Path
from xml.sax.saxutils import quoteattr

from ..errors import ConfigError, DataError
from ..hulls import Hull
from .atomic import write_atomic, write_bytes_atomic, write_text_atomic
from .hulls_json import write_hulls

FORMATS = ("json", "obj", "mjcf", "urdf", "glb")

# 1e-9 m, as hulls.json: far below sensor precision, byte-stable across platforms
_FMT = "{:.9f}"


def _num(x: float) -> str:
    s = _FMT.format(float(x)).rstrip("0").rstrip(".")
    return "0" if s in ("-0", "") else s


def obj_text(hulls: list[Hull]) -> str:
    """OBJ text: one object per hull, outward CCW triangles, 1-based global indices."""
    lines = ["# kinect2hull convex hulls (world frame, metres); one object per hull"]
    base = 1
    for h in hulls:
        lines.append(f"o {h.id}")
        lines += ["v " + " ".join(_num(c) for c in v) for v in h.vertices]
        lines += ["f " + " ".join(str(int(i) + base) for i in f) for f in h.faces]
        base += len(h.vertices)
    return "\n".join(lines) + "\n"


def _safe_name(hid: str) -> str:
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in hid)


def mjcf_text(
    hulls: list[Hull], model: str = "kinect2hull_obstacles", rgba: str = "0.8 0.3 0.2 0.5"
) -> str:
    """MJCF text: one mesh asset (inline vertices) and one geom per hull."""
    assets, geoms = [], []
    for h in hulls:
        name = _safe_name(h.id)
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


def urdf_text(
    hulls: list[Hull], mesh_dir: str, name: str = "kinect2hull_obstacles"
) -> str:
    """URDF text: link `obstacles` with one collision + visual per hull STL."""
    body = []
    for h in hulls:
        fn = f"{mesh_dir}/{_safe_name(h.id)}.stl"
        geom = f"<geometry><mesh filename={quoteattr(fn)}/></geometry>"
        body.append(
            f'    <visual name={quoteattr(h.id)}><origin xyz="0 0 0"/>{geom}</visual>'
        )
        cname = quoteattr(h.id)
        body.append(
            f'    <collision name={cname}><origin xyz="0 0 0"/>{geom}</collision>'
        )
    return (
        "\n".join(
            [
                '<?xml version="1.0"?>',
                f"<robot name={quoteattr(name)}>",
                "  <!-- hulls, world, metres: one collision per hull -->",
                '  <link name="obstacles">',
                *body,
                "  </link>",
                "</robot>",
            ]
        )
        + "\n"
    )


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


def write_hull_file(path: str | Path, hulls: list[Hull], fmt: str, **extra) -> list[Path]:
    """Write `hulls` to `path` in format `fmt`; returns every file written."""
    path = Path(path)
    if not hulls:
        raise DataError(f"{path}: no hulls to export")
    if fmt == "json":
        return [write_hulls(path, hulls, **extra)]
    if fmt == "obj":
        return [write_text_atomic(path, obj_text(hulls))]
    if fmt == "mjcf":
        return [write_text_atomic(path, mjcf_text(hulls))]
    if fmt == "urdf":
        mesh_dir = f"{path.stem}_meshes"
        written = []
        for h in hulls:
            written.append(
                write_bytes_atomic(
                    path.parent / mesh_dir / f"{_safe_name(h.id)}.stl", _stl_bytes(h)
                )
            )
        written.append(write_text_atomic(path, urdf_text(hulls, mesh_dir)))
        return written
    if fmt == "glb":
        data = glb_bytes(hulls)
        return [write_atomic(path, lambda p: p.write_bytes(data))]
    raise ConfigError(f"--format: expected one of {', '.join(FORMATS)}, got {fmt!r}")


#: file name suffix per format (MJCF is XML)
SUFFIX = {"json": ".json", "obj": ".obj", "mjcf": ".xml", "urdf": ".urdf", "glb": ".glb"}


def export_hulls(hulls_path: str | Path, fmt: str, out_dir: str | Path) -> Path:
    """Read `hulls_path` (hulls.json) and write `out_dir/hulls<suffix>` in `fmt`.

    Returns the main file (the URDF for "urdf"; its STL files sit beside it).
    """
    from .hulls_json import read_hulls

    if fmt not in FORMATS:
        raise ConfigError(
            f"export format: expected one of {', '.join(FORMATS)}, got {fmt!r}"
        )
    hulls, doc = read_hulls(hulls_path)
    out = Path(out_dir) / f"{Path(hulls_path).stem}{SUFFIX[fmt]}"
    if fmt == "json" and out.resolve() == Path(hulls_path).resolve():
        return out
    extra = {k: v for k, v in doc.items() if k not in ("schema", "frame", "units")}
    write_hull_file(out, hulls, fmt, **(extra if fmt == "json" else {}))
    return out
