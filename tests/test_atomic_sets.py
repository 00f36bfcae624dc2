"""exchange.atomic.output_set: a reader sees the complete old set or the complete new
set, whatever step of the swap fails; failures leave the old set untouched and no
temporary folder; output folders are checked before any work."""

from __future__ import annotations

import json
import os
import signal
import subprocess
from pathlib import Path

import pytest

from kinect2hull.errors import ConfigError, DataError
from kinect2hull.exchange import atomic
from kinect2hull.exchange.atomic import SET_MARKER, output_set, write_json_atomic


def _write_set(out: Path, files: dict[str, str], merge: bool = False) -> None:
    with output_set(out, merge=merge) as tmp:
        for name, text in files.items():
            (tmp / name).parent.mkdir(parents=True, exist_ok=True)
            (tmp / name).write_text(text)


def _content(out: Path) -> dict[str, str]:
    return {
        str(p.relative_to(out)): p.read_text()
        for p in sorted(out.rglob("*"))
        if p.is_file() and p.name != SET_MARKER
    }


def _temps(out: Path) -> list[Path]:
    return list(out.parent.glob(f".{out.name}.k2h-*"))


OLD = {"hulls.json": "old", "manifest.json": "old", "replay/a.csv": "old"}
NEW = {"hulls.json": "new", "manifest.json": "new"}


def test_new_set_replaces_every_member_of_the_old_one(tmp_path):
    out = tmp_path / "out"
    _write_set(out, OLD)
    (out / "notes.txt").write_text("mine")  # not written by kinect2hull: kept
    _write_set(out, NEW)
    assert _content(out) == {**NEW, "notes.txt": "mine"}  # old replay/ gone: not mixed
    marker = json.loads((out / SET_MARKER).read_text())
    assert marker["entries"] == ["hulls.json", "manifest.json"]
    assert not _temps(out)


def test_merge_adds_a_stage_to_the_set_already_there(tmp_path):
    out = tmp_path / "out"
    _write_set(out, {"cloud.npz": "ingest", "manifest.json": "ingest"}, merge=True)
    _write_set(out, {"objects.npz": "filter", "manifest.json": "filter"}, merge=True)
    assert _content(out) == {
        "cloud.npz": "ingest",
        "objects.npz": "filter",
        "manifest.json": "filter",
    }


def test_legacy_folder_members_come_from_its_manifest(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "hulls.json").write_text("old")
    (out / "preview.png").write_text("old")
    (out / "depth.png").write_text("input")  # not listed by the manifest: foreign
    write_json_atomic(out / "manifest.json", {"outputs": ["hulls.json", "preview.png"]})
    _write_set(out, NEW)
    assert _content(out) == {**NEW, "depth.png": "input"}


@pytest.mark.parametrize("exc", [RuntimeError, KeyboardInterrupt])
def test_failure_in_the_work_leaves_the_old_set_and_no_temp_folder(tmp_path, exc):
    out = tmp_path / "out"
    _write_set(out, OLD)
    with pytest.raises(exc):
        with output_set(out) as tmp:
            (tmp / "hulls.json").write_text("half")
            raise exc("stop")
    assert _content(out) == OLD
    assert not _temps(out)


def test_first_set_failing_leaves_no_folder(tmp_path):
    out = tmp_path / "new" / "out"
    with pytest.raises(KeyboardInterrupt):
        with output_set(out) as tmp:
            (tmp / "hulls.json").write_text("half")
            raise KeyboardInterrupt
    assert not out.exists() and not _temps(out)


_STEPS = ["marker", "fsync", "exchange", "rename_aside", "rename_in", "rmtree"]


@pytest.mark.parametrize("step", _STEPS)
def test_crash_at_each_step_of_the_swap(tmp_path, monkeypatch, step):
    """An exception at any step of the commit: `out` holds the old or the new set,
    exactly; the next writer tidies whatever is left beside it."""
    out = tmp_path / "out"
    _write_set(out, OLD)
    real_rename = os.rename
    renames = []

    def boom(*a, **k):
        raise OSError("injected")

    if step == "marker":
        monkeypatch.setattr(atomic, "write_json_atomic", boom)
    elif step == "fsync":
        monkeypatch.setattr(atomic, "_fsync_tree", boom)
    elif step == "exchange":
        monkeypatch.setattr(atomic, "_exchange", boom)
    elif step in ("rename_aside", "rename_in"):
        monkeypatch.setattr(atomic, "_exchange", lambda a, b: False)
        nth = 0 if step == "rename_aside" else 1

        def rename(a, b):
            renames.append((a, b))
            if len(renames) - 1 == nth:
                raise OSError("injected")
            return real_rename(a, b)

        monkeypatch.setattr(atomic.os, "rename", rename)
    elif step == "rmtree":
        real = atomic.shutil.rmtree
        calls = []

        def rmtree(p, *a, **k):
            calls.append(p)
            if len(calls) == 1:
                raise KeyboardInterrupt  # right after the swap
            return real(p, *a, **k)

        monkeypatch.setattr(atomic.shutil, "rmtree", rmtree)
    with pytest.raises((OSError, KeyboardInterrupt)):
        _write_set(out, NEW)
    monkeypatch.undo()
    got = _content(out)
    assert got in (OLD, NEW), (step, got)
    assert got == (NEW if step == "rmtree" else OLD)
    _write_set(out, NEW)  # the next run works and leaves nothing beside the folder
    assert _content(out) == NEW and not _temps(out)


def _dead_pid() -> int:
    p = subprocess.Popen(["true"])
    p.wait()
    return p.pid


def test_kill_between_the_two_renames_is_repaired_by_the_next_writer(tmp_path):
    """Without renameat2 the swap is two renames; a SIGKILL between them leaves the old
    set aside and no `out`: the next writer (or reader through output_set) puts it
    back before anything else."""
    out = tmp_path / "out"
    _write_set(out, OLD)
    pid = _dead_pid()
    os.rename(out, tmp_path / f".out.k2h-old-{pid}-abcd")
    (tmp_path / f".out.k2h-new-{pid}-abcd").mkdir()  # the dead writer's new set
    atomic._recover(out)
    assert _content(out) == OLD and not _temps(out)


def test_temp_folders_of_live_writers_are_left_alone(tmp_path):
    out = tmp_path / "out"
    _write_set(out, OLD)
    live = tmp_path / f".out.k2h-new-{os.getppid()}-beef"
    live.mkdir()
    _write_set(out, NEW)
    assert live.is_dir()


def test_sigint_during_the_swap_is_held_until_it_is_complete(tmp_path, monkeypatch):
    out = tmp_path / "out"
    _write_set(out, OLD)
    real = atomic._exchange

    def exchange(a, b):
        os.kill(os.getpid(), signal.SIGINT)  # Ctrl-C arrives mid-swap
        return real(a, b)

    monkeypatch.setattr(atomic, "_exchange", exchange)
    with pytest.raises(KeyboardInterrupt):
        _write_set(out, NEW)
    assert _content(out) == NEW and not _temps(out)


def test_output_folder_that_is_a_file_is_refused_before_the_work(tmp_path):
    f = tmp_path / "f"
    f.write_text("x")
    ran = []
    for target in (f, f / "sub"):
        with pytest.raises(ConfigError, match="is a file"):
            with output_set(target):
                ran.append(1)
    assert not ran and f.read_text() == "x"


def test_unwritable_output_folder_is_a_data_error_before_the_work():
    ran = []
    with pytest.raises(DataError, match="not writable"):
        with output_set("/sys/k2h-test-out"):
            ran.append(1)
    assert not ran


def test_a_folder_with_thousands_of_entries_is_refused(tmp_path, monkeypatch):
    monkeypatch.setattr(atomic, "_MAX_CARRY", 5)
    out = tmp_path / "home"
    out.mkdir()
    for i in range(6):
        (out / f"f{i}").write_text("")
    with pytest.raises(ConfigError, match="new or empty output folder"):
        with output_set(out):
            pass


def test_the_current_folder_is_refused_as_output(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for target in (".", tmp_path, tmp_path.parent):
        with pytest.raises(ConfigError, match="holds the current folder"):
            with output_set(target):
                pass


def test_a_symlinked_output_folder_keeps_its_link(tmp_path):
    real = tmp_path / "real"
    _write_set(real, OLD)
    link = tmp_path / "link"
    link.symlink_to(real, target_is_directory=True)
    _write_set(link, NEW)
    assert link.is_symlink() and _content(real) == NEW
