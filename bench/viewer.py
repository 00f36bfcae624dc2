"""Viewer in a real browser: time until the first hull set shows, for the sample scan and
for a stress scene of 200 hulls and 300 000 cloud points (drawn: 100 000).

    OMP_NUM_THREADS=1 python bench/viewer.py --json

Headless Chromium (software WebGL, SwiftShader) over the DevTools protocol, as
tests/test_viewer.py drives it. Figures per scene: `content_s` (reading the folder and
colouring the cloud), `server_ready_s` (process start -> URL printed), `first_hulls_s`
(navigation -> hull colours in a screenshot), `frame_s` (median time of a screenshot
afterwards: one rendered frame plus its readback, a responsiveness proxy).
"""

from __future__ import annotations

import argparse
import json
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))


def _stress(folder: Path, n_hulls: int = 200, n_points: int = 300_000) -> None:
    from kinect2hull.exchange.clouds import write_ply
    from kinect2hull.exchange.hulls_json import write_hulls
    from kinect2hull.hullops import bounded_hull

    rng = np.random.default_rng(0)
    hulls, pts = [], []
    side = int(np.ceil(np.sqrt(n_hulls)))
    for k in range(n_hulls):
        c = np.array([0.3 + 0.08 * (k % side), -0.6 + 0.08 * (k // side), 0.03])
        v = c + rng.uniform(-0.025, 0.025, size=(40, 3))
        hulls.append(bounded_hull(v, f"obj{k // 2}-p{k % 2}", k // 2, max_vertices=32))
        pts.append(c + rng.uniform(-0.025, 0.025, size=(n_points // n_hulls, 3)))
    folder.mkdir(parents=True)
    write_hulls(folder / "hulls.json", hulls)
    write_ply(folder / "objects.ply", np.concatenate(pts), None)


def _measure(browser, folder: Path) -> dict:
    from test_viewer import _until_colours

    from kinect2hull.viewer.content import load_content

    t0 = time.perf_counter()
    content = load_content(folder)
    content_s = time.perf_counter() - t0
    objects = sorted({h.object for h in content.frames[0].hulls})[:2]
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    t_start = time.monotonic()
    server = subprocess.Popen(
        [sys.executable, "-m", "kinect2hull", "view", str(folder), "--port", str(port),
         "--timeout-s", "300"],
        stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
    )  # fmt: skip
    try:
        line = ""
        while "viewer at" not in line and server.poll() is None:
            line = server.stdout.readline()
        ready = time.monotonic() - t_start
        browser.call("Page.navigate", url=line.split()[2])
        _, counts, first = _until_colours(browser, objects, 120)
        frames = []
        for _ in range(3):
            t = time.perf_counter()
            browser.screenshot()
            frames.append(time.perf_counter() - t)
    finally:
        server.terminate()
        server.wait(timeout=30)
    return {
        "hulls": len(content.frames[0].hulls),
        "points_drawn": int(len(content.frames[0].points)),
        "content_s": round(content_s, 3),
        "server_ready_s": round(ready, 3),
        "first_hulls_s": round(first, 3),
        "frame_s": round(float(np.median(frames)), 3),
        "hull_pixels": counts,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    from test_viewer import CHROMIUM, _Browser

    if CHROMIUM is None:
        print(json.dumps({"skipped": "chromium not installed"}))
        return
    from click.testing import CliRunner

    from kinect2hull.cli import main as cli

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        scan = tmp / "scan"
        r = CliRunner().invoke(
            cli,
            [
                "scan-to-hulls",
                str(ROOT / "data/sample_scans/box_bottle"),
                "-o",
                str(scan),
            ],
        )
        assert r.exit_code == 0, r.output
        _stress(tmp / "stress")
        browser = _Browser(tmp)
        try:
            out = {
                "sample_scan": _measure(browser, scan),
                "stress_200_hulls_300k_points": _measure(browser, tmp / "stress"),
                "target_first_hulls_s": 3.0,
            }
        finally:
            browser.close()
            shutil.rmtree(tmp / "profile", ignore_errors=True)
    print(json.dumps(out, indent=None if args.json else 2))


if __name__ == "__main__":
    main()
