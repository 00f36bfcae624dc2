"""Twin-arm trajectories as CSV: one row per control cycle, units in the column names.

Columns: ``t_s, distance_m, d_xy_m`` then, per robot i = 1..R, ``r{i}_phi_rad,
r{i}_z_m, r{i}_r_m`` (measured joints), ``r{i}_phi_prog_rad, r{i}_z_prog_m,
r{i}_r_prog_m`` (programmed desired vector), ``r{i}_phi_cmd_rad, r{i}_z_cmd_m,
r{i}_r_cmd_m`` (desired vector sent to the axes), ``r{i}_tcp_x_m, r{i}_tcp_y_m``
(world), ``r{i}_z_rule`` (eq. 32 rule: max/keep/normal/program, "-" if the robot does
not avoid) and ``r{i}_plane_hold`` (0/1). Floats with 9 significant digits.
"""

from __future__ import annotations

import io
from pathlib import Path

from ..vhr import Z_RULES
from .atomic import write_text_atomic


def trajectory_csv_text(traj) -> str:
    """CSV text of a `kinect2hull.sim.twin_arms.Trajectory`."""
    n, nrob, _ = traj.q.shape
    head = ["t_s", "distance_m", "d_xy_m"]
    for i in range(1, nrob + 1):
        p = f"r{i}_"
        head += [p + "phi_rad", p + "z_m", p + "r_m"]
        head += [p + "phi_prog_rad", p + "z_prog_m", p + "r_prog_m"]
        head += [p + "phi_cmd_rad", p + "z_cmd_m", p + "r_cmd_m"]
        head += [p + "tcp_x_m", p + "tcp_y_m", p + "z_rule", p + "plane_hold"]
    buf = io.StringIO()
    buf.write(",".join(head) + "\n")
    for k in range(n):
        row = [traj.t_s[k], traj.distance_m[k], traj.d_xy_m[k]]
        cells = [f"{v:.9g}" for v in row]
        for j in range(nrob):
            vals = list(traj.q[k, j]) + list(traj.w_prog[k, j]) + list(traj.w_cmd[k, j])
            vals += list(traj.tcp_xy_m[k, j])
            cells += [f"{v:.9g}" for v in vals]
            code = int(traj.rule[k, j])
            cells.append(Z_RULES[code] if code >= 0 else "-")
            cells.append("1" if traj.plane_hold[k, j] else "0")
        buf.write(",".join(cells) + "\n")
    return buf.getvalue()


def write_trajectory_csv(path: str | Path, traj) -> Path:
    """Write the trajectory CSV atomically."""
    return write_text_atomic(path, trajectory_csv_text(traj))


def write_rows_csv(path: str | Path, rows: list[dict]) -> Path:
    """Write a list of flat dicts (same keys) as CSV atomically; floats 9 digits."""
    if not rows:
        return write_text_atomic(path, "")
    keys = list(rows[0].keys())
    buf = io.StringIO()
    buf.write(",".join(keys) + "\n")
    for r in rows:
        cells = []
        for k in keys:
            v = r.get(k)
            if isinstance(v, bool):
                cells.append("1" if v else "0")
            elif isinstance(v, float):
                cells.append(f"{v:.9g}")
            else:
                cells.append(str(v))
        buf.write(",".join(cells) + "\n")
    return write_text_atomic(path, buf.getvalue())
