"""Query points for `kinect2hull check --points FILE`: .npy, .csv/.txt or .ply.

- `.npy`: an (n, 3) float array (no pickles).
- `.csv` / `.txt`: one point per line, "x,y,z" (commas and/or whitespace separate);
  blank lines and lines starting with '#' are ignored; a first line without any
  numeric token (a header such as "x,y,z") is skipped; NaN/inf are errors naming the
  line.
- `.ply`: the vertices of a point cloud (read by `exchange.clouds.read_cloud`).

Coordinates are metres in the hulls' frame ("world").
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import DataError
from ..validate import check_points

SUFFIXES = (".npy", ".csv", ".txt", ".ply")


def _is_number(tok: str) -> bool:
    try:
        float(tok)
    except ValueError:
        return False
    return True


def _read_text(path: Path) -> np.ndarray:
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise DataError(f"{path}: not a readable text file ({exc})") from None
    rows = []
    header_seen = False
    for number, raw in enumerate(lines, start=1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        parts = line.replace(",", " ").split()
        try:
            vals = [float(p) for p in parts]
        except ValueError:
            if not rows and not header_seen and not any(map(_is_number, parts)):
                # a header line such as "x,y,z" (no numeric token: "1,2,x" is a typo)
                header_seen = True
                continue
            raise DataError(
                f"{path}:{number}: expected 3 numbers, got {line!r}"
            ) from None
        if len(vals) != 3:
            raise DataError(f"{path}:{number}: expected 3 numbers, got {len(vals)}")
        if not all(np.isfinite(vals)):
            raise DataError(f"{path}:{number}: holds NaN or inf ({line!r})")
        rows.append(vals)
    return np.array(rows, dtype=np.float64).reshape(-1, 3)


def read_points(path: str | Path) -> np.ndarray:
    """(n, 3) float64 points from `path`; DataError naming the file on any problem."""
    path = Path(path)
    if not path.is_file():
        raise DataError(f"{path}: points file not found")
    suffix = path.suffix.lower()
    if suffix == ".npy":
        try:
            arr = np.load(path, allow_pickle=False)
        except (OSError, ValueError, EOFError) as exc:
            raise DataError(f"{path}: not a readable .npy array ({exc})") from None
        if arr.dtype.kind not in "iuf":
            raise DataError(f"{path}: expected a numeric array, got dtype {arr.dtype}")
    elif suffix in (".csv", ".txt"):
        arr = _read_text(path)
    elif suffix == ".ply":
        from .clouds import read_cloud

        arr = read_cloud(path).points
    else:
        raise DataError(
            f"{path}: unsupported points format {suffix!r} (use {', '.join(SUFFIXES)})"
        )
    return check_points(arr, name=str(path))
