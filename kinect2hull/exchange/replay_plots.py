"""Pictures of a replay: `replay.png` (top view, clearance, speeds) and an arm GIF."""

from __future__ import annotations

import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from .atomic import write_bytes_atomic

COLORS = {"sliding": "tab:green", "spring-damper": "tab:orange", "servo": "tab:red"}


def _mpl():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _hull_outlines(hulls) -> list[np.ndarray]:
    from scipy.spatial import ConvexHull

    out = []
    for h in hulls:
        xy = h.vertices[:, :2]
        v = ConvexHull(xy).vertices
        out.append(np.vstack((xy[v], xy[v[:1]])))
    return out


def write_replay_png(
    path: str | Path, hulls: Sequence, runs: Mapping, clearance_m: float
) -> Path:
    """Top view of the hulls with every controller's effector path, clearance vs
    time and commanded vs executed speed, in one PNG."""
    plt = _mpl()
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.6))
    ax = axes[0]
    for poly in _hull_outlines(hulls):
        ax.fill(poly[:, 0], poly[:, 1], color="0.8", ec="0.4")
    for name, run in runs.items():
        ax.plot(run.ee[:, 0], run.ee[:, 1], color=COLORS.get(name), lw=1.2, label=name)
    ax.plot([0], [0], "k^", label="JACO base")
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title("top view: hulls and tool-point paths")
    ax.legend(fontsize=8)
    ax = axes[1]
    for name, run in runs.items():
        ax.plot(
            run.t_s,
            np.minimum(run.min_all_m, 0.2),
            color=COLORS.get(name),
            lw=1,
            label=name,
        )
    ax.axhline(clearance_m, color="k", ls="--", lw=0.8, label="clearance")
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set_ylim(-0.005, 0.12)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("min signed distance robot-obstacles (m)")
    ax.set_title("clearance (hulls and table)")
    ax.legend(fontsize=8)
    ax = axes[2]
    for name, run in runs.items():
        c = COLORS.get(name)
        ax.plot(
            run.t_s, np.linalg.norm(run.twist_cmd[:, :3], axis=1), color=c, lw=0.6, ls=":"
        )
        ax.plot(
            run.t_s,
            np.linalg.norm(run.twist_exec[:, :3], axis=1),
            color=c,
            lw=1,
            label=name,
        )
    ax.set_xlabel("t (s)")
    ax.set_ylabel("tool speed (m/s)")
    ax.set_title("commanded (dotted) vs executed speed")
    ax.legend(fontsize=8)
    fig.tight_layout()
    with tempfile.TemporaryDirectory() as tmp:
        p = Path(tmp) / "replay.png"
        fig.savefig(p, dpi=90)
        data = p.read_bytes()
    plt.close(fig)
    return write_bytes_atomic(path, data)


def gif_indices(n_samples: int, n_frames: int) -> np.ndarray:
    """The run samples an arm GIF of `n_frames` frames shows (evenly spaced)."""
    return np.linspace(0, max(n_samples - 1, 0), n_frames).astype(int)


def _draw_hulls(top, side, hulls) -> list:
    """Top outlines and front bounding boxes of `hulls`; the artists drawn."""
    out = []
    for poly in _hull_outlines(hulls):
        out += top.fill(poly[:, 0], poly[:, 1], color="0.8", ec="0.4")
    for h in hulls:
        lo, hi = h.vertices.min(axis=0), h.vertices.max(axis=0)
        out += side.fill(
            [lo[0], hi[0], hi[0], lo[0]],
            [lo[2], lo[2], hi[2], hi[2]],
            color="0.8",
            ec="0.4",
        )
    return out


def write_arm_gif(
    path: str | Path,
    model,
    hulls: Sequence,
    run,
    n_frames: int = 60,
    fps: int = 10,
    hulls_at=None,
) -> Path:
    """Animated GIF (side-by-side top and front views) of the arm's capsules along
    `run`, `n_frames` frames evenly spaced in time (`gif_indices`; matplotlib +
    Pillow). `hulls` are drawn in every frame; `hulls_at` (run sample index -> hulls),
    when given, replaces them frame by frame (hulls that change during the run)."""
    from matplotlib.animation import FuncAnimation, PillowWriter

    from ..robots import collision_geometry

    plt = _mpl()
    fig, (top, side) = plt.subplots(1, 2, figsize=(7, 3.4))
    drawn = _draw_hulls(top, side, hulls)
    side.axhline(0.0, color="k", lw=0.8)
    for ax, title in ((top, "top (x-y)"), (side, "front (x-z)")):
        ax.set_aspect("equal")
        ax.set_title(title, fontsize=9)
    top.set_xlim(-0.2, 0.8)
    top.set_ylim(-0.5, 0.5)
    side.set_xlim(-0.2, 0.8)
    side.set_ylim(-0.05, 0.9)
    idx = gif_indices(len(run.t_s), n_frames)
    lines_top = [top.plot([], [], lw=3, color="tab:blue", solid_capstyle="round")[0]
                 for _ in model.capsules]  # fmt: skip
    lines_side = [side.plot([], [], lw=3, color="tab:blue", solid_capstyle="round")[0]
                  for _ in model.capsules]  # fmt: skip
    (trail_top,) = top.plot([], [], color="tab:green", lw=0.8)
    label = fig.suptitle("")

    def draw(k):
        nonlocal drawn
        i = idx[k]
        if hulls_at is not None:
            for a in drawn:
                a.remove()
            drawn = _draw_hulls(top, side, hulls_at(i))
        geo = collision_geometry(model, run.q[i])
        for j, seg in enumerate(geo.capsules):
            lines_top[j].set_data(seg[:, 0], seg[:, 1])
            lines_side[j].set_data(seg[:, 0], seg[:, 2])
        trail_top.set_data(run.ee[: i + 1, 0], run.ee[: i + 1, 1])
        label.set_text(f"{run.controller}  t = {run.t_s[i]:.1f} s")
        return [*drawn, *lines_top, *lines_side, trail_top, label]

    anim = FuncAnimation(fig, draw, frames=len(idx), blit=False)
    with tempfile.TemporaryDirectory() as tmp:
        p = Path(tmp) / "arm.gif"
        anim.save(p, writer=PillowWriter(fps=fps), dpi=60)
        data = p.read_bytes()
    plt.close(fig)
    return write_bytes_atomic(path, data)
