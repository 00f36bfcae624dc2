"""The browser viewer: what it reads from result folders, and the page itself in a real
browser (headless Chromium over the DevTools protocol) served from 127.0.0.1 and as an
exported offline recording: the hull colours must appear in screenshots."""

from __future__ import annotations

import base64
import colorsys
import io
import json
import re
import shutil
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest
import zstandard
from click.testing import CliRunner

from kinect2hull.cli import main
from kinect2hull.exchange.mesh_formats import object_rgb
from kinect2hull.viewer.content import load_content

ROOT = Path(__file__).resolve().parents[1]
SCAN = ROOT / "data" / "sample_scans" / "box_bottle"
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
MIN_PIXELS = 50  # of each object's hue: a hull of it is on screen


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    """A scan folder, a 2-frame batch folder and a short replay folder."""
    root = tmp_path_factory.mktemp("view")
    scan = root / "scan"
    r = CliRunner().invoke(main, ["scan-to-hulls", str(SCAN), "-o", str(scan)])
    assert r.exit_code == 0, r.output
    batch = root / "batch"
    for k in range(2):
        (batch / "frames" / f"f{k}").mkdir(parents=True)
        shutil.copy(scan / "hulls.json", batch / "frames" / f"f{k}" / "hulls.json")
    (batch / "summary.json").write_text("{}")
    replay = root / "replay"
    (replay / "sliding").mkdir(parents=True)
    (replay / "metrics.json").write_text(
        json.dumps({"hulls": str(scan / "hulls.json"), "robot": "jaco"})
    )
    from kinect2hull.robots import get_robot

    q0 = np.array(get_robot("jaco").configuration("home"))
    cols = ["t_s", *[f"q{i}_rad" for i in range(1, 7)], "min_distance_m"]
    rows = [[0.1 * k, *(q0 + 0.05 * k), 0.2 - 0.01 * k] for k in range(5)]
    (replay / "sliding" / "trajectory.csv").write_text(
        ",".join(cols) + "\n" + "\n".join(",".join(f"{v:.6f}" for v in r) for r in rows)
    )
    return scan, batch, replay


def test_content_of_each_result_kind(results):
    scan, batch, replay = results
    c = load_content(scan)
    fr = c.frames[0]
    assert c.kind == "scan" and len(fr.hulls) >= 2
    assert fr.camera is not None and fr.camera.width == 640
    # the support plane from the manifest: a patch under the hulls, on the plane
    kinds = [k for _, k in fr.planes]
    assert "support" in kinds
    poly = fr.planes[kinds.index("support")][0]
    assert len(poly) >= 3 and np.linalg.svd(poly - poly.mean(0))[1][-1] < 1e-6  # flat
    # points coloured by object: every drawn point belongs to a hull's object
    assert fr.points is not None and len(fr.points) == len(fr.point_objects)
    assert set(np.unique(fr.point_objects)) <= {h.object for h in fr.hulls}
    small = load_content(scan, max_points=500)
    assert len(small.frames[0].points) == 500 and "500 drawn" in small.notes[0]
    b = load_content(batch)
    assert b.kind == "batch" and [f.label for f in b.frames] == ["f0", "f1"]
    rp = load_content(replay)
    assert rp.kind == "replay" and rp.trajectories[0].q.shape == (5, 6)
    assert np.allclose(rp.trajectories[0].t_s, [0.0, 0.1, 0.2, 0.3, 0.4])
    with pytest.raises(Exception, match="not a result folder"):
        load_content(ROOT / "data")


def test_arm_follows_the_urdf_and_reports_clearance(results):
    from kinect2hull.viewer.app import _Arm, robots_dir

    if not (robots_dir() / "kinova_j2n6s300").is_dir():
        pytest.skip(f"no JACO URDF under {robots_dir()}")
    _, _, replay = results
    c = load_content(replay)
    arm = _Arm()
    # the drawn links move rigidly with the controller's DH frames (URDF == DH model)
    from kinect2hull.robots import forward_kinematics

    offsets = []
    for q in c.trajectories[0].q[[0, -1]]:
        fk = forward_kinematics(arm.model, q)
        pose = arm.link_poses(q)["j2n6s300_link_6"]
        offsets.append(np.linalg.inv(fk[6]) @ pose)
    assert np.allclose(offsets[0], offsets[1], atol=1e-4)  # the DH model: < 0.1 mm
    assert not np.allclose(c.trajectories[0].q[0], c.trajectories[0].q[-1])
    q = c.trajectories[0].q[0]
    d, ph, pr = arm.nearest_contact(c.frames[0].hulls, q)
    assert np.isfinite(d) and np.linalg.norm(pr - ph) == pytest.approx(abs(d), abs=1e-9)


# ---------------------------------------------------------------- real browser
class _Browser:
    """Headless Chromium driven over the DevTools protocol (screenshots on demand)."""

    def __init__(self, tmp: Path) -> None:
        from websockets.sync.client import connect

        self.proc = subprocess.Popen(
            [CHROMIUM, "--headless=new", "--no-sandbox", "--disable-gpu",
             "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
             "--hide-scrollbars", "--window-size=800,600", "--remote-debugging-port=0",
             f"--user-data-dir={tmp / 'profile'}", "about:blank"],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        )  # fmt: skip
        port_file = tmp / "profile" / "DevToolsActivePort"
        t_end = time.monotonic() + 30
        while not port_file.is_file() and time.monotonic() < t_end:
            time.sleep(0.1)
        port = int(port_file.read_text().split()[0])
        targets = json.loads(
            urllib.request.urlopen(f"http://127.0.0.1:{port}/json").read()
        )
        page = next(t for t in targets if t["type"] == "page")
        self.ws = connect(page["webSocketDebuggerUrl"], max_size=None, open_timeout=20)
        self._id = 0
        self.call("Page.enable")

    def call(self, method: str, **params):
        self._id += 1
        self.ws.send(json.dumps({"id": self._id, "method": method, "params": params}))
        while True:
            msg = json.loads(self.ws.recv(timeout=60))
            if msg.get("id") == self._id:
                return msg.get("result", {})

    def screenshot(self) -> np.ndarray:
        from PIL import Image

        for _ in range(40):  # refused while a navigation commits: retry
            res = self.call("Page.captureScreenshot", format="png")
            if "data" in res:
                data = base64.b64decode(res["data"])
                return np.asarray(Image.open(io.BytesIO(data)).convert("RGB"))
            time.sleep(0.25)
        raise AssertionError(f"no screenshot: {res}")

    def close(self) -> None:
        self.ws.close()
        self.proc.terminate()
        self.proc.wait(timeout=20)


def _object_pixels(img: np.ndarray, objects: list[int]) -> dict[int, int]:
    """Pixels per object whose hue is that object's (saturated, not dark), outside the
    corner gizmo, the notification box and the GUI panel."""
    px = img[:, :, :3].astype(np.float64) / 255.0
    mask = np.ones(px.shape[:2], bool)
    mask[-110:, :110] = False  # axes gizmo (red/green/blue)
    mask[:160, :330] = False  # "software WebGL" notice
    mask[:, -340:] = False  # the GUI panel (its accent blue is near object 1's hue)
    mx, mn = px.max(2), px.min(2)
    sat = np.where(mx > 0, (mx - mn) / np.maximum(mx, 1e-9), 0)
    # viser fades new nodes in: faint tints count (white, greys, black have sat 0)
    hsv = np.array([colorsys.rgb_to_hsv(*p) for p in px[mask & (sat > 0.06)]])
    out = {}
    for o in objects:
        h = colorsys.rgb_to_hsv(*object_rgb(np.array([o]))[0])[0]
        if not len(hsv):
            out[o] = 0
            continue
        dh = np.abs((hsv[:, 0] - h + 0.5) % 1.0 - 0.5)
        out[o] = int(np.count_nonzero((dh < 0.04) & (hsv[:, 2] > 0.3)))
    return out


def _until_colours(browser: _Browser, objects: list[int], timeout_s: float):
    t0 = time.monotonic()
    while True:
        img = browser.screenshot()
        counts = _object_pixels(img, objects)
        if min(counts.values()) >= MIN_PIXELS or time.monotonic() - t0 > timeout_s:
            return img, counts, time.monotonic() - t0
        time.sleep(0.25)


@pytest.mark.slow
@pytest.mark.skipif(CHROMIUM is None, reason="chromium not installed (make sysdeps)")
def test_viewer_page_in_headless_chromium(results, tmp_path):
    from PIL import Image

    scan, _, replay = results
    objects = sorted({h.object for h in load_content(scan).frames[0].hulls})
    browser = _Browser(tmp_path)
    try:
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            port = s.getsockname()[1]
        t_start = time.monotonic()
        server = subprocess.Popen(
            [sys.executable, "-m", "kinect2hull", "view", str(scan), "--port", str(port),
             "--timeout-s", "120"],
            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
        )  # fmt: skip
        try:
            line = ""
            while "viewer at" not in line and server.poll() is None:
                line = server.stdout.readline()  # after viser's banner
            t_ready = time.monotonic()
            assert "viewer at http://127.0.0.1:" in line, line
            url = line.split()[2]
            browser.call("Page.navigate", url=url)
            img, counts, t_page = _until_colours(browser, objects, 60)
            Image.fromarray(img).save(tmp_path / "viewer.png")
            print(
                f"\nviewer: server ready {t_ready - t_start:.2f} s after start; hull "
                f"colours on the page {t_page:.2f} s after navigating "
                f"({t_ready - t_start + t_page:.2f} s after start); pixels {counts}"
            )
            assert min(counts.values()) >= MIN_PIXELS, counts
        finally:
            server.terminate()
            server.wait(timeout=20)
    finally:
        browser.close()
    # the export: one self-contained page (no external scripts or styles) holding the
    # recording of the scene: every hull and the arm's links
    rec = tmp_path / "rec.html"
    r = CliRunner().invoke(main, ["view", str(replay), "--export", str(rec)])
    assert r.exit_code == 0, r.output
    html = rec.read_text()
    assert not re.search(r"""(src|href)=["']https?://""", html)
    payload = re.search(r'__VISER_EMBED_DATA__="([^"]+)"', html).group(1)
    blob = base64.b64decode(payload)
    inner = zstandard.ZstdDecompressor().decompress(
        blob[8:], max_output_size=int.from_bytes(blob[:8], "little")
    )
    names = set(re.findall(rb"/frame/hulls/[A-Za-z0-9_.-]+", inner))
    hulls = load_content(scan).frames[0].hulls
    assert names == {f"/frame/hulls/{h.id}".encode() for h in hulls}
    from kinect2hull.viewer.app import robots_dir

    if (robots_dir() / "kinova_j2n6s300").is_dir():
        assert b"/robot/j2n6s300_link_6" in inner
