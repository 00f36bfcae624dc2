"""`check_*` helpers: coerce user-facing inputs and raise ValueError naming the value."""

from __future__ import annotations

import dataclasses
import types
import typing
from dataclasses import dataclass
from typing import Any

import numpy as np

from .errors import ConfigError, DataError


def check_points(
    points: Any, name: str = "points", allow_empty: bool = False
) -> np.ndarray:
    """Return `points` as a C-contiguous (n, 3) float64 array of finite values.

    Raises DataError naming `name` and the actual shape when it is not (n, 3), holds
    NaN/inf or a coordinate beyond MAX_ABS_COORD_M, or is empty (unless `allow_empty`).
    """
    try:
        arr = np.ascontiguousarray(points, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise DataError(f"{name}: cannot convert to a float array ({exc})") from None
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise DataError(f"{name}: expected shape (n, 3), got {arr.shape}")
    if not allow_empty and arr.shape[0] == 0:
        raise DataError(f"{name}: no points")
    if not np.all(np.isfinite(arr)):
        bad = int(np.count_nonzero(~np.isfinite(arr).all(axis=1)))
        raise DataError(f"{name}: {bad} point(s) hold NaN or inf")
    return check_coordinates(arr, name)


def check_transform(matrix: Any, name: str = "transform") -> np.ndarray:
    """Return a (4, 4) float64 rigid transform; raise ConfigError if it is not one.

    The rotation block must be orthonormal with determinant +1 (to 1e-6) and the last
    row must be [0, 0, 0, 1].
    """
    try:
        arr = np.asarray(matrix, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{name}: not a numeric 4x4 matrix ({exc})") from None
    if arr.shape != (4, 4):
        raise ConfigError(f"{name}: expected a 4x4 matrix, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ConfigError(f"{name}: holds NaN or inf")
    if not np.allclose(arr[3], [0.0, 0.0, 0.0, 1.0], atol=1e-9):
        raise ConfigError(f"{name}: last row must be [0, 0, 0, 1], got {arr[3].tolist()}")
    rot = arr[:3, :3]
    if not np.allclose(rot @ rot.T, np.eye(3), atol=1e-6) or np.linalg.det(rot) < 0:
        raise ConfigError(f"{name}: rotation block is not a proper rotation")
    return arr


def check_positive(value: Any, name: str) -> float:
    """Return `value` as a finite float > 0, else raise ConfigError."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{name}: expected a number, got {value!r}") from None
    if not np.isfinite(v) or v <= 0:
        raise ConfigError(f"{name}: must be a finite number > 0, got {value!r}")
    return v


def check_nonnegative(value: Any, name: str) -> float:
    """Return `value` as a finite float >= 0, else raise ConfigError."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{name}: expected a number, got {value!r}") from None
    if not np.isfinite(v) or v < 0:
        raise ConfigError(f"{name}: must be a finite number >= 0, got {value!r}")
    return v


def check_choice(value: Any, choices: tuple[str, ...], name: str) -> str:
    """Return `value` if it is one of `choices`, else raise ConfigError listing them."""
    if value not in choices:
        raise ConfigError(f"{name}: expected one of {', '.join(choices)}, got {value!r}")
    return str(value)


def parse_floats(text: str, n: int | None, name: str) -> tuple[float, ...]:
    """Parse 'a,b,c' into floats (exactly `n` of them when given); ConfigError if not."""
    parts = [p.strip() for p in str(text).split(",") if p.strip()]
    try:
        vals = tuple(float(p) for p in parts)
    except ValueError:
        raise ConfigError(
            f"{name}: expected comma-separated numbers, got {text!r}"
        ) from None
    if n is not None and len(vals) != n:
        raise ConfigError(
            f"{name}: expected {n} comma-separated numbers, got {len(vals)}"
        )
    if not all(np.isfinite(vals)):
        raise ConfigError(f"{name}: values must be finite, got {text!r}")
    if any(abs(v) > MAX_ABS_COORD_M for v in vals):
        lim = f"{MAX_ABS_COORD_M:g}"
        raise ConfigError(f"{name}: values must be within +-{lim}, got {text!r}")
    return vals


#: Largest coordinate magnitude accepted in point, vertex and primitive inputs, metres.
#: A robot workspace spans metres; 1e6 m (1000 km) keeps squared distances (1e12) and
#: every product the distance engines form far from float64 overflow (~1e308, reached
#: by squares of ~1e154), and still resolves 1e-6 m-relative tolerances.
MAX_ABS_COORD_M = 1e6


def check_coordinates(arr: np.ndarray, name: str, error: type = DataError) -> np.ndarray:
    """Raise `error` when some finite coordinate of `arr` exceeds MAX_ABS_COORD_M."""
    if arr.size and float(np.max(np.abs(arr))) > MAX_ABS_COORD_M:
        raise error(
            f"{name}: coordinate {float(np.max(np.abs(arr))):.3g} m exceeds the "
            f"{MAX_ABS_COORD_M:g} m limit (wrong units?)"
        )
    return arr


def did_you_mean(key: str, valid: Any) -> str:
    """' (did you mean X?)' for the closest of `valid` to `key`; '' if none is close."""
    import difflib

    close = difflib.get_close_matches(str(key), [str(v) for v in valid], n=1, cutoff=0.6)
    return f" (did you mean {close[0]}?)" if close else ""


def check_known_keys(mapping: dict, valid: Any, where: str) -> None:
    """ConfigError naming the first unknown key of `mapping` with a suggestion."""
    valid = list(valid)
    unknown = [k for k in mapping if k not in valid]
    if unknown:
        hints = ", ".join(f"{k}{did_you_mean(k, valid)}" for k in unknown)
        raise ConfigError(
            f"{where}: unknown key(s) {hints}; valid keys: {', '.join(valid)}"
        )


@dataclass(frozen=True)
class Range:
    """Allowed interval of a numeric config field (bounds None: unbounded)."""

    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False

    def contains(self, v: float) -> bool:
        if self.lo is not None and (v <= self.lo if self.lo_open else v < self.lo):
            return False
        if self.hi is not None and (v >= self.hi if self.hi_open else v > self.hi):
            return False
        return True

    def text(self) -> str:
        if self.hi is None:
            return f"{'>' if self.lo_open else '>='} {self.lo:g}"
        if self.lo is None:
            return f"{'<' if self.hi_open else '<='} {self.hi:g}"
        return (
            f"in {'(' if self.lo_open else '['}{self.lo:g}, {self.hi:g}"
            f"{')' if self.hi_open else ']'}"
        )


GT0 = Range(0.0, lo_open=True)
GE0 = Range(0.0)
GE1 = Range(1.0)


def _type_name(tp: Any) -> str:
    return {bool: "true or false", int: "an integer", float: "a number", str: "a string"}[
        tp
    ]


def check_value(value: Any, tp: Any, name: str) -> Any:
    """`value` coerced to the annotation `tp` (bool, int, float, str, tuples of those,
    `X | None`); ConfigError naming `name` and the value otherwise. Other annotations
    pass through unchanged. Integral floats are accepted for ints (TOML `10.0`)."""
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if value is None and len(args) < len(typing.get_args(tp)):
            return None
        if len(args) != 1:
            return value
        return check_value(value, args[0], name)
    if tp is bool:
        if isinstance(value, (bool, np.bool_)):
            return bool(value)
        raise ConfigError(f"{name}: must be true or false, got {value!r}")
    if tp in (int, float):
        ok_num = isinstance(value, (int, float, np.integer, np.floating))
        if not ok_num or isinstance(value, (bool, np.bool_)):
            raise ConfigError(f"{name}: must be {_type_name(tp)}, got {value!r}")
        v = float(value)
        if not np.isfinite(v):
            raise ConfigError(f"{name}: must be finite, got {value!r}")
        if tp is int:
            if not v.is_integer():
                raise ConfigError(f"{name}: must be an integer, got {value!r}")
            return int(value)
        return v
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{name}: must be a string, got {value!r}")
        return value
    if origin is tuple:
        args = typing.get_args(tp)
        if isinstance(value, (str, bytes, dict)) or not hasattr(value, "__len__"):
            raise ConfigError(f"{name}: must be a list of numbers, got {value!r}")
        items = list(value)
        if len(args) == 2 and args[1] is Ellipsis:
            inner = [args[0]] * len(items)
        else:
            inner = list(args)
            if len(items) != len(inner):
                raise ConfigError(
                    f"{name}: must hold {len(inner)} values, got {len(items)}"
                )
        return tuple(check_value(x, t, name) for x, t in zip(items, inner, strict=True))
    return value


def check_fields(cfg: Any, prefix: str, ranges: dict[str, Range] | None = None) -> None:
    """Type-check (and coerce in place) every field of the frozen dataclass `cfg` by its
    annotation, then check `ranges` (tuple fields: every element). Call it first in
    `__post_init__`; ConfigError "prefix field: problem, got value"."""
    hints = typing.get_type_hints(type(cfg))
    ranges = ranges or {}
    for fld in dataclasses.fields(cfg):
        name = f"{prefix} {fld.name}"
        old = getattr(cfg, fld.name)
        new = check_value(old, hints[fld.name], name)
        rng = ranges.get(fld.name)
        if rng is not None and new is not None:
            vals = new if isinstance(new, tuple) else (new,)
            for v in vals:
                if not rng.contains(v):
                    raise ConfigError(f"{name}: must be {rng.text()}, got {old!r}")
        if new is not old:
            object.__setattr__(cfg, fld.name, new)
