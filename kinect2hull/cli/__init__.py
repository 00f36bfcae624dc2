"""The `kinect2hull` command line: a thin shell over the pipeline functions.

Each command parses its options, builds a frozen config, calls one library function
and reports. Errors derived from `Kinect2HullError` become one line on stderr and the
error's exit code; usage errors (unknown option, bad value, missing argument) are one
line too, `error: ... (see 'kinect2hull CMD --help')`, exit 2; anything unexpected is
one line unless `--debug` is given.

Exit codes: 0 ok, 1 data/runtime error, 2 usage or configuration error,
4 `check` found a collision, 130 interrupted (Ctrl-C).

One grammar: the global options `--json`, `--seed N`, `-v`/`-vv`, `-q` and `--debug`
are accepted before or after any subcommand (`kinect2hull --json check ...` ==
`kinect2hull check ... --json`; a value given after the subcommand wins). `-v` logs
per-stage timings and decisions on stderr, `-vv` debug detail; `-q` silences progress
bars and info lines (warnings and errors still show). Progress bars: see
`cli/progress.py`.

Adding a command (start-up stays fast, `kinect2hull --help` <= 0.3 s): write
`cli/NAME.py` registering `@main.command("name")`, import only click and light config
modules at its top (numpy, Open3D, numba, matplotlib, trimesh inside the command
function), and add `"name": ("NAME", "one-line summary")` to `_LAZY_COMMANDS` below.
The module is imported only when that command runs (or for `main.commands`).
"""

from __future__ import annotations

import difflib
import errno
import importlib
import json
import logging
import os
import signal
import sys
import threading
from dataclasses import dataclass

import click

from .. import __version__

log = logging.getLogger("kinect2hull")

# command name -> (module under kinect2hull.cli, summary shown by `kinect2hull --help`)
_LAZY_COMMANDS: dict[str, tuple[str, str]] = {
    "synth": ("scan", "Render a simulated Kinect v1 scan of a tabletop layout."),
    "ingest": ("scan", "Read a frame into world-frame points (cloud.npz)."),
    "filter": ("scan", "Remove spurious points and the support plane; split objects."),
    "segment": ("scan", "Split each object into convex pieces (hulls.json)."),
    "scan-to-hulls": ("scan", "Ingest, filter and segment one frame into hulls.json."),
    "run": ("scan", "Run a TOML pipeline recipe (see pipelines/)."),
    "export": ("export", "Write a hull set in another format (OBJ, MJCF, URDF, ...)."),
    "check": ("check", "Signed distances from points, spheres, capsules or a robot."),
    "evaluate": ("evaluate", "Compare a hull set with the ground truth of a scene."),
    "batch": ("batch", "Convex hulls for every frame of a recorded depth sequence."),
    "replay": ("replay", "Replay the JACO contour-following demo on a hull set."),
    "experiment": ("experiment", "The thesis's controller comparison on a UR5."),
    "twin-arms": ("twin_arms", "Two robots with the Virtual Hindrance Robot."),
    "live": ("live", "Depth stream -> self-filter -> incremental hulls -> ZeroMQ."),
    "view": ("view", "Look at a result in the browser (cloud, hulls, replay)."),
}


def _lazy_commands() -> dict[str, tuple[str, str]]:
    """The table's commands whose module is installed."""
    here = os.path.dirname(__file__)
    return {
        n: (m, t)
        for n, (m, t) in _LAZY_COMMANDS.items()
        if os.path.exists(os.path.join(here, f"{m}.py"))
    }


@dataclass
class Context:
    """Options shared by every command."""

    json: bool = False
    verbose: int = 0
    quiet: bool = False
    seed: int = 0
    debug: bool = False


def _configure_logging(opts: Context) -> None:
    """Default WARNING; -v INFO (stage timings, decisions); -vv DEBUG; -q ERROR."""
    if opts.quiet and not opts.verbose:
        level = logging.ERROR
    else:
        level = (logging.WARNING, logging.INFO, logging.DEBUG)[min(opts.verbose, 2)]
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("%(message)s"))
    log.handlers[:] = [handler]
    log.setLevel(level)
    log.propagate = False


def _root_opts(ctx: click.Context) -> Context:
    root = ctx.find_root()
    if not isinstance(root.obj, Context):
        root.obj = Context()
    return root.obj


# ---------------------------------------------------------------- global options
def _set_json(ctx, _param, value):
    if value:
        _root_opts(ctx).json = True
    return value


def _set_verbose(ctx, _param, value):
    if value:
        o = _root_opts(ctx)
        o.verbose += value
        _configure_logging(o)
    return value


def _set_quiet(ctx, _param, value):
    if value:
        o = _root_opts(ctx)
        o.quiet = True
        _configure_logging(o)
    return value


def _set_seed(ctx, _param, value):
    if value is not None:
        _root_opts(ctx).seed = value
    return value


def _set_debug(ctx, _param, value):
    if value:
        _root_opts(ctx).debug = True
    return value


def _global_params() -> list[click.Option]:
    """The global options as a subcommand accepts them (same effect as before it)."""
    return [
        click.Option(
            ["--json", "_g_json"],
            is_flag=True,
            expose_value=False,
            callback=_set_json,
            help="Machine-readable summary on stdout (global option).",
        ),
        click.Option(
            ["--seed", "_g_seed"],
            type=int,
            default=None,
            metavar="N",
            expose_value=False,
            callback=_set_seed,
            help="Seed for every random step (global option).",
        ),
        click.Option(
            ["-v", "--verbose", "_g_verbose"],
            count=True,
            expose_value=False,
            callback=_set_verbose,
            help="Stage timings and decisions on stderr; -vv debug (global option).",
        ),
        click.Option(
            ["-q", "--quiet", "_g_quiet"],
            is_flag=True,
            expose_value=False,
            callback=_set_quiet,
            help="No progress bars or info lines (global option).",
        ),
        click.Option(
            ["--debug", "_g_debug"],
            is_flag=True,
            expose_value=False,
            callback=_set_debug,
            help="Show Python tracebacks on errors (global option).",
        ),
    ]


def _attach_globals(cmd: click.Command) -> None:
    """Give `cmd` (and its subcommands) every global option it does not define."""
    taken = {o for p in cmd.params for o in (*p.opts, *p.secondary_opts)}
    for g in _global_params():
        if not taken.intersection(g.opts):
            cmd.params.append(g)
    if isinstance(cmd, click.Group):
        for sub in cmd.commands.values():
            _attach_globals(sub)


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


class _Commands(dict):
    """`main.commands`: reading it as a whole imports every command module."""

    _loading = False

    def _load_all(self) -> None:
        if _Commands._loading:
            return
        _Commands._loading = True
        try:
            for mod in dict.fromkeys(m for m, _ in _lazy_commands().values()):
                importlib.import_module(f"{__name__}.{mod}")
        finally:
            _Commands._loading = False

    def _load(self, name) -> None:
        lazy = _lazy_commands()
        if not dict.__contains__(self, name) and name in lazy:
            importlib.import_module(f"{__name__}.{lazy[name][0]}")

    def __iter__(self):
        self._load_all()
        return super().__iter__()

    def __len__(self):
        self._load_all()
        return super().__len__()

    def keys(self):
        self._load_all()
        return super().keys()

    def values(self):
        self._load_all()
        return super().values()

    def items(self):
        self._load_all()
        return super().items()

    def __contains__(self, name):
        self._load(name)
        return super().__contains__(name)

    def __getitem__(self, name):
        self._load(name)
        return super().__getitem__(name)

    def get(self, name, default=None):
        self._load(name)
        return super().get(name, default)


class Group(click.Group):
    """The kinect2hull group: commands imported on first use, global options on every
    command, library errors and usage errors as one line with an exit code."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.commands = _Commands(self.commands)

    def add_command(self, cmd: click.Command, name: str | None = None) -> None:
        _attach_globals(cmd)
        super().add_command(cmd, name)

    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted(set(dict.keys(self.commands)) | set(_lazy_commands()))

    def get_command(self, ctx: click.Context, cmd_name: str):
        return self.commands.get(cmd_name)

    def resolve_command(self, ctx: click.Context, args):
        name = args[0] if args else None
        if name is not None and self.get_command(ctx, name) is None:
            if not name.startswith("-"):
                close = difflib.get_close_matches(name, self.list_commands(ctx), n=1)
                hint = f" (did you mean {close[0]}?)" if close else ""
                ctx.fail(f"no such command {name!r}{hint}")
        return super().resolve_command(ctx, args)

    def format_commands(self, ctx: click.Context, formatter) -> None:
        """Summaries from `_LAZY_COMMANDS` (no import) or the loaded command."""
        rows = []
        for name in self.list_commands(ctx):
            if dict.__contains__(self.commands, name):
                cmd = dict.__getitem__(self.commands, name)
                if cmd.hidden:
                    continue
                text = _LAZY_COMMANDS.get(name, ("", ""))[1] or cmd.get_short_help_str()
            else:
                text = _LAZY_COMMANDS[name][1]
            rows.append((name, text))
        if rows:
            with formatter.section("Commands"):
                formatter.write_dl(rows)

    def main(
        self, args=None, prog_name=None, complete_var=None, standalone_mode=True, **kw
    ):
        if not standalone_mode:
            return super().main(args, prog_name, complete_var, False, **kw)
        if args is None and threading.current_thread() is threading.main_thread():
            signal.signal(signal.SIGINT, _on_sigint)
        try:
            self._main(args, prog_name, complete_var, **kw)
        finally:
            # args None: the process's own command line (not CliRunner). The command is
            # over and its outputs are complete: a Ctrl-C during interpreter shutdown
            # must not turn exit code 0 into a KeyboardInterrupt traceback.
            if args is None and threading.current_thread() is threading.main_thread():
                signal.signal(signal.SIGINT, signal.SIG_IGN)

    def _main(self, args, prog_name, complete_var, **kw):
        try:
            rv = super().main(args, prog_name, complete_var, False, **kw)
        except click.UsageError as exc:
            where = exc.ctx.command_path if exc.ctx is not None else "kinect2hull"
            msg = _one_line(exc.format_message()).rstrip(".")
            click.echo(f"error: {msg} (see '{where} --help')", err=True)
            sys.exit(2)
        except click.ClickException as exc:
            click.echo(f"error: {_one_line(exc.format_message())}", err=True)
            sys.exit(exc.exit_code)
        except (click.exceptions.Abort, KeyboardInterrupt):
            click.echo("error: interrupted", err=True)
            sys.exit(130)
        except OSError as exc:
            if exc.errno == errno.EPIPE:  # output piped into `head`: not an error
                sys.exit(0)
            raise
        sys.exit(rv if isinstance(rv, int) else 0)

    def invoke(self, ctx: click.Context):  # noqa: D401
        from ..errors import Kinect2HullError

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
            if _SIGINT_SEEN or _caused_by_interrupt(exc):
                # a Ctrl-C that surfaced as another error (numba's dispatcher turns a
                # KeyboardInterrupt in compiled code into a SystemError; a worker
                # thread's state may be half-updated): still an interruption
                click.echo("error: interrupted", err=True)
                sys.exit(130)
            if _debug_requested():
                raise
            click.echo(
                f"error: internal error {type(exc).__name__}: {exc} (rerun with --debug "
                "for the traceback)",
                err=True,
            )
            sys.exit(1)


_SIGINT_SEEN = False


def _on_sigint(signum, frame) -> None:
    """SIGINT handler of the command-line process: remember it, then interrupt as
    Python's default handler does."""
    global _SIGINT_SEEN
    _SIGINT_SEEN = True
    raise KeyboardInterrupt


def _caused_by_interrupt(exc: BaseException) -> bool:
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return True
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return False


def _debug_requested() -> bool:
    ctx = click.get_current_context(silent=True)
    return (
        ctx is not None
        and isinstance(ctx.find_root().obj, Context)
        and (ctx.find_root().obj.debug)
    )


def emit(ctx: click.Context, summary: dict, human: str | None = None) -> None:
    """Report a command's result: JSON on stdout with --json, else a human line."""
    opts = opts_of(ctx)
    if opts.json:
        from ..exchange.atomic import _json_default

        click.echo(json.dumps(summary, indent=2, sort_keys=True, default=_json_default))
    elif human:
        click.echo(human)


def seed_option(f):
    """`--seed N` on a command (kept for command modules that declare it; every command
    accepts --seed anyway): same as the global --seed, the command's wins."""
    return click.option(
        "--seed",
        "_seed",
        type=int,
        default=None,
        metavar="N",
        expose_value=False,
        callback=_set_seed,
        is_eager=True,
        help="Seed for every random step (overrides the global --seed).",
    )(f)


def opts_of(ctx: click.Context) -> Context:
    """The shared options object of the current invocation."""
    return _root_opts(ctx)


class _Bars:
    """Install the tqdm sink of `kinect2hull.progress` for one command; whether a bar
    shows is decided when it starts (after the subcommand's -q/--json are parsed)."""

    def __init__(self, ctx: click.Context) -> None:
        self.ctx = ctx
        self.old = None

    def _factory(self, desc: str, total, unit: str):
        from .. import progress
        from .progress import bars_enabled, tqdm_sink

        o = opts_of(self.ctx)
        if not bars_enabled(o.quiet, o.json):
            return progress._Null()
        return tqdm_sink(desc, total, unit)

    def __enter__(self):
        from .. import progress

        self.old = progress.set_sink(self._factory)
        return self

    def __exit__(self, *exc):
        from .. import progress

        progress.set_sink(self.old)
        return False


@click.group(cls=Group, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="kinect2hull")
@click.option(
    "--json", "as_json", is_flag=True, help="Machine-readable summary on stdout."
)
@click.option(
    "-v",
    "--verbose",
    count=True,
    help="Stage timings and decisions on stderr (-vv debug).",
)
@click.option("-q", "--quiet", is_flag=True, help="No progress bars or info lines.")
@click.option(
    "--seed",
    type=int,
    default=0,
    show_default=True,
    metavar="N",
    help="Seed for every random step.",
)
@click.option("--debug", is_flag=True, help="Show Python tracebacks on errors.")
@click.pass_context
def main(
    ctx: click.Context, as_json: bool, verbose: int, quiet: bool, seed: int, debug: bool
) -> None:
    """kinect2hull: depth camera frames to convex hulls and robot velocity constraints.

    Global options go before or after the command. Exit codes: 0 ok, 1 data/runtime
    error, 2 usage/config error, 4 collision found, 130 interrupted.
    """
    ctx.obj = Context(json=as_json, verbose=verbose, quiet=quiet, seed=seed, debug=debug)
    _configure_logging(ctx.obj)
    ctx.with_resource(_Bars(ctx))


__all__ = ["Context", "emit", "main", "opts_of", "seed_option"]
