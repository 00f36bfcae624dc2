"""bench/fuzz.py at a small size: every generated bad input is refused with the right
exit code, without a traceback and without touching outputs (issue 16 target)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_fuzz_bench_small_run_is_clean():
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    p = subprocess.run(
        [sys.executable, str(ROOT / "bench" / "fuzz.py"), "--json", "--cases", "300",
         "--subprocesses", "1", "--seed", "7"],
        capture_output=True, text=True, env=env, timeout=600, cwd=ROOT,
    )  # fmt: skip
    assert p.returncode == 0, p.stderr
    s = json.loads(p.stdout)
    assert s["cases"] >= 300 and s["invalid_cases"] > 200
    bad = {k: s[k] for k in ("tracebacks", "silent_accepts", "wrong_exit_class",
                             "outputs_changed_on_failure")}  # fmt: skip
    assert bad == dict.fromkeys(bad, 0), s["failures"]
    assert {"0", "1", "2"} <= set(s["exit_codes"])  # valid, data and config cases
