"""`kinect2hull export HULLS --format json|obj|mjcf|urdf|glb -o OUT`."""

from __future__ import annotations

from pathlib import Path

import click

from ..exchange.hulls_json import read_hulls
from ..exchange.mesh_formats import FORMATS, SUFFIX, write_hull_file
from . import emit, main


@main.command("export")
@click.argument("hulls", type=click.Path(dir_okay=False, path_type=Path))
@click.option(
    "--format",
    "fmt",
    type=click.Choice(FORMATS),
    required=True,
    help="json (native), obj (one object per hull, PyBullet), mjcf (MuJoCo: one "
    "mesh + geom per hull), urdf (one collision per hull STL), glb (viewers).",
)
@click.option(
    "-o",
    "--out",
    "out",
    type=click.Path(path_type=Path),
    default=None,
    help="Output file (default: HULLS with the format's suffix).",
)
@click.pass_context
def export_cmd(ctx: click.Context, hulls: Path, fmt: str, out: Path | None) -> None:
    """Write the hull set HULLS (hulls.json) in another format."""
    hs, doc = read_hulls(hulls)
    out = out or hulls.with_suffix(SUFFIX[fmt])
    extra = {k: v for k, v in doc.items() if k not in ("schema", "frame", "units")}
    written = write_hull_file(out, hs, fmt, **(extra if fmt == "json" else {}))
    emit(
        ctx,
        {"format": fmt, "hulls": len(hs), "outputs": [str(p) for p in written]},
        f"wrote {len(hs)} hull(s) as {fmt}: {out}"
        + (f" (+{len(written) - 1} mesh files)" if len(written) > 1 else ""),
    )
