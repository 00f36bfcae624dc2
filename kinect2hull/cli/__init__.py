"""The `kinect2hull` command line: a thin shell over the pipeline functions.

Each command parses its options, builds a frozen config, calls one library function
and reports. Errors derived from `Kinect2HullError` become one line on stderr and the
error's exit code (1 data, 2 usage/config, 4 collision found); anything unexpected is
one line too unless `--debug` is given.

Exit codes: 0 ok, 1 data/runtime error, 2 usage or configuration error,
4 `check` found a collision.
"""

from __future__ import annotations

import json
import logging
import sys
from dataclasses import dataclass

import click

from .. import __version__
from ..errors import Kinect2HullError
from ..exchange.atomic import _json_default

log = logging.getLogger("kinect2hull")


@dataclass
class Context:
    """Options shared by every command."""

    json: bool = False
    verbose: int = 0
    seed: int = 0
    debug: bool = False


class Group(click.Group):
    """click group that turns library errors into one-line messages and exit codes."""

    def invoke(self, ctx: click.Context):  # noqa: D401
        try:
            return super().invoke(ctx)
        except Kinect2HullError as exc:
            if _debug_requested():
                raise
            click.echo(f"error: {exc}", err=True)
            sys.exit(exc.exit_code)
        except (click.exceptions.Exit, click.exceptions.Abort, click.ClickException):
            raise
        except KeyboardInterrupt:
            click.echo("error: interrupted", err=True)
            sys.exit(130)
        except Exception as exc:  # one line for people; --debug shows the traceback
            if _debug_requested():
                raise
            click.echo(
                f"error: internal error {type(exc).__name__}: {exc} (rerun with --debug "
                "for the traceback)",
                err=True,
            )
            sys.exit(1)


def _debug_requested() -> bool:
    ctx = click.get_current_context(silent=True)
    while ctx is not None:
        if isinstance(ctx.obj, Context):
            return ctx.obj.debug
        ctx = ctx.parent
    return False


def emit(ctx: click.Context, summary: dict, human: str | None = None) -> None:
    """Report a command's result: JSON on stdout with --json, else a human line."""
    opts: Context = ctx.find_object(Context)
    if opts is not None and opts.json:
        click.echo(json.dumps(summary, indent=2, sort_keys=True, default=_json_default))
    elif human:
        click.echo(human)


def _set_seed(ctx: click.Context, _param, value):
    if value is not None:
        obj = ctx.find_object(Context)
        if obj is not None:
            obj.seed = value
    return value


def seed_option(f):
    """`--seed N` on a command; same as the group's --seed (the command's wins)."""
    return click.option(
        "--seed",
        "_seed",
        type=int,
        default=None,
        expose_value=False,
        callback=_set_seed,
        is_eager=True,
        help="Seed for every random step (overrides the global --seed).",
    )(f)


def opts_of(ctx: click.Context) -> Context:
    """The shared options object of the current invocation."""
    obj = ctx.find_object(Context)
    return obj if obj is not None else Context()


@click.group(cls=Group, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="kinect2hull")
@click.option(
    "--json", "as_json", is_flag=True, help="Machine-readable summary on stdout."
)
@click.option(
    "-v", "--verbose", count=True, help="More log output on stderr (-vv for debug)."
)
@click.option(
    "--seed", type=int, default=0, show_default=True, help="Seed for every random step."
)
@click.option("--debug", is_flag=True, help="Show Python tracebacks on errors.")
@click.pass_context
def main(ctx: click.Context, as_json: bool, verbose: int, seed: int, debug: bool) -> None:
    """kinect2hull: depth camera frames to convex hulls and robot velocity constraints.

    Exit codes: 0 ok, 1 data/runtime error, 2 usage/config error, 4 collision found.
    """
    ctx.obj = Context(json=as_json, verbose=verbose, seed=seed, debug=debug)
    level = logging.WARNING - 10 * min(verbose + 1, 2)  # default INFO, -v DEBUG
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("%(message)s"))
    log.handlers[:] = [handler]
    log.setLevel(level)
    log.propagate = False


# Command modules register themselves on `main` when imported, one per family.
from . import (  # noqa: E402
    batch,
    check,
    evaluate,
    experiment,
    export,
    replay,
    scan,
    twin_arms,
)

_COMMANDS = (batch, check, evaluate, experiment, export, replay, scan, twin_arms)
__all__ = ["Context", "emit", "main", "opts_of", "seed_option"]
