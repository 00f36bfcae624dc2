"""Progress bars of the command line: tqdm on stderr, installed as the sink of
`kinect2hull.progress` for the duration of a command.

When bars show: stderr is a terminal, and neither -q nor --json was given (a --json
run is read by a program; its stderr is usually a log). The environment variable
KINECT2HULL_PROGRESS=always|never overrides the terminal test (always: still not with
-q or --json). Bars have an ETA when the total is known; they never go to stdout.
"""

from __future__ import annotations

import os
import sys


def bars_enabled(quiet: bool, as_json: bool) -> bool:
    """Whether a command shows progress bars (see the module docstring)."""
    if quiet or as_json:
        return False
    mode = os.environ.get("KINECT2HULL_PROGRESS", "auto").strip().lower()
    if mode == "never":
        return False
    if mode == "always":
        return True
    return sys.stderr.isatty()


def tqdm_sink(desc: str, total: int | None, unit: str):
    """A tqdm bar on stderr: `desc`, n/total, rate and ETA."""
    from tqdm import tqdm

    return tqdm(
        total=total,
        desc=desc,
        unit=unit,
        file=sys.stderr,
        dynamic_ncols=True,
        leave=True,
        mininterval=0.2,
        bar_format=None if total else "{desc}: {n_fmt} {unit} [{elapsed}]",
    )
