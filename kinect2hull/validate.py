"""`check_*` helpers: coerce user-facing inputs and raise ValueError naming the value."""

from __future__ import annotations

from typing import Any

import numpy as np

from .errors import ConfigError, DataError


def check_points(
    points: Any, name: str = "points", allow_empty: bool = False
) -> np.ndarray:
    """Return `points` as a C-contiguous (n, 3) float64 array of finite values.

    Raises DataError naming `name` and the actual shape when it is not (n, 3), holds
    NaN/inf, or is empty (unless `allow_empty`).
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
    return arr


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
    return vals
