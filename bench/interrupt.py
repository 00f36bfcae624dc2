"""Interruption benchmark: SIGINT and SIGKILL at random instants during commands that
rewrite an existing output set; afterwards every output folder must hold the complete
old set or the complete new set.

    .venv/bin/python bench/interrupt.py --json [--trials 20] [--seed 0]
        [--targets scan-to-hulls,batch] (add replay: 20-45 s per run)

Per target: run the command once with config A (the old set) and once with config B
into a scratch folder (the new set), fingerprint both, then per trial restore the old
set, start the config-B command as a subprocess, send the signal at a seeded random
instant (half uniform over the whole run, half over its last 30 %, where the files are
written and swapped), and fingerprint what a reader sees. Fingerprints hash every file
of a folder; JSON files without their wall-clock fields (seconds, wall_s, timings,
versions), and a batch frame's hulls.json with frame-local ids (written before the
batch's final id pass) is compared by geometry. A batch output has one set per frame
folder plus summary.json.

Prints {"interrupt_trials", "mixed_sets", "per_target": {...}} (JSON with --json).
`mixed_sets` counts folders that were neither the old nor the new complete set.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SAMPLES = ROOT / "data" / "sample_scans"
_CLOCK_KEYS = {"seconds", "wall_s", "timings_s", "runtime_s", "versions", "elapsed_s"}


# ------------------------------------------------------------------ fingerprints
def _clock(key: str) -> bool:
    return key in _CLOCK_KEYS or key.startswith("wall")  # replay's wall_time_s


def _strip(obj):
    if isinstance(obj, dict):
        return {k: _strip(v) for k, v in obj.items() if not _clock(k)}
    if isinstance(obj, list):
        return [_strip(v) for v in obj]
    return obj


def _hulls_by_geometry(doc: dict) -> dict:
    """hulls.json without its ids (frame-local before the batch's id pass, tracked
    after): the same hulls compare equal."""
    doc = {k: v for k, v in doc.items() if k not in ("ids",)}
    hulls = []
    for h in doc.get("hulls", []):
        h = dict(h)
        meta = dict(h.get("meta", {}))
        h["id"] = meta.pop("frame_id", h.get("id"))
        h.pop("object", None)
        h["meta"] = meta
        hulls.append(h)
    doc["hulls"] = sorted(hulls, key=lambda h: str(h["id"]))
    return doc


def file_print(path: Path, by_geometry: bool = False) -> str:
    data = path.read_bytes()
    if path.suffix == ".json":
        try:
            doc = json.loads(data)
        except ValueError:
            return "bad-json:" + hashlib.sha256(data).hexdigest()
        if by_geometry and path.name == "hulls.json":
            doc = _hulls_by_geometry(doc)
        data = json.dumps(_strip(doc), sort_keys=True).encode()
    return hashlib.sha256(data).hexdigest()


def folder_print(folder: Path, by_geometry: bool = False) -> dict[str, str] | None:
    """{relative path: fingerprint} of every file under `folder`; None if absent."""
    if not folder.is_dir():
        return None
    out = {}
    for p in sorted(folder.rglob("*")):
        if p.is_file():
            out[str(p.relative_to(folder))] = file_print(p, by_geometry)
    return out


# ------------------------------------------------------------------ targets
class Target:
    """A command rewriting the output set(s) under `out`."""

    name = ""

    def __init__(self, work: Path) -> None:
        self.work = work

    def argv_old(self, out: Path) -> list[str]:
        raise NotImplementedError

    def argv_new(self, out: Path) -> list[str]:
        raise NotImplementedError

    def sets(self, out: Path) -> dict[str, dict | None]:
        """{set name: folder print} of every output set under `out`."""
        return {".": folder_print(out)}


class ScanTarget(Target):
    name = "scan-to-hulls"

    def argv_old(self, out):
        return ["scan-to-hulls", str(SAMPLES / "box_bottle"), "-o", str(out)]

    def argv_new(self, out):
        return self.argv_old(out) + ["--seed", "3"]


class BatchTarget(Target):
    name = "batch"

    def __init__(self, work: Path, frames: int = 3) -> None:
        super().__init__(work)
        self.seq = work / "seq"
        if not self.seq.exists():
            for f in sorted((SAMPLES / "box_bottle_seq").glob("frame_*"))[:frames]:
                shutil.copytree(f, self.seq / f.name)

    def argv_old(self, out):
        return ["batch", str(self.seq), "-o", str(out)]

    def argv_new(self, out):
        return self.argv_old(out) + ["--seed", "3"]

    def sets(self, out):
        res: dict[str, dict | None] = {}
        frames = out / "frames"
        names = sorted(p.name for p in frames.iterdir()) if frames.is_dir() else []
        for name in names:
            if not name.startswith("."):
                res[f"frames/{name}"] = folder_print(frames / name, by_geometry=True)
        summary = out / "summary.json"
        res["summary.json"] = (
            {"summary.json": file_print(summary)} if summary.exists() else None
        )
        return res


class ReplayTarget(Target):
    name = "replay"

    def argv_old(self, out):
        hulls = self.work / "replay_hulls" / "hulls.json"
        if not hulls.exists():
            _run(["scan-to-hulls", str(SAMPLES / "box_bottle"), "-o", str(hulls.parent)])
        return ["replay", str(hulls), "--demo", "box-bottle", "-o", str(out)]

    def argv_new(self, out):
        return self.argv_old(out) + ["--seed", "1"]


TARGETS = {"scan-to-hulls": ScanTarget, "batch": BatchTarget, "replay": ReplayTarget}


# ------------------------------------------------------------------ trials
_CODE: Path | None = None  # a frozen copy of the package the subprocesses run


def freeze_code(work: Path) -> Path:
    """Copy the package into `work` and run every subprocess on that copy: other people
    editing the working tree during a long run would otherwise change the "new" output
    between the reference run and the trials (seen as mixed sets)."""
    global _CODE
    dst = work / "code"
    shutil.rmtree(dst, ignore_errors=True)
    shutil.copytree(
        ROOT / "kinect2hull",
        dst / "kinect2hull",
        ignore=shutil.ignore_patterns("__pycache__"),
    )
    _CODE = dst
    return dst


def _env() -> dict:
    env = dict(os.environ, OMP_NUM_THREADS="1", KINECT2HULL_PROGRESS="never")
    if _CODE is not None:  # PYTHONPATH comes before the editable install's finder
        env["PYTHONPATH"] = os.pathsep.join([str(_CODE), env.get("PYTHONPATH", "")])
    return env


def _cwd() -> str | None:
    """Not the repository (`python -m` puts the current folder first on sys.path)."""
    return str(_CODE) if _CODE is not None else None


def _cmd(argv: list[str]) -> list[str]:
    return [sys.executable, "-m", "kinect2hull", "-q", *argv]


def _run(argv: list[str]) -> float:
    t0 = time.perf_counter()
    r = subprocess.run(_cmd(argv), env=_env(), cwd=_cwd(), capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"{' '.join(argv)} failed: {r.stderr.strip()[-400:]}")
    return time.perf_counter() - t0


def _clear(out: Path) -> None:
    shutil.rmtree(out, ignore_errors=True)
    for sib in out.parent.glob(f".{out.name}.k2h-*"):
        shutil.rmtree(sib, ignore_errors=True)


def _temp_folders(out: Path) -> int:
    n = len(list(out.parent.glob(f".{out.name}.k2h-*")))
    frames = out / "frames"
    if frames.is_dir():
        n += len([p for p in frames.iterdir() if ".k2h-" in p.name])
    return n


def _classify(got, old, new) -> dict[str, str]:
    """Per file of a mixed set: from the old set, the new set, or neither."""
    out = {}
    for f in sorted(set(got or {}) | set(old or {}) | set(new or {})):
        g = (got or {}).get(f)
        out[f] = (
            "missing" if g is None
            else "old" if g == (old or {}).get(f)
            else "new" if g == (new or {}).get(f)
            else "neither"
        )  # fmt: skip
    return out


def run_target(
    target: Target, trials: int, rng: random.Random, warm: bool = True
) -> dict:
    """`trials` instants, each with SIGINT and SIGKILL; counts of complete/mixed sets.
    `warm`: time the new run once more after the caches are warm (the kill instants
    are drawn from that duration)."""
    old_dir = target.work / f"{target.name}-old"
    new_dir = target.work / f"{target.name}-new"
    out = target.work / f"{target.name}-out"
    for d in (old_dir, new_dir):
        _clear(d)
    _run(target.argv_old(old_dir))
    shutil.copytree(old_dir, new_dir, symlinks=True)  # the new run starts from it too
    t_new = _run(target.argv_new(new_dir))
    if warm:  # the first run pays cold caches; the trials' runs are warm
        _clear(new_dir)
        shutil.copytree(old_dir, new_dir, symlinks=True)
        t_new = min(t_new, _run(target.argv_new(new_dir)))
    old, new = target.sets(old_dir), target.sets(new_dir)
    # the two runs must differ (else "old or new" proves nothing), and fingerprints of
    # a rerun must be reproducible (else the check would flag determinism, not mixing)
    differs = sum(old[k] != new.get(k) for k in old)
    res = {
        "trials": 0,
        "mixed_sets": 0,
        "old_sets": 0,
        "new_sets": 0,
        "absent_sets": 0,
        "sets_checked": 0,
        "sets_differing_old_new": differs,
        "killed_while_temp_folder_existed": 0,
        "bad_exit": 0,
        "tracebacks": 0,
        "run_s": round(t_new, 2),
        "mixed_examples": [],
        "bad_exit_examples": [],
    }
    for i in range(trials):
        late = i % 2 == 0
        t_kill = rng.uniform(0.7, 1.02) * t_new if late else rng.uniform(0.0, 1.1) * t_new
        for sig in (signal.SIGINT, signal.SIGKILL):
            _clear(out)
            shutil.copytree(old_dir, out, symlinks=True)
            proc = subprocess.Popen(
                _cmd(target.argv_new(out)),
                env=_env(),
                cwd=_cwd(),
                stdout=subprocess.DEVNULL,
                stderr=subprocess.PIPE,
                text=True,
                start_new_session=True,
            )
            time.sleep(t_kill)
            had_temp = _temp_folders(out) > 0
            if proc.poll() is None:
                try:  # the whole group: batch workers and CoACD subprocesses too
                    os.killpg(proc.pid, sig)
                except ProcessLookupError:
                    pass
            try:
                _, err = proc.communicate(timeout=120)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                _, err = proc.communicate()
            rc = proc.returncode
            ok_rc = {0, 130} if sig == signal.SIGINT else {0, -signal.SIGKILL}
            if rc not in ok_rc:
                res["bad_exit"] += 1
                if len(res["bad_exit_examples"]) < 3:
                    tail = (err or "").strip().splitlines()[-1:] or [""]
                    res["bad_exit_examples"].append(
                        {"rc": rc, "signal": sig.name, "stderr": tail[0][:300]}
                    )
            res["tracebacks"] += "Traceback" in (err or "")
            res["killed_while_temp_folder_existed"] += had_temp
            res["trials"] += 1
            seen = target.sets(out)
            for key in set(old) | set(new) | set(seen):
                got = seen.get(key)
                res["sets_checked"] += 1
                if got is not None and got == old.get(key):
                    res["old_sets"] += 1
                elif got is not None and got == new.get(key):
                    res["new_sets"] += 1
                elif got is None and old.get(key) is None:
                    res["absent_sets"] += 1  # absent before, absent now: fine
                else:
                    res["mixed_sets"] += 1
                    if len(res["mixed_examples"]) < 3:
                        res["mixed_examples"].append(
                            {
                                "set": key,
                                "signal": sig.name,
                                "t_s": round(t_kill, 3),
                                "files": _classify(got, old.get(key), new.get(key)),
                            }
                        )
    _clear(out)
    return res


def run(
    targets: list[str], trials: int, seed: int, work: Path | None = None, freeze=True
) -> dict:
    rng = random.Random(seed)
    own = work is None
    work = Path(tempfile.mkdtemp(prefix="k2h-interrupt-")) if own else work
    if freeze:
        freeze_code(work)
    try:
        per = {}
        for name in targets:
            per[name] = run_target(TARGETS[name](work), trials, rng)
        return {
            "interrupt_trials": sum(r["trials"] for r in per.values()),
            "mixed_sets": sum(r["mixed_sets"] for r in per.values()),
            "bad_exit": sum(r["bad_exit"] for r in per.values()),
            "tracebacks": sum(r["tracebacks"] for r in per.values()),
            "seed": seed,
            "instants_per_target": trials,
            "per_target": per,
        }
    finally:
        if own:
            shutil.rmtree(work, ignore_errors=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=20, help="instants per target")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--targets", default="scan-to-hulls,batch")
    ap.add_argument("--json", action="store_true")
    ap.add_argument(
        "--live-code", action="store_true", help="run the working tree, not a frozen copy"
    )
    a = ap.parse_args()
    names = [t for t in a.targets.split(",") if t]
    bad = [t for t in names if t not in TARGETS]
    if bad:
        ap.error(f"--targets: unknown {bad}; known: {', '.join(TARGETS)}")
    res = run(names, a.trials, a.seed, freeze=not a.live_code)
    if a.json:
        print(json.dumps(res, indent=2, sort_keys=True))
    else:
        for name, r in res["per_target"].items():
            print(
                f"{name}: {r['trials']} trials, {r['mixed_sets']} mixed of "
                f"{r['sets_checked']} sets ({r['old_sets']} old, {r['new_sets']} new), "
                f"{r['killed_while_temp_folder_existed']} kills while writing"
            )
        print(
            f"interrupt_trials {res['interrupt_trials']}, mixed_sets {res['mixed_sets']}"
        )


if __name__ == "__main__":
    main()
