"""The closed loop's arm GIF: the hull set live at each GIF frame is drawn, so when
the pushed bottle moves, the drawn hulls (and the recorded per-frame hull sets) move
with it."""

from __future__ import annotations

import json

import numpy as np

from kinect2hull.live.closed_loop import (
    CLOSED_FINGERS_RAD,
    ClosedLoopConfig,
    run_closed_loop,
)
from kinect2hull.live.pipeline import LiveConfig
from kinect2hull.live.record import write_closed_loop
from kinect2hull.live.scene import LiveSceneConfig

N_GIF = 6


def test_closed_loop_gif_draws_the_live_hulls(tmp_path):
    from PIL import Image

    # the bottle is pushed from t = 0 at 5 cm/s: 5 cm in the 1 s simulated
    scene = LiveSceneConfig(fingers_rad=CLOSED_FINGERS_RAD, start_s=0.0, speed_m_s=0.05)
    cfg = ClosedLoopConfig(fps=10.0, max_time_s=1.0, phases="first", scene=scene)
    run = run_closed_loop(cfg, LiveConfig(), seed=0)
    out = tmp_path / "cl"
    written = write_closed_loop(out, run, gif_frames=N_GIF)
    assert {p.name for p in written} == {
        "trajectory.csv", "metrics.json", "replay.png", "arm.gif", "arm_gif.json"
    }  # fmt: skip
    with Image.open(out / "arm.gif") as im:
        assert im.n_frames == N_GIF
        pix = []
        for k in (0, N_GIF - 1):
            im.seek(k)
            pix.append(np.asarray(im.convert("RGB"), dtype=np.int16))
    assert np.abs(pix[0] - pix[1]).sum() > 0
    doc = json.loads((out / "arm_gif.json").read_text())
    frames = doc["frames"]
    assert len(frames) == N_GIF
    sets = [f["hull_set"] for f in frames]
    # sets are published every 0.1 s from t = 0.2 (frame at 0.1 s + 0.1 s latency), the
    # GIF's frames are 0.2 s apart: a newer set in every frame after the first two
    assert sets == sorted(sets) and sets[0] == sets[1] == 0
    assert len(set(sets[1:])) == N_GIF - 1
    # the set live at a GIF frame is the latest published by then (latency 0.1 s)
    for f in frames[1:]:
        assert f["live_since_s"] <= f["t_s"] and f["t_s"] - f["frame_stamp_s"] <= 0.2
    # the bottle's hulls follow it: their centroids move along -y with the push, the
    # box's stay put

    def y_of(f, obj):
        ys = [c[1] for i, c in zip(f["hull_ids"], f["hull_centroids_m"], strict=True)
              if i.startswith(f"obj{obj}-")]  # fmt: skip
        return np.mean(ys)

    bottle = [k for k, n in enumerate(["box", "bottle"]) if n == "bottle"][0]
    moved = run.metrics["moved_m"][1]
    seen = frames[-1]["frame_stamp_s"]
    dy = y_of(frames[-1], bottle) - y_of(frames[0], bottle)
    assert moved < -0.04 and dy < -0.6 * 0.05 * seen
    assert abs(y_of(frames[-1], 1 - bottle) - y_of(frames[0], 1 - bottle)) < 0.005
