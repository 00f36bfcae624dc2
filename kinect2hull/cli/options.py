"""click options generated from the frozen config dataclasses.

Each field `voxel_size_m` becomes `--voxel-size-m`, its default is the dataclass's
(never retyped here) and its help is the field's docstring. Tuple fields take
comma-separated numbers.
"""

from __future__ import annotations

import ast
import dataclasses
import inspect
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


class _Tuple(click.ParamType):
    name = "x,y,..."

    def __init__(self, n: int | None) -> None:
        self.n = n

    def convert(self, value, param, ctx):
        if isinstance(value, tuple):
            return value
        if str(value).lower() in ("none", ""):
            return None
        try:
            return parse_floats(value, self.n, f"--{param.name.replace('_', '-')}")
        except ConfigError as exc:
            self.fail(str(exc), param, ctx)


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
                f = click.option(opt, dest, type=_Tuple(n), default=None, help=help_)(f)
            elif tp in (int, float, str):
                f = click.option(opt, dest, type=tp, default=None, help=help_)(f)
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
        raise ConfigError(str(exc)) from None
