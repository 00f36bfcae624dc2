"""PNG figures of twin-arm runs, after Borgolte 1994 figs. 4-6 (matplotlib, Agg).

Plots are file outputs, so they live here and not in the pure core. Every figure is
written atomically; matplotlib is imported on use.
"""

from __future__ import annotations

import io
import math
from pathlib import Path

import numpy as np

from .atomic import write_bytes_atomic


def _plt():
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    buf = io.BytesIO()
    # no timestamps in the PNG so the same run gives the same bytes
    fig.savefig(buf, format="png", dpi=110, metadata={"Software": None})
    _plt().close(fig)
    return write_bytes_atomic(path, buf.getvalue())


def _arm_xy(robot, q) -> np.ndarray:
    ang = robot.base_yaw_rad + q[0]
    c, s = math.cos(ang), math.sin(ang)
    bx, by = robot.base_xy_m
    back = q[2] - robot.arm_length_m
    return np.array([[bx + back * c, by + back * s], [bx + q[2] * c, by + q[2] * s]])


def plot_paths_xy(path: str | Path, scenario, traj, title: str = "") -> Path:
    """Fig. 4: TCP paths in the (x, y) plane, arms at start (solid) and end (dashed)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(5.5, 5.0))
    colours = ("tab:blue", "tab:red", "tab:green", "tab:purple")
    for j, rob in enumerate(scenario.robots):
        col = colours[j % len(colours)]
        a0, a1 = _arm_xy(rob, traj.q[0, j]), _arm_xy(rob, traj.q[-1, j])
        ax.plot(a0[:, 0], a0[:, 1], "-", color=col, lw=2, label=f"{rob.name} start")
        ax.plot(a1[:, 0], a1[:, 1], "--", color=col, lw=2, label=f"{rob.name} end")
        ax.plot(traj.tcp_xy_m[:, j, 0], traj.tcp_xy_m[:, j, 1], ":", color=col, lw=1.5)
        ax.plot(*rob.base_xy_m, "o", color=col)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="upper right")
    ax.set_title(title or "TCP paths in the (x, y) plane")
    return _save(fig, Path(path))


def plot_distance(path: str | Path, scenario, traj, traj_without=None) -> Path:
    """Fig. 5: distance between the arms (wire models) over time, safety line."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.0, 3.6))
    ax.plot(traj.t_s, traj.distance_m, "-", color="tab:blue", label="with VHR")
    if traj_without is not None:
        ax.plot(traj_without.t_s, traj_without.distance_m, "--", color="tab:gray",
                label="without VHR")  # fmt: skip
    ax.axhline(scenario.safety_distance_m, color="tab:red", lw=1,
               label=f"safety distance {scenario.safety_distance_m:.2f} m")  # fmt: skip
    ax.set_xlabel("time [s]")
    ax.set_ylabel("distance of the arms [m]")
    ax.set_ylim(bottom=0.0)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, Path(path))


def plot_z(path: str | Path, scenario, traj, j: int = 1, traj_without=None,
           crossing: tuple[float, float] | None = None) -> Path:  # fmt: skip
    """Fig. 6: z(t) of robot j (default robot 2) with its program; the other arm's
    height and the interval in which the arms cross in (x, y) shaded."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.0, 3.6))
    if crossing is not None and all(math.isfinite(c) for c in crossing):
        ax.axvspan(crossing[0], crossing[1], color="tab:orange", alpha=0.15,
                   label="arms cross in (x, y)")  # fmt: skip
    ax.plot(traj.t_s, traj.q[:, j, 1], "-", color="tab:red", label="z with VHR")
    ax.plot(traj.t_s, traj.w_prog[:, j, 1], ":", color="k", label="programmed z")
    if traj_without is not None:
        ax.plot(traj_without.t_s, traj_without.q[:, j, 1], "--", color="tab:gray",
                label="z without VHR")  # fmt: skip
    other = 1 - j if traj.q.shape[1] == 2 else 0
    ax.plot(traj.t_s, traj.q[:, other, 1], "-", color="tab:blue", lw=1,
            label=f"{scenario.robots[other].name} z")  # fmt: skip
    ax.set_xlabel("time [s]")
    ax.set_ylabel(f"{scenario.robots[j].name} z [m]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    return _save(fig, Path(path))


def plot_matrix(path: str | Path, runs: list[dict], safety_distance_m: float) -> Path:
    """Minimum distance per random run, with and without the VHR."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.0, 3.6))
    with_v = np.array([r["min_distance_m_with_vhr"] for r in runs])
    without = np.array([r["min_distance_m_without_vhr"] for r in runs])
    top = max(1.0, float(np.max(np.r_[with_v, without])) if runs else 1.0)
    bins = np.linspace(0.0, min(top, 1.5), 31)
    ax.hist(without, bins=bins, alpha=0.6, color="tab:gray", label="without VHR")
    ax.hist(with_v, bins=bins, alpha=0.6, color="tab:blue", label="with VHR")
    ax.axvline(safety_distance_m, color="tab:red", lw=1, label="safety distance")
    ax.set_xlabel("minimum distance of the arms in a run [m]")
    ax.set_ylabel("runs")
    ax.legend(fontsize=8)
    return _save(fig, Path(path))
