"""`kinect2hull export HULLS --format json|obj|mjcf|urdf|glb|moveit-scene -o OUT`."""

from __future__ import annotations

from pathlib import Path

import click

from ..exchange.hulls_json import read_hulls
from ..exchange.mesh_formats import FORMATS, GROUPS, SUFFIX, write_hull_file
from . import emit, main


@main.command("export")
@click.argument("hulls", type=click.Path(dir_okay=False, path_type=Path))
@click.option(
    "--format",
    "fmt",
    type=click.Choice(FORMATS),
    required=True,
    help="json (native), obj (one object and material per hull: PyBullet, trimesh), "
    "mjcf (MuJoCo: one mesh + geom per hull), urdf (one static link per hull STL, "
    "fixed to a root), glb (viewers), moveit-scene (MoveIt .scene: one collision "
    "object per hull).",
)
@click.option(
    "--group",
    type=click.Choice(GROUPS),
    default="hull",
    show_default=True,
    help="urdf/moveit-scene: one link/collision object per hull, or per object.",
)
@click.option(
    "-o",
    "--out",
    "out",
    type=click.Path(path_type=Path),
    default=None,
    help="Output file (default: HULLS with the format's suffix).",
)
@click.option(
    "--repair",
    is_flag=True,
    help="Rebuild every hull's faces and planes from its vertices (for a hulls.json "
    "that fails the consistency checks); --format json writes the repaired set.",
)
@click.pass_context
def export_cmd(
    ctx: click.Context,
    hulls: Path,
    fmt: str,
    group: str,
    out: Path | None,
    repair: bool = False,
) -> None:
    """Write the hull set HULLS (hulls.json) in another format."""
    hs, doc = read_hulls(hulls, repair=repair)
    out = out or hulls.with_suffix(SUFFIX[fmt])
    from ..exchange.hulls_json import planes_from_doc

    planes = planes_from_doc(doc, str(hulls))
    skip = ("schema", "frame", "units", "planes")
    extra = {k: v for k, v in doc.items() if k not in skip}
    written = write_hull_file(
        out, hs, fmt, group=group, planes=planes, **(extra if fmt == "json" else {})
    )
    emit(
        ctx,
        {"format": fmt, "hulls": len(hs), "outputs": [str(p) for p in written]},
        f"wrote {len(hs)} hull(s) as {fmt}: {out}"
        + (f" (+{len(written) - 1} side files)" if len(written) > 1 else ""),
    )
