"""SIGINT and SIGKILL at seeded random instants during `scan-to-hulls` and a `batch`
rerun (subprocesses, through bench/interrupt.py): every output folder afterwards is
the complete old set or the complete new set, SIGINT exits 130 (or 0 when the run had
finished) without a traceback. The bench runs >= 20 instants per target; this test a
few, biased to the end of the run where the files are written and swapped."""

from __future__ import annotations

import importlib.util
import random
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _bench():
    spec = importlib.util.spec_from_file_location(
        "interrupt", ROOT / "bench" / "interrupt.py"
    )
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.slow
@pytest.mark.parametrize("target", ["scan-to-hulls", "batch"])
def test_interrupted_runs_leave_the_old_or_the_new_set(tmp_path, target):
    bench = _bench()
    t = bench.TARGETS[target](tmp_path, **({"frames": 2} if target == "batch" else {}))
    res = bench.run_target(t, trials=1, rng=random.Random(16), warm=False)
    assert res["trials"] == 2
    assert res["sets_differing_old_new"] >= 1  # the check can tell old from new
    assert res["mixed_sets"] == 0, res["mixed_examples"]
    assert res["bad_exit"] == 0 and res["tracebacks"] == 0, res
    assert res["old_sets"] + res["new_sets"] + res["absent_sets"] == res["sets_checked"]


def test_fingerprints_tell_a_mixed_set_apart(tmp_path):
    """The checker itself: a folder with one file of the new set among the old ones is
    neither old nor new; wall-clock fields do not count."""
    bench = _bench()
    old, new = tmp_path / "old", tmp_path / "new"
    for d, tag in ((old, "a"), (new, "b")):
        d.mkdir()
        (d / "hulls.json").write_text(f'{{"hulls": [], "tag": "{tag}"}}')
        (d / "manifest.json").write_text(f'{{"tag": "{tag}", "seconds": {len(tag)}}}')
    mixed = tmp_path / "mixed"
    mixed.mkdir()
    (mixed / "hulls.json").write_text((new / "hulls.json").read_text())
    (mixed / "manifest.json").write_text('{"tag": "a", "seconds": 99}')
    fp = bench.folder_print
    assert fp(mixed) not in (fp(old), fp(new))
    (mixed / "hulls.json").write_text((old / "hulls.json").read_text())
    assert fp(mixed) == fp(old)  # only the timing differs


def test_killed_first_batch_leaves_no_frame_folder_or_a_complete_one(tmp_path):
    """Issue 16: an interrupted first batch left frame folders without hulls.json."""
    import os
    import shutil
    import signal
    import subprocess
    import sys
    import time

    seq = tmp_path / "seq"
    for f in sorted((ROOT / "data" / "sample_scans" / "box_bottle_seq").glob("frame_*"))[
        :3
    ]:
        shutil.copytree(f, seq / f.name)
    out = tmp_path / "out"
    env = dict(os.environ, OMP_NUM_THREADS="1")
    proc = subprocess.Popen(
        [sys.executable, "-m", "kinect2hull", "-q", "batch", str(seq), "-o", str(out)],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    deadline = time.time() + 120
    frames = out / "frames"
    while time.time() < deadline and proc.poll() is None:
        if frames.is_dir() and any(not p.name.startswith(".") for p in frames.iterdir()):
            break
        time.sleep(0.02)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    done = [p for p in frames.iterdir() if not p.name.startswith(".")]
    assert 1 <= len(done) <= 3
    for fdir in done:
        names = {p.name for p in fdir.iterdir()}
        assert {"hulls.json", "frame_hulls.json", "manifest.json"} <= names, names
