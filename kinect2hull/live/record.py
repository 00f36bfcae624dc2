"""Recording what was published: `OUT/stream.k2hs`, `OUT/frames.csv`, `OUT/hulls.json`.

`stream.k2hs` holds every published message exactly as sent (the parts of
`kinect2hull.stream`): per message a little-endian u32 part count, then per part a
u64 byte length and the bytes. `frames.csv` has one row per published frame (seq,
stamps, latency, hull count, stage timings, and how many objects were reused,
segmented here, tracked rigidly, published provisionally, refined in the
background), `hulls.json` the last published set, and `summary.json` (written last,
atomically) the run's statistics. The stream file is appended frame by frame, so a
run stopped at any moment keeps every message written before.
"""

from __future__ import annotations

import csv
import struct
from collections.abc import Iterator
from pathlib import Path

from ..errors import DataError
from ..exchange.atomic import write_json_atomic
from ..exchange.hulls_json import write_hulls

STREAM_FILE = "stream.k2hs"
_COLUMNS = (
    "seq", "stamp_s", "frame_wall_s", "publish_wall_s", "latency_ms", "hulls",
    "objects", "reused", "segmented", "occluded_kept", "robot_pixels", "plane_refit",
    "tracked", "provisional", "refined", "ingest_ms", "self_filter_ms", "plane_ms",
    "filter_ms", "segment_ms",
)  # fmt: skip


class Recorder:
    """Appends published messages and per-frame rows under `out_dir`."""

    def __init__(self, out_dir: str | Path) -> None:
        self.out = Path(out_dir)
        self.out.mkdir(parents=True, exist_ok=True)
        self._stream = open(self.out / STREAM_FILE, "wb")  # noqa: SIM115 (kept open)
        self._csv_file = open(self.out / "frames.csv", "w", newline="", encoding="utf-8")  # noqa: SIM115
        self._csv = csv.writer(self._csv_file)
        self._csv.writerow(_COLUMNS)
        self.last = None

    def add(self, parts: list[bytes], res, publish_wall_s: float) -> None:
        self._stream.write(struct.pack("<I", len(parts)))
        for p in parts:
            b = bytes(p)
            self._stream.write(struct.pack("<Q", len(b)))
            self._stream.write(b)
        c, t = res.counts, res.timings_ms
        row = [res.seq, f"{res.stamp_s:.6f}", f"{res.wall_s:.6f}",
               f"{publish_wall_s:.6f}",
               f"{1e3 * (publish_wall_s - res.wall_s):.3f}", len(res.hulls),
               c.get("objects", 0), c.get("reused", 0), c.get("segmented", 0),
               c.get("occluded_kept", 0), c.get("robot_pixels", 0),
               int(bool(c.get("plane_refit", False))), c.get("tracked", 0),
               c.get("provisional", 0), c.get("refined", 0)]  # fmt: skip
        row += [f"{t.get(k, 0.0):.3f}" for k in _COLUMNS[_COLUMNS.index("ingest_ms"):]]
        self._csv.writerow(row)
        self.last = res

    def close(self, summary: dict) -> list[Path]:
        self._stream.close()
        self._csv_file.close()
        written = [self.out / STREAM_FILE, self.out / "frames.csv"]
        if self.last is not None:
            written.append(write_hulls(self.out / "hulls.json", self.last.hulls,
                                       method="live", seq=self.last.seq))  # fmt: skip
        written.append(write_json_atomic(self.out / "summary.json", summary))
        return written


def read_stream(path: str | Path) -> Iterator[list[bytes]]:
    """The messages (lists of parts) of a `stream.k2hs` file, in order."""
    p = Path(path)
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise DataError(f"{p}: cannot read ({exc.strerror})") from None
    off = 0
    while off < len(data):
        if off + 4 > len(data):
            raise DataError(f"{p}: truncated at byte {off}")
        (n,) = struct.unpack_from("<I", data, off)
        off += 4
        parts = []
        for _ in range(n):
            if off + 8 > len(data):
                raise DataError(f"{p}: truncated at byte {off}")
            (ln,) = struct.unpack_from("<Q", data, off)
            off += 8
            if off + ln > len(data):
                raise DataError(f"{p}: truncated at byte {off}")
            parts.append(data[off : off + ln])
            off += ln
        yield parts


GIF_MAX_FRAMES = 120  # the closed loop's arm GIF: at most this many frames (10 fps)


def write_closed_loop(
    out_dir: str | Path, run, gif: bool = True, gif_frames: int = GIF_MAX_FRAMES
) -> list[Path]:
    """OUT/trajectory.csv, metrics.json, replay.png and (with `gif`) arm.gif +
    arm_gif.json of a `closed_loop` run, as one output set (all new files or the old
    ones). arm.gif shows the arm and the hull set live at each of its frames
    (`min(gif_frames, cycles)` frames evenly spaced in time); arm_gif.json records, per
    GIF frame, the time, which published set was live (index, frame stamp) and its
    hulls' ids and centroids."""
    from ..exchange.atomic import output_set

    out = Path(out_dir)
    with output_set(out) as tmp:
        written = _write_closed_loop_files(tmp, run)
        if gif and run.rows:
            written += _write_gif(tmp, run, gif_frames)
    return [out / p.name for p in written]


def _write_gif(out: Path, run, n_frames: int) -> list[Path]:
    from types import SimpleNamespace

    import numpy as np

    from ..exchange.replay_plots import gif_indices, write_arm_gif

    rows = run.rows
    sets = [r["hull_set"] for r in rows]
    trace = SimpleNamespace(
        t_s=np.array([r["t"] for r in rows]),
        q=np.array([r["q"] for r in rows]),
        ee=np.array([r["tool"] for r in rows]),
        controller=run.metrics["controller"],
    )
    n = max(min(int(n_frames), len(rows)), 1)
    gif = write_arm_gif(out / "arm.gif", run.model, [], trace, n_frames=n,
                        hulls_at=lambda i: run.live_sets[sets[i]][2])  # fmt: skip
    frames = []
    for i in gif_indices(len(rows), n):
        live_t, stamp, hulls = run.live_sets[sets[i]]
        frames.append({"t_s": round(float(rows[i]["t"]), 3), "hull_set": sets[i],
                       "live_since_s": round(float(live_t), 3),
                       "frame_stamp_s": round(float(stamp), 3),
                       "hull_ids": [h.id for h in hulls],
                       "hull_centroids_m": [np.round(h.centroid, 4).tolist()
                                            for h in hulls]})  # fmt: skip
    doc = {"schema": "kinect2hull.closed_loop_gif/1", "frames": frames,
           "published_sets": len(run.live_sets)}  # fmt: skip
    return [gif, write_json_atomic(out / "arm_gif.json", doc)]


def _write_closed_loop_files(out: Path, run) -> list[Path]:
    """trajectory.csv, metrics.json, replay.png into `out`."""
    import io

    import numpy as np

    from ..exchange.atomic import write_bytes_atomic

    buf = io.StringIO()
    w = csv.writer(buf)
    n = len(run.rows[0]["q"]) if run.rows else 0
    w.writerow(["t_s", *[f"q{i + 1}" for i in range(n)], "tool_x", "tool_y", "tool_z",
                "d_true_m", "d_table_m", "d_published_m", "hull_age_s", "phase",
                "status"])  # fmt: skip
    for r in run.rows:
        w.writerow([f"{r['t']:.3f}", *[f"{v:.6f}" for v in r["q"]],
                    *[f"{v:.5f}" for v in r["tool"]], f"{r['d_true_m']:.5f}",
                    f"{r['d_table_m']:.5f}", f"{r['d_published_m']:.5f}",
                    f"{r['hull_age_s']:.3f}", r["phase"], r["status"]])  # fmt: skip
    written = [write_bytes_atomic(out / "trajectory.csv", buf.getvalue().encode())]
    written.append(write_json_atomic(out / "metrics.json", run.metrics))
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from scipy.spatial import ConvexHull

    fig, (ax, bx) = plt.subplots(1, 2, figsize=(12, 5))

    def outline(xy, **kw):
        if len(xy) >= 3:
            h = xy[ConvexHull(xy).vertices]
            ax.fill(h[:, 0], h[:, 1], **kw)

    for i, (_t, hulls) in enumerate(run.hull_snapshots):
        for h in hulls:
            outline(h.vertices[:, :2], fc="none", ec=plt.cm.viridis(i / max(
                len(run.hull_snapshots) - 1, 1)), lw=0.6, alpha=0.7)  # fmt: skip
    for xy in run.true_footprints["start"]:
        outline(xy, fc="none", ec="k", lw=1.5, ls="--")
    for xy in run.true_footprints["end"]:
        outline(xy, fc="0.6", ec="k", lw=1.0, alpha=0.4)
    if run.rows:
        p = np.array([r["tool"] for r in run.rows])
        ax.plot(p[:, 0], p[:, 1], "r-", lw=1.0, label="tool path")
        t = np.array([r["t"] for r in run.rows])
        bx.plot(t, [r["d_true_m"] for r in run.rows], label="arm to true objects")
        bx.plot(t, [r["d_published_m"] for r in run.rows], label="arm to live hulls",
                lw=0.8)  # fmt: skip
        bx.plot(t, [r["d_table_m"] for r in run.rows], label="arm to table", lw=0.8)
        bx.axhline(0.0, color="k", lw=0.5)
        bx.set_ylim(-0.02, 0.3)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title("true objects (dashed: start, grey: end), live hulls (colour: time)")
    ax.legend(loc="upper right", fontsize=8)
    bx.set_xlabel("simulated time (s)")
    bx.set_ylabel("distance (m)")
    bx.legend(fontsize=8)
    m = run.metrics
    fig.suptitle(f"closed loop, {m['controller']}: {m['closed_loop_penetrations']} "
                 f"penetrations, {m['arm_phantoms']} arm phantoms, latency "
                 f"{m['latency_s'] * 1e3:.0f} ms")  # fmt: skip
    png = io.BytesIO()
    fig.savefig(png, dpi=110, bbox_inches="tight")
    plt.close(fig)
    written.append(write_bytes_atomic(out / "replay.png", png.getvalue()))
    return written
