"""preview.png is written headless, with and without a depth image."""

from __future__ import annotations

import numpy as np

from kinect2hull.exchange.preview import write_preview
from kinect2hull.hullops import bounded_hull


def test_preview_png(tmp_path):
    pts = np.random.default_rng(0).random((300, 3)) * 0.1
    hulls = [bounded_hull(pts, "obj0-p0", 0), bounded_hull(pts + 0.2, "obj1-p0", 1)]
    depth = np.full((48, 64), 1.0)
    labels = -np.ones((48, 64), np.int64)
    labels[10:20, 10:30] = 0
    labels[30:40, 40:60] = 1
    p = write_preview(tmp_path / "a" / "preview.png", depth, labels, pts, hulls)
    assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    q = write_preview(tmp_path / "b.png", None, None, None, hulls)
    assert q.stat().st_size > 1000
    assert not list(tmp_path.glob("**/.*.tmp"))  # atomic: no temp file left
