"""Fuzz benchmark of the validation layer (issue 16): >= 2000 bad inputs by mutation.

Every input kind a person hands the CLI is mutated from a valid seed: camera.json,
TOML recipes, PLY/PCD clouds (ascii and binary), hulls.json, points files and CLI
option values. Each mutation declares whether it leaves the input valid or makes it
invalid *by the documented rules* (README "Validation rules"), and which exit codes
are right for it. Cases run in-process through the click entry point (CliRunner) and a
handful as real subprocesses. Counted:

- tracebacks: a Python traceback or an "internal error" line (an unexpected
  exception reached the CLI), or an exception escaping the entry point;
- silent_accepts: the rule "an invalid mutation exits 0 (or 4 for `check`, which means
  distances were computed)", i.e. the bad input was used;
- wrong_exit_class: the exit code is not one of the mutation's expected codes (config
  faults 2, data faults 1; valid inputs 0, or 0/4 for `check`), silent accepts aside;
- outputs_changed_on_failure: a failing command changed a file of its (pre-filled)
  output folder.

    OMP_NUM_THREADS=1 .venv/bin/python bench/fuzz.py --json [--cases N] [--seed S]
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
from click.testing import CliRunner  # noqa: E402
from fuzz_cases import (  # noqa: E402  (bench/ is on sys.path as the script's folder)
    CHECK_OK,
    OK,
    Case,
    camera_cases,
    cloud_cases,
    hulls_cases,
    make_seeds,
    option_cases,
    points_cases,
    recipe_cases,
)  # fmt: skip

from kinect2hull.cli import main  # noqa: E402

# ---------------------------------------------------------------- running


def snapshot(path: Path | None) -> dict[str, str] | None:
    if path is None or not path.exists():
        return {} if path is not None else None
    files = (
        [path] if path.is_file() else sorted(p for p in path.rglob("*") if p.is_file())
    )
    return {str(p): hashlib.sha256(p.read_bytes()).hexdigest() for p in files}


def run_case(case: Case, runner: CliRunner) -> dict:
    before = snapshot(case.out)
    res = runner.invoke(main, ["--seed", "0", *case.args], catch_exceptions=True)
    code = res.exit_code
    text = res.output + (res.stderr if res.stderr_bytes is not None else "")
    tb = (
        "Traceback" in text
        or "internal error" in text
        or (res.exception is not None and not isinstance(res.exception, SystemExit))
    )
    accepted = code in (CHECK_OK if case.args[0] == "check" else OK)
    silent = not case.valid and accepted
    changed = code not in (0, 4) and case.out is not None and snapshot(case.out) != before
    return {"kind": case.kind, "what": case.what, "code": code, "traceback": tb,
            "silent": silent, "wrong": code not in case.expect and not silent,
            "changed": changed, "stderr": text.strip().splitlines()[-1:] }  # fmt: skip


def run_subprocess(case: Case) -> dict:
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    p = subprocess.run([sys.executable, "-m", "kinect2hull", *case.args],
                       capture_output=True, text=True, env=env, timeout=300)  # fmt: skip
    tb = "Traceback" in p.stderr or "internal error" in p.stderr
    accepted = p.returncode in (CHECK_OK if case.args[0] == "check" else OK)
    silent = not case.valid and accepted
    return {"kind": case.kind + " (subprocess)", "what": case.what, "code": p.returncode,
            "traceback": tb, "silent": silent,
            "wrong": p.returncode not in case.expect and not silent, "changed": False,
            "stderr": p.stderr.strip().splitlines()[-1:]}  # fmt: skip


def _failure_class(r: dict) -> str:
    """'kind | mutation (digits dropped) | what went wrong', to group failures."""
    import re

    what = re.sub(r"[-+]?\d[\d.e+-]*", "#", r["what"])
    how = ("traceback" if r["traceback"] else "silent accept" if r["silent"] else
           "output changed" if r["changed"] else f"exit {r['code']}")  # fmt: skip
    return f"{r['kind']} | {what} | {how}"


def main_(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--cases", type=int, default=2100, help="in-process cases")
    ap.add_argument("--subprocesses", type=int, default=6)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args(argv)
    rng = np.random.default_rng(a.seed)
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        seeds = make_seeds(d / "seeds")
        share = {"camera": 0.17, "cloud": 0.25, "hulls": 0.2, "points": 0.14,
                 "recipe": 0.12, "option": 0.12}  # fmt: skip
        gens = {
            "camera": camera_cases,
            "cloud": cloud_cases,
            "hulls": hulls_cases,
            "points": points_cases,
            "recipe": recipe_cases,
            "option": option_cases,
        }
        cases: list[Case] = []
        for k, g in gens.items():
            sub = d / k
            sub.mkdir()
            cases += g(rng, seeds, sub, max(1, int(round(a.cases * share[k]))))
        runner = CliRunner()
        # pre-fill the output folders with a valid result, so "changed" is measurable
        runner.invoke(main, ["ingest", str(seeds["frame"]), "-o", str(d / "camera" /
                      "out_cam")])  # fmt: skip
        runner.invoke(main, ["ingest", str(seeds["frame"]), "-o", str(d / "cloud" /
                      "out_cloud")])  # fmt: skip
        runner.invoke(main, ["export", str(seeds["hulls_path"]), "--format", "obj", "-o",
                      str(d / "hulls" / "out_hulls.obj")])  # fmt: skip
        (d / "recipe" / "out_recipe").mkdir()
        (d / "recipe" / "out_recipe" / "hulls.json").write_text("{}")
        results = [run_case(c, runner) for c in cases]
        picks = rng.choice(
            len(cases), size=min(a.subprocesses, len(cases)), replace=False
        )
        results += [run_subprocess(cases[int(i)]) for i in picks]
    bad = [
        r for r in results if r["traceback"] or r["silent"] or r["wrong"] or r["changed"]
    ]
    summary = {
        "cases": len(results),
        "tracebacks": sum(r["traceback"] for r in results),
        "silent_accepts": sum(r["silent"] for r in results),
        "wrong_exit_class": sum(r["wrong"] for r in results),
        "outputs_changed_on_failure": sum(r["changed"] for r in results),
        "by_kind": dict(Counter(r["kind"] for r in results)),
        "invalid_cases": sum(not c.valid for c in cases),
        "exit_codes": {str(k): v for k, v in Counter(r["code"] for r in results).items()},
        "failure_classes": dict(Counter(_failure_class(r) for r in bad).most_common()),
        "failures": bad[:30],
        "seed": a.seed,
        "wall_time_s": round(time.perf_counter() - t0, 1),
    }
    print(json.dumps(summary, indent=2) if a.json else
          {k: summary[k] for k in list(summary)[:5]})  # fmt: skip
    return summary


if __name__ == "__main__":
    main_()
