"""`kinect2hull view OUT`: look at a result in the browser (viser)."""

from __future__ import annotations

from pathlib import Path

import click

from . import emit, main


@main.command("view")
@click.argument("out", type=click.Path(path_type=Path))
@click.option(
    "--host",
    default="127.0.0.1",
    show_default=True,
    help="Address to bind (local only unless you change it).",
)
@click.option(
    "--port",
    type=click.IntRange(0, 65535),
    default=8080,
    show_default=True,
    help="Port (the next free one if taken).",
)
@click.option(
    "--timeout-s",
    type=click.FloatRange(min=0),
    default=3600.0,
    show_default=True,
    help="Stop serving after this long (Ctrl-C stops too).",
)
@click.option(
    "--max-points",
    type=click.IntRange(1),
    default=None,
    metavar="N",
    help="Draw at most N cloud points (default 100000).",
)
@click.option(
    "--export",
    "export",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="Write a self-contained HTML recording instead of serving (opens offline).",
)
@click.pass_context
def view_cmd(
    ctx,
    out: Path,
    host: str,
    port: int,
    timeout_s: float,
    max_points: int | None,
    export: Path | None,
) -> None:
    """Show OUT in the browser: the filtered cloud coloured by object, the hulls
    (transparent, one colour per object, ids), the support plane and camera frustum;
    replays: the arm moving along trajectory.csv with a time slider and play button,
    its nearest contact and clearance; batches: a frame slider.

    OUT is a scan-to-hulls/run folder, a batch folder, a replay folder or a
    hulls.json. Prints the URL and serves until --timeout-s or Ctrl-C.
    """
    from ..viewer.app import export_html, serve
    from ..viewer.content import MAX_POINTS, load_content

    content = load_content(out, max_points or MAX_POINTS)
    for note in content.notes:
        click.echo(f"view: {note}", err=True)
    if export is not None:
        path = export_html(content, export)
        emit(ctx, {"export": str(path), "kind": content.kind}, f"wrote {path}")
        return

    def ready(url: str) -> None:
        emit(ctx, {"url": url, "kind": content.kind}, f"viewer at {url} (Ctrl-C stops)")

    try:
        serve(content, host, port, timeout_s, on_ready=ready)
    except KeyboardInterrupt:
        pass
