"""Own PLY and PCD readers (ascii and binary), so every fault names the file and line.

Open3D's ASCII readers stop at the first bad token without an error, leaving that row
and every later one at (0, 0, 0); a cloud that feeds a robot controller cannot afford
that. These readers check every token (numeric, finite, right count per row), the
element/point counts against the header, and binary sizes against the data, and
return (points, colours). LZF-compressed PCD (`binary_compressed`) stays with Open3D
after its sizes are checked here (see `clouds.read_cloud`).

Rules (documented in the README): ASCII rows must hold exactly one token per
property/field component; every token must parse as a number; x, y, z must be finite,
except NaN in an *organised* PCD (PCL's marker of an invalid pixel); inf is never
valid; a file holding fewer rows (or bytes) than its header promises is truncated; a
binary file holding more bytes than its elements is refused too (a wrong header).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import DataError

_PLY_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}  # fmt: skip

_MAX_HEADER_LINES = 512


def _fail(path: Path, line: int | None, msg: str) -> DataError:
    return DataError(f"{path}:{line}: {msg}" if line else f"{path}: {msg}")


def _parse_float(tok: str, path: Path, line: int, what: str) -> float:
    try:
        return float(tok)
    except ValueError:
        raise _fail(path, line, f"{what}: {tok!r} is not a number") from None


def _ascii_rows(
    path: Path,
    lines: list[bytes],
    numbers: list[int],
    n_rows: int,
    n_cols: int,
    what: str,
) -> np.ndarray:
    """(n_rows, n_cols) float64 of ASCII rows; DataError naming the line otherwise.

    Fast path: numpy parses all rows at once; on any failure the rows are re-read one
    by one to name the first bad line and token."""
    if len(lines) < n_rows:
        raise _fail(
            path,
            (numbers[-1] + 1) if numbers else None,
            f"file ends after {len(lines)} of {n_rows} {what} rows (truncated)",
        )
    rows = lines[:n_rows]
    try:
        arr = np.array(b" ".join(rows).split(), dtype=np.float64)
        if arr.size == n_rows * n_cols and all(len(r.split()) == n_cols for r in rows):
            return arr.reshape(n_rows, n_cols)
    except ValueError:
        pass
    for i, raw in enumerate(rows):
        toks = raw.decode("ascii", errors="replace").split()
        if len(toks) != n_cols:
            raise _fail(
                path,
                numbers[i],
                f"{what} row {i} has {len(toks)} values, the header declares {n_cols}",
            )
        for tok in toks:
            _parse_float(tok, path, numbers[i], f"{what} row {i}")
    raise _fail(path, None, f"could not parse the {what} rows")  # pragma: no cover


def _no_extra_rows(path: Path, body: list[bytes], numbers: list[int], n: int) -> None:
    if len(body) > n:
        raise _fail(
            path,
            numbers[n],
            f"{len(body)} data rows, but the header declares {n} (wrong count?)",
        )


def _nonfinite(
    path: Path, xyz: np.ndarray, numbers: list[int] | None, what: str, allow_nan: bool
) -> None:
    bad = ~np.isfinite(xyz)
    if allow_nan:
        bad &= ~np.isnan(xyz)
    rows = np.flatnonzero(bad.any(axis=1))
    if len(rows):
        i = int(rows[0])
        val = xyz[i][bad[i]][0]
        where = numbers[i] if numbers is not None else None
        raise _fail(
            path,
            where,
            f"{what} {i} holds NaN or inf ({val}); {len(rows)} such row(s) in all",
        )


def _body_lines(data: bytes, start: int, n_header: int) -> tuple[list[bytes], list[int]]:
    """Non-blank lines after the header and their 1-based line numbers in the file."""
    lines = data[start:].split(b"\n")
    keep = [i for i, b in enumerate(lines) if b.strip()]
    return [lines[i] for i in keep], [n_header + 1 + i for i in keep]


def _split_header(path: Path, data: bytes, end_token: bytes) -> tuple[list[str], int]:
    """Header lines (decoded) up to and including the one starting with `end_token`,
    and the byte offset where the data starts."""
    pos, lines = 0, []
    for _ in range(_MAX_HEADER_LINES):
        nl = data.find(b"\n", pos)
        if nl < 0:
            raise _fail(path, None, f"header has no {end_token.decode()} line")
        line = data[pos:nl].decode("ascii", errors="replace").strip()
        lines.append(line)
        pos = nl + 1
        if line.split()[:1] and line.split()[0].upper() == end_token.decode().upper():
            return lines, pos
    raise _fail(path, None, f"header has no {end_token.decode()} line")


# ---------------------------------------------------------------- PLY


def read_ply(path: Path) -> tuple[np.ndarray, np.ndarray | None]:
    """(n, 3) float64 points and (n, 3) uint8 colours (or None) of a PLY file."""
    data = path.read_bytes()
    if not data.startswith(b"ply"):
        raise _fail(path, 1, "not a PLY file (first line is not 'ply')")
    header, start = _split_header(path, data, b"end_header")
    fmt = None
    elements: list[tuple[str, int, list[tuple[str, str, str | None]]]] = []
    for number, line in enumerate(header[1:-1], start=2):
        tok = line.split()
        if not tok or tok[0] in ("comment", "obj_info"):
            continue
        if tok[0] == "format" and len(tok) >= 2:
            fmt = tok[1]
        elif tok[0] == "element" and len(tok) == 3:
            try:
                count = int(tok[2])
            except ValueError:
                msg = f"element count {tok[2]!r} is not an integer"
                raise _fail(path, number, msg) from None
            if count < 0:
                raise _fail(path, number, f"element count {count} is negative")
            elements.append((tok[1], count, []))
        elif tok[0] == "property" and elements:
            if len(tok) == 5 and tok[1] == "list":
                if tok[2] not in _PLY_TYPES or tok[3] not in _PLY_TYPES:
                    raise _fail(path, number, f"unknown property type in {line!r}")
                elements[-1][2].append((tok[4], tok[3], tok[2]))
            elif len(tok) == 3 and tok[1] in _PLY_TYPES:
                elements[-1][2].append((tok[2], tok[1], None))
            else:
                raise _fail(path, number, f"malformed property line {line!r}")
        else:
            raise _fail(path, number, f"unexpected header line {line!r}")
    if fmt not in ("ascii", "binary_little_endian", "binary_big_endian"):
        raise _fail(path, 2, f"unsupported PLY format {fmt!r}")
    names = [e[0] for e in elements]
    if "vertex" not in names:
        raise _fail(path, None, "PLY has no vertex element")
    vi = names.index("vertex")
    props = elements[vi][2]
    pnames = [p[0] for p in props]
    if not {"x", "y", "z"} <= set(pnames):
        have = " ".join(pnames)
        raise _fail(path, None, f"PLY vertex has no x y z (properties: {have})")
    if any(p[2] is not None for p in props):
        raise _fail(path, None, "PLY vertex element has list properties (unsupported)")
    n = elements[vi][1]
    if fmt == "ascii":
        body, first = _body_lines(data, start, len(header))
        for _name, count, _p in elements[:vi]:  # skip earlier elements (one row each)
            body, first = body[count:], first[count:]
        _no_extra_rows(path, body, first, sum(e[1] for e in elements[vi:]))
        rows = _ascii_rows(path, body, first, n, len(props), "vertex")
        cols = {p[0]: rows[:, k] for k, p in enumerate(props)}
        xyz = np.stack([cols["x"], cols["y"], cols["z"]], axis=1)
        _nonfinite(path, xyz, first, "vertex", allow_nan=False)
    else:
        end = "<" if fmt == "binary_little_endian" else ">"
        offset = start
        for name, count, eprops in elements[:vi]:
            offset = _skip_binary(path, data, offset, name, count, eprops, end)
        dtype = np.dtype([(p[0], end + _PLY_TYPES[p[1]]) for p in props])
        need = n * dtype.itemsize
        have = len(data) - offset
        if have < need:
            raise _fail(
                path,
                None,
                f"binary vertex data holds {have} bytes, the header promises {n} "
                f"vertices = {need} bytes (truncated)",
            )
        later_fixed = all(all(p[2] is None for p in e[2]) for e in elements[vi + 1 :])
        total = need + sum(
            c * np.dtype([(p[0], end + _PLY_TYPES[p[1]]) for p in ps]).itemsize
            for _nm, c, ps in elements[vi + 1 :]
        )
        if later_fixed and have != total:
            raise _fail(
                path,
                None,
                f"binary data holds {have} bytes after the header, the elements "
                f"declared take {total} (wrong counts or truncated)",
            )
        rec = np.frombuffer(data, dtype=dtype, count=n, offset=offset)
        cols = {p[0]: rec[p[0]].astype(np.float64) for p in props}
        xyz = np.stack([cols["x"], cols["y"], cols["z"]], axis=1)
        _nonfinite(path, xyz, None, "vertex", allow_nan=False)
    colors = None
    if {"red", "green", "blue"} <= set(pnames):
        types = {p[0]: p[1] for p in props}
        rgb = np.stack([cols["red"], cols["green"], cols["blue"]], axis=1)
        if _PLY_TYPES[types["red"]].startswith("f"):
            rgb = rgb * 255.0
        elif _PLY_TYPES[types["red"]] == "u2":
            rgb = rgb / 257.0
        colors = np.clip(np.nan_to_num(rgb) + 0.5, 0, 255).astype(np.uint8)
    return xyz, colors


def _skip_binary(path, data, offset, name, count, props, end) -> int:
    """Byte offset after a binary element (walks list properties item by item)."""
    if all(p[2] is None for p in props):
        size = np.dtype([(p[0], end + _PLY_TYPES[p[1]]) for p in props]).itemsize
        return offset + count * size
    for _ in range(count):
        for _pname, ptype, ltype in props:
            if ltype is None:
                offset += np.dtype(_PLY_TYPES[ptype]).itemsize
                continue
            lt = np.dtype(end + _PLY_TYPES[ltype])
            if offset + lt.itemsize > len(data):
                raise _fail(path, None, f"binary {name} element is truncated")
            k = int(np.frombuffer(data, lt, 1, offset)[0])
            offset += lt.itemsize + k * np.dtype(_PLY_TYPES[ptype]).itemsize
    return offset


# ---------------------------------------------------------------- PCD

_PCD_TYPES = {("F", 4): "f4", ("F", 8): "f8", ("U", 1): "u1", ("U", 2): "u2",
              ("U", 4): "u4", ("U", 8): "u8", ("I", 1): "i1", ("I", 2): "i2",
              ("I", 4): "i4", ("I", 8): "i8"}  # fmt: skip


def pcd_layout(path: Path, head: dict[str, list[str]]) -> tuple[list[str], np.dtype, int]:
    """(field names, record dtype with one column per component, POINTS) of a PCD
    header; DataError naming the problem."""
    fields = head["FIELDS"]
    sizes = head.get("SIZE", ["4"] * len(fields))
    types = head.get("TYPE", ["F"] * len(fields))
    counts = head.get("COUNT", ["1"] * len(fields))
    if not len(fields) == len(sizes) == len(types) == len(counts):
        raise _fail(path, None, "PCD FIELDS/SIZE/TYPE/COUNT have different lengths")
    cols: list[tuple[str, str]] = []
    seen: set[str] = set()
    for f, s, t, c in zip(fields, sizes, types, counts, strict=True):
        try:
            key, cnt = (t.upper(), int(s)), int(c)
        except ValueError:
            msg = f"PCD SIZE/COUNT of field {f} are not integers"
            raise _fail(path, None, msg) from None
        if key not in _PCD_TYPES or cnt < 1:
            raise _fail(path, None, f"PCD field {f}: unsupported TYPE/SIZE {t} {s}")
        for k in range(cnt):
            name = f if cnt == 1 else f"{f}_{k}"
            while name in seen:  # PCL pads with repeated "_" fields
                name += "_"
            seen.add(name)
            cols.append((name, "<" + _PCD_TYPES[key]))
    return [c[0] for c in cols], np.dtype(cols), int(head["POINTS"][0])


def read_pcd_data(
    path: Path, head: dict[str, list[str]], organised: bool
) -> tuple[np.ndarray, np.ndarray | None]:
    """Points and colours of an ascii or binary PCD (header already checked)."""
    names, dtype, n = pcd_layout(path, head)
    data = path.read_bytes()
    header, start = _split_header(path, data, b"DATA")
    kind = head["DATA"][0].lower()
    if kind == "ascii":
        body, first = _body_lines(data, start, len(header))
        _no_extra_rows(path, body, first, n)
        rows = _ascii_rows(path, body, first, n, len(names), "point")
        cols = {nm: rows[:, k] for k, nm in enumerate(names)}
    else:
        have, need = len(data) - start, n * dtype.itemsize
        if have != need:
            raise _fail(
                path,
                None,
                f"binary data holds {have} bytes, POINTS {n} x {dtype.itemsize}-byte "
                f"records need {need}" + (" (truncated)" if have < need else ""),
            )
        rec = np.frombuffer(data, dtype=dtype, count=n, offset=start)
        cols = {nm: rec[nm] for nm in names}
        first = None
    xyz = np.stack([np.asarray(cols[k], np.float64) for k in ("x", "y", "z")], axis=1)
    _nonfinite(path, xyz, first, "point", allow_nan=organised)
    if not organised and np.isnan(xyz).any():
        _nonfinite(path, xyz, first, "point", allow_nan=False)
    colors = None
    for cname in ("rgb", "rgba"):
        if cname in cols:
            raw = np.asarray(cols[cname])
            declared = dtype.fields[cname][0].kind  # ascii rows are all float64
            packed = (
                raw.astype(np.float32).view(np.uint32)
                if declared == "f"
                else np.nan_to_num(raw).astype(np.uint64).astype(np.uint32)
            )
            colors = np.stack(
                [(packed >> 16) & 255, (packed >> 8) & 255, packed & 255], axis=1
            ).astype(np.uint8)
            break
    return xyz, colors
