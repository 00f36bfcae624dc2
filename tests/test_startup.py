"""Start-up: `kinect2hull --help` and `--version` import no heavy library (Open3D,
numba, matplotlib, trimesh, scipy, numpy), so they answer in well under 0.3 s (timed
by `python -X importtime`, see the README; speed itself is not asserted here)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

HEAVY = ("open3d", "numba", "matplotlib", "trimesh", "scipy", "numpy", "cv2", "coacd")

_PROBE = """
import json, sys
from kinect2hull.cli import main
try:
    main(%r, standalone_mode=True)
except SystemExit as exc:
    code = exc.code
heavy = sorted({m.split('.')[0] for m in sys.modules} & set(%r))
print(json.dumps({"code": code, "heavy": heavy}), file=sys.stderr)
"""


@pytest.mark.parametrize("args", [["--help"], ["--version"], ["-h"]])
def test_help_and_version_import_no_heavy_module(args):
    r = subprocess.run(
        [sys.executable, "-c", _PROBE % (args, HEAVY)], capture_output=True, text=True
    )
    res = json.loads(r.stderr.strip().splitlines()[-1])
    assert res["code"] in (0, None), r.stderr
    assert res["heavy"] == [], res
    assert "Usage:" in r.stdout or "version" in r.stdout


def test_import_kinect2hull_is_light_and_names_resolve_on_use():
    code = (
        "import sys, kinect2hull\n"
        f"assert not set({HEAVY!r}) & {{m.split('.')[0] for m in sys.modules}}\n"
        "from kinect2hull import Hull, load_hulls\n"
        "assert Hull.__name__ == 'Hull' and callable(load_hulls)\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


def test_command_modules_import_nothing_heavy_at_module_level():
    """A command's module may be imported for `main.commands`; only the command's
    function loads numpy & co. The modules that register the light commands:"""
    light = ("check", "experiment", "twin_arms", "replay", "export")
    code = (
        "import importlib, sys\n"
        f"for m in {light!r}:\n"
        "    importlib.import_module('kinect2hull.cli.' + m)\n"
        "heavy = {m.split('.')[0] for m in sys.modules} & {'open3d', 'matplotlib'}\n"
        "print(sorted(heavy))\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "[]", r.stdout
