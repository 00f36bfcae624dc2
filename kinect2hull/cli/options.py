"""click options generated from the frozen config dataclasses.

Each field `voxel_size_m` becomes `--voxel-size-m`, its default is the dataclass's
(never retyped here) and its help is the field's docstring. Tuple fields take
comma-separated numbers with a metavar naming them (`FX,FY,CX,CY`, `X,Y,Z`); string
fields with a fixed set of values are `click.Choice`s (`_CHOICES`); int fields take
integers only; metavars carry the unit of the field's suffix (`M`, `S`, `DEG`, `PX`).
An option that is not given keeps the config's value; an explicit value (0 included)
is always applied. Config errors name the option (`--grid-stride`), not the field.
"""

from __future__ import annotations

import ast
import dataclasses
import importlib
import inspect
import re
import textwrap
import types
import typing
from functools import cache
from typing import Any

import click

from ..errors import ConfigError
from ..validate import parse_floats


@cache
def field_docs(cls: type) -> dict[str, str]:
    """Attribute docstrings of a dataclass, read from its source."""
    try:
        tree = ast.parse(textwrap.dedent(inspect.getsource(cls)))
    except (OSError, TypeError):
        return {}
    body = tree.body[0].body  # type: ignore[attr-defined]
    out: dict[str, str] = {}
    for node, nxt in zip(body, body[1:] + [None], strict=True):
        if isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            if isinstance(nxt, ast.Expr) and isinstance(
                getattr(nxt, "value", None), ast.Constant
            ):
                out[node.target.id] = " ".join(str(nxt.value.value).split())
    return out


def _base_type(tp: Any) -> tuple[Any, bool]:
    """(inner type, optional?) of an annotation like `float | None`."""
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        return (args[0] if len(args) == 1 else tp), True
    return tp, False


_TUPLE_METAVARS = {"intrinsics": "FX,FY,CX,CY"}
_UNIT_METAVARS = {"_m": "M", "_m3": "M3", "_s": "S", "_deg": "DEG", "_px": "PX"}
# (config class, field) -> "module:attribute" holding the field's allowed values
_CHOICES = {
    ("SegmentConfig", "method"): "kinect2hull.segment:METHODS",
    ("SegmentConfig", "completion"): "kinect2hull.completion:COMPLETION_METHODS",
}


def _choices(cls: type, name: str) -> tuple[str, ...] | None:
    spec = getattr(cls, "CHOICES", {}).get(name) or _CHOICES.get((cls.__name__, name))
    if spec is None or not isinstance(spec, str):
        return tuple(spec) if spec else None
    mod, attr = spec.split(":")
    try:
        return tuple(getattr(importlib.import_module(mod), attr))
    except (ImportError, AttributeError):
        return None


def _tuple_metavar(name: str, n: int | None) -> str:
    if name in _TUPLE_METAVARS:
        return _TUPLE_METAVARS[name]
    if n == 3:
        return "X,Y,Z"
    if n is None:
        return "V1,V2,..."
    return ",".join(f"V{i + 1}" for i in range(n))


def _unit_metavar(name: str, tp: type) -> str:
    for suffix, mv in sorted(_UNIT_METAVARS.items(), key=lambda kv: -len(kv[0])):
        if name.endswith(suffix):
            return mv
    return "N" if tp is int else "FLOAT" if tp is float else "TEXT"


class _Tuple(click.ParamType):
    name = "x,y,..."

    def __init__(self, n: int | None) -> None:
        self.n = n

    def convert(self, value, param, ctx):
        if isinstance(value, tuple):
            return value
        if str(value).lower() in ("none", ""):
            return None
        opt = param.opts[0] if param is not None and param.opts else "value"
        try:
            return parse_floats(value, self.n, opt)
        except ConfigError as exc:
            msg = str(exc)
            self.fail(
                msg[len(opt) + 2 :] if msg.startswith(f"{opt}: ") else msg, param, ctx
            )


def config_options(cls: type, skip: tuple[str, ...] = ()):
    """Decorator adding one option per field of `cls` (None: keep the config's value)."""
    hints = typing.get_type_hints(cls)
    docs = field_docs(cls)

    def deco(f):
        for fld in reversed(dataclasses.fields(cls)):
            if fld.name in skip:
                continue
            tp, _ = _base_type(hints[fld.name])
            opt = "--" + fld.name.replace("_", "-")
            default = fld.default if fld.default is not dataclasses.MISSING else None
            help_ = f"{docs.get(fld.name, '')} [default: {default}]"
            dest = f"{cls.__name__}__{fld.name}"
            if tp is bool:
                f = click.option(
                    f"{opt}/--no-{fld.name.replace('_', '-')}",
                    dest,
                    default=None,
                    help=help_,
                )(f)
            elif typing.get_origin(tp) is tuple:
                args = typing.get_args(tp)
                n = None if (len(args) == 2 and args[1] is Ellipsis) else len(args)
                f = click.option(
                    opt,
                    dest,
                    type=_Tuple(n),
                    default=None,
                    metavar=_tuple_metavar(fld.name, n),
                    help=help_,
                )(f)
            elif tp is str and _choices(cls, fld.name):
                f = click.option(
                    opt,
                    dest,
                    type=click.Choice(_choices(cls, fld.name)),
                    default=None,
                    help=help_,
                )(f)
            elif tp in (int, float, str):
                f = click.option(
                    opt,
                    dest,
                    type=tp,
                    default=None,
                    metavar=_unit_metavar(fld.name, tp),
                    help=help_,
                )(f)
            else:
                continue
        return f

    return deco


def config_from_options(cls: type, base: Any, kwargs: dict[str, Any]) -> Any:
    """`base` (an instance of cls) with the options that were given applied; pops them."""
    prefix = f"{cls.__name__}__"
    changes = {}
    for key in [k for k in kwargs if k.startswith(prefix)]:
        val = kwargs.pop(key)
        if val is not None:
            changes[key[len(prefix) :]] = val
    if not changes:
        return base
    try:
        return dataclasses.replace(base, **changes)
    except (TypeError, ValueError) as exc:
        raise ConfigError(_as_option_names(str(exc), changes)) from None


def given_options(cls: type, kwargs: dict[str, Any]) -> set[str]:
    """Fields of `cls` whose option was given on the command line (call before
    `config_from_options`, which pops them)."""
    prefix = f"{cls.__name__}__"
    return {
        k[len(prefix) :]
        for k, v in kwargs.items()
        if k.startswith(prefix) and v is not None
    }


def _as_option_names(msg: str, changes: dict[str, Any]) -> str:
    """'filter grid_stride: must be >= 1' -> '--grid-stride: must be >= 1' for the
    fields given as options (the config's wording names the field)."""
    for name in changes:
        opt = "--" + name.replace("_", "-")
        msg = re.sub(rf"^(\w+ )?{re.escape(name)}\b", opt, msg)
    return msg
