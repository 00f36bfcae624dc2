"""Replay trajectories as CSV: one row per control cycle.

Columns: t_s, q1_rad … qn_rad, ee_x_m, ee_y_m, ee_z_m (the tool point: fingertip
centre of the closed hand), commanded twist (cmd_vx_m_s … cmd_wz_rad_s) and executed
twist (exe_vx_m_s … exe_wz_rad_s) of the flange, min_distance_m (smallest signed
distance robot ↔ hulls), min_distance_all_m (also the table and planes),
tool_distance_m (tool point ↔ nearest hull), n_active (binding limitations), phase
(index into the script).
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from .atomic import write_text_atomic

_TW = ("vx_m_s", "vy_m_s", "vz_m_s", "wx_rad_s", "wy_rad_s", "wz_rad_s")


def trajectory_columns(n_joints: int) -> list[str]:
    return (
        ["t_s"]
        + [f"q{i + 1}_rad" for i in range(n_joints)]
        + ["ee_x_m", "ee_y_m", "ee_z_m"]
        + [f"cmd_{c}" for c in _TW]
        + [f"exe_{c}" for c in _TW]
        + ["min_distance_m", "min_distance_all_m", "tool_distance_m", "n_active", "phase"]
    )


def write_trajectory_csv(path: str | Path, run) -> Path:
    """Write a `sim.replay.Run` as CSV atomically (deterministic formatting)."""
    n = run.q.shape[1]
    cols = trajectory_columns(n)
    tool = run.tool_hull_m if len(run.tool_hull_m) == len(run.t_s) else np.full(
        len(run.t_s), np.inf
    )
    data = np.column_stack(
        (run.t_s, run.q, run.ee, run.twist_cmd, run.twist_exec, run.min_hull_m,
         run.min_all_m, tool, run.n_active, run.phase)
    )  # fmt: skip
    buf = io.StringIO()
    buf.write(",".join(cols) + "\n")
    fmt = ["%.2f"] + ["%.6f"] * (len(cols) - 3) + ["%d", "%d"]
    if len(data):
        # inf (nothing within range) is written as "inf"
        np.savetxt(buf, data, fmt=fmt, delimiter=",")
    return write_text_atomic(path, buf.getvalue())


def read_trajectory_csv(path: str | Path) -> tuple[list[str], np.ndarray]:
    """(column names, (T, c) float64 array) of a trajectory CSV."""
    text = Path(path).read_text(encoding="utf-8").splitlines()
    cols = text[0].split(",")
    rows = [[float(x) for x in line.split(",")] for line in text[1:] if line]
    return cols, np.array(rows, dtype=np.float64).reshape(-1, len(cols))
