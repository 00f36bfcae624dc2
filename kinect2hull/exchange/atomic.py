"""Atomic writes: single files and whole output sets.

A file is written to a temporary file in the same folder, fsynced, then renamed; a
command's output set (all files of a scan-to-hulls, a replay, a batch frame) is written
into a temporary sibling folder and swapped in by rename (`output_set`). A reader never
sees a half-written file or a mixture of two runs, and a crash leaves the previous
version (or nothing) in place.
"""

from __future__ import annotations

import errno
import json
import os
import secrets
import shutil
import signal
import tempfile
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

_UMASK = os.umask(0)
os.umask(_UMASK)


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.floating):
        return float(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def write_atomic(path: str | Path, writer: Callable[[Path], None]) -> Path:
    """Call `writer(tmp_path)` then rename tmp_path onto `path` atomically."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    os.chmod(tmp_path, 0o666 & ~_UMASK)  # mkstemp makes 0600; give the usual mode
    try:
        writer(tmp_path)
        with open(tmp_path, "rb+") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp_path, path)
    except BaseException:
        tmp_path.unlink(missing_ok=True)
        raise
    return path


def write_bytes_atomic(path: str | Path, data: bytes) -> Path:
    """Write `data` to `path` atomically."""
    return write_atomic(path, lambda p: p.write_bytes(data))


def write_text_atomic(path: str | Path, text: str) -> Path:
    """Write UTF-8 `text` to `path` atomically."""
    return write_bytes_atomic(path, text.encode("utf-8"))


def dumps_json(obj: Any) -> str:
    """Deterministic JSON text (sorted keys, 2-space indent, numpy aware)."""
    return json.dumps(obj, indent=2, sort_keys=True, default=_json_default) + "\n"


def read_json_document(path: str | Path, schema: str | tuple[str, ...]) -> dict:
    """Read a JSON object whose "schema" field must equal `schema` (or one of them);
    DataError naming the file when it is missing, unreadable, not JSON, or of another
    schema."""
    from ..errors import DataError

    path = Path(path)
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise DataError(f"{path}: file not found") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise DataError(f"{path}: not a readable JSON file ({exc})") from None
    accepted = (schema,) if isinstance(schema, str) else tuple(schema)
    if not isinstance(doc, dict) or doc.get("schema") not in accepted:
        got = doc.get("schema") if isinstance(doc, dict) else type(doc).__name__
        want = " or ".join(repr(s) for s in accepted)
        raise DataError(f"{path}: expected schema {want}, got {got!r}")
    return doc


def write_json_atomic(path: str | Path, obj: Any) -> Path:
    """Write `obj` as deterministic JSON to `path` atomically."""
    return write_text_atomic(path, dumps_json(obj))


# --------------------------------------------------------------------------- output sets
SET_MARKER = ".kinect2hull-set.json"
"""Written inside every output set: the top-level entries that belong to the set."""
_TAG = ".k2h-"  # temporary siblings: .<name>.k2h-new-<pid>-<token>, .k2h-old-...
_MAX_CARRY = 2000  # foreign entries carried into a new set; more: refuse (wrong folder?)


def _set_entries(folder: Path) -> set[str] | None:
    """Top-level names of the set held by `folder` (its marker; else the names listed by
    its manifest.json plus the manifest; None when neither says)."""
    for name, key in ((SET_MARKER, "entries"), ("manifest.json", "outputs")):
        try:
            doc = json.loads((folder / name).read_text(encoding="utf-8"))
        except (OSError, ValueError):
            continue
        if isinstance(doc, dict) and isinstance(doc.get(key), list):
            names = {Path(str(p)).parts[0] for p in doc[key] if str(p)}
            return names | {"manifest.json"} if key == "outputs" else names
    return None


def _count_entries(folder: Path, limit: int) -> int:
    """Files and folders under `folder`, counted up to `limit`."""
    n = 0
    for _root, dirs, files in os.walk(folder):
        n += len(dirs) + len(files)
        if n >= limit:
            break
    return n


def _pid_alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:
        return True
    return True


def _recover(out: Path) -> None:
    """Tidy what a killed writer of `out` left: restore a set moved aside while `out`
    is missing, remove temporary folders of writers that are no longer running."""
    try:
        siblings = list(out.parent.glob(f".{out.name}{_TAG}*"))
    except OSError:
        return
    for sib in sorted(siblings):
        parts = sib.name[len(out.name) + len(_TAG) + 1 :].split("-")
        if len(parts) < 3 or not parts[1].isdigit() or _pid_alive(int(parts[1])):
            continue
        if parts[0] == "old" and not out.exists():
            os.rename(sib, out)  # the complete old set, moved aside before the kill
        else:
            shutil.rmtree(sib, ignore_errors=True)


def check_output_dir(out_dir: str | Path) -> Path:
    """Check before any work that `out_dir` can be an output folder: not a file, and
    its nearest existing ancestor is a folder. ConfigError (exit 2) otherwise. Whether
    it is writable is checked by creating something there (`output_set` does)."""
    from ..errors import ConfigError

    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ConfigError(f"{out}: output folder is a file; give a folder path")
    anc = out.absolute().parent
    while not anc.exists():
        anc = anc.parent
    if not anc.is_dir():
        raise ConfigError(f"{out}: cannot create the output folder, {anc} is a file")
    return out


def _unwritable(out: Path, exc: OSError):
    from ..errors import DataError

    why = exc.strerror or type(exc).__name__
    return DataError(f"{out}: output folder not writable ({why}); choose another folder")


def _exchange(a: Path, b: Path) -> bool:
    """Atomically swap two paths (Linux renameat2 RENAME_EXCHANGE); False when the
    platform or file system cannot."""
    import ctypes

    try:
        fn = ctypes.CDLL(None, use_errno=True).renameat2
    except (AttributeError, OSError):
        return False
    at_fdcwd, rename_exchange = -100, 2
    if fn(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), rename_exchange) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.EINVAL, errno.ENOSYS, errno.ENOTSUP, errno.EPERM):
        return False
    raise OSError(err, os.strerror(err), str(b))


def _carry(src: Path, dst: Path) -> None:
    """Hard-link (or copy) a file or folder tree `src` to `dst`."""

    def link(s, d):
        try:
            os.link(s, d)
        except OSError:
            shutil.copy2(s, d)

    if src.is_dir() and not src.is_symlink():
        shutil.copytree(src, dst, symlinks=True, copy_function=link)
    elif src.is_symlink():
        os.symlink(os.readlink(src), dst)
    else:
        link(src, dst)


def _fsync_tree(folder: Path) -> None:
    for root, _dirs, files in os.walk(folder):
        for f in files:
            p = os.path.join(root, f)
            if not os.path.islink(p):
                with open(p, "rb") as fh:
                    os.fsync(fh.fileno())
        fd = os.open(root, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


@contextmanager
def _sigint_deferred():
    """Hold Ctrl-C back while a swap is half done (main thread only)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[int] = []
    old = signal.signal(signal.SIGINT, lambda s, f: caught.append(s))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)
        if caught:
            raise KeyboardInterrupt


def _commit(out: Path, tmp: Path, merge: bool) -> None:
    new = {p.name for p in tmp.iterdir()} - {SET_MARKER}
    owned = set(new)
    if out.is_dir():
        old_set = _set_entries(out)
        for entry in out.iterdir():
            name = entry.name
            if name in new or name == SET_MARKER:
                continue
            if not merge and old_set is not None and name in old_set:
                continue  # a member of the old set: replaced, not mixed in
            if merge and old_set is not None and name in old_set:
                owned.add(name)  # merge: the old set's other members stay members
            _carry(entry, tmp / name)
    write_json_atomic(tmp / SET_MARKER, {"entries": sorted(owned)})
    _fsync_tree(tmp)
    with _sigint_deferred():
        if not out.exists():
            os.rename(tmp, out)
            return
        if not _exchange(tmp, out):
            aside = out.parent / tmp.name.replace(f"{_TAG}new-", f"{_TAG}old-")
            os.rename(out, aside)  # a kill here: _recover puts it back
            try:
                os.rename(tmp, out)
            except OSError:
                os.rename(aside, out)
                raise
            tmp = aside
        shutil.rmtree(tmp, ignore_errors=True)  # the old set


@contextmanager
def output_set(out_dir: str | Path, *, merge: bool = False) -> Iterator[Path]:
    """Write a command's whole output set atomically: `with output_set(out) as tmp:`.

    Checks first (before any work), then yields a fresh temporary folder beside `out`
    (`.<name>.k2h-new-<pid>-<token>`). Write every file of the set into it. When the
    block ends normally the set is swapped in by rename: on Linux one atomic
    `renameat2(RENAME_EXCHANGE)`, elsewhere old set -> aside, new -> `out` (a kill between
    the two renames is repaired by the next writer, which renames the old set back).
    The old set is then removed. So a reader of `out` sees the complete old set or the
    complete new set, never a mixture, whatever the instant of a Ctrl-C or SIGKILL.
    When the block raises (KeyboardInterrupt included) the temporary folder is removed
    and `out` is untouched.

    Membership: the set records its top-level entries in `.kinect2hull-set.json`
    (older folders: the `outputs` of their manifest.json). With `merge=False` (default)
    the new set replaces the old set's members; with `merge=True` (one stage of a
    staged run written into a shared folder) the old members the new set does not
    rewrite are kept. Foreign entries (not in the old set, e.g. the input frame when
    `out` is the frame folder) are always kept, hard-linked into the new folder; more
    than 2000 files under `out` is refused as a likely wrong folder, and so is a folder
    holding the current directory (`-o .`). A symlinked `out` is resolved: the folder
    it points to is swapped, the link stays.

    Errors (one line, before any work): `out` is a file or under a file -> ConfigError
    (exit 2); `out` cannot be written (read-only, permission) -> DataError (exit 1).
    """
    from ..errors import ConfigError

    shown = check_output_dir(out_dir)
    # swap the folder a symlink points to, not the link; "." -> its real name
    out = Path(os.path.realpath(shown))
    cwd = Path(os.path.realpath(os.getcwd()))
    if out == cwd or out in cwd.parents:
        raise ConfigError(
            f"{shown}: the output folder holds the current folder; give a subfolder "
            "(e.g. -o out)"
        )
    _recover(out)
    if out.is_dir():
        try:
            n = _count_entries(out, _MAX_CARRY + 1)
        except OSError as exc:
            raise _unwritable(shown, exc) from None
        if n > _MAX_CARRY:
            raise ConfigError(
                f"{shown}: holds more than {_MAX_CARRY} files; give a new or empty "
                "output folder"
            )
        if not os.access(out, os.W_OK):
            raise _unwritable(shown, PermissionError(errno.EACCES, "permission denied"))
    parent = out.parent
    tmp = parent / f".{out.name}{_TAG}new-{os.getpid()}-{secrets.token_hex(4)}"
    try:
        parent.mkdir(parents=True, exist_ok=True)
        tmp.mkdir()
    except OSError as exc:
        raise _unwritable(shown, exc) from None
    try:
        yield tmp
        _commit(out, tmp, merge)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
