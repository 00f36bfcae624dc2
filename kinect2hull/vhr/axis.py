"""More than two robots (pairwise cells) and the axis model used in simulation.

Part of the `kinect2hull.vhr` package (Borgolte's Virtual Hindrance Robot); see its
docstring for the source, frames and units.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

from .robot import CylindricalRobot
from .safety import VhrParams
from .strategies import PairInputs, PairOutputs, PairState, pair_step

# --------------------------------------------------------------------------------------
# More than two robots: pairwise
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class CellState:
    """Pair controller states of a work cell, keyed by (j, k) robot indices."""

    pairs: dict[tuple[int, int], PairState] = field(default_factory=dict)


def cell_step(
    params: VhrParams,
    robots: tuple[CylindricalRobot, ...],
    avoiding: tuple[bool, ...],
    state: CellState,
    q: tuple[tuple[float, float, float], ...],
    qd: tuple[tuple[float, float, float], ...],
    w: tuple[tuple[float, float, float], ...],
) -> tuple[
    tuple[tuple[float, float, float], ...], dict[tuple[int, int], PairOutputs], CellState
]:
    """One cycle for every robot against every other, pairwise (seed §1, fig. 1).

    For robot j the pair (j, k) whose output modifies the program and is most
    dangerous (smallest max(T_phi, T_r), then smallest |dz|) decides each axis; pairs
    that leave the program unchanged do not vote. Returns (desired vectors, outputs per
    pair, new state). Robots with ``avoiding[j] = False`` follow their program (the
    paper's robot 1).
    """
    n = len(robots)
    new_pairs: dict[tuple[int, int], PairState] = {}
    outs: dict[tuple[int, int], PairOutputs] = {}
    desired = []
    for j in range(n):
        if not avoiding[j]:
            desired.append(w[j])
            continue
        best: list[tuple[float, float, float] | None] = [None, None, None]
        for k in range(n):
            if k == j:
                continue
            prev = state.pairs.get((j, k), PairState())
            o, s = pair_step(
                params,
                robots[j],
                robots[k],
                prev,
                PairInputs(q[j], qd[j], q[k], qd[k], w[j]),
                tie_sign=1 if j < k else -1,
            )
            outs[(j, k)] = o
            new_pairs[(j, k)] = s
            key = max(o.danger[0], o.danger[2])
            for ax in range(3):
                if o.modified[ax]:
                    cand = (key, abs(o.delta[1]), o.w_kj[ax])
                    if best[ax] is None or cand[:2] < best[ax][:2]:
                        best[ax] = cand
        desired.append(
            tuple(w[j][ax] if best[ax] is None else best[ax][2] for ax in range(3))
        )
    return tuple(desired), outs, replace(state, pairs=new_pairs)


# --------------------------------------------------------------------------------------
# Axis dynamics for simulation
# --------------------------------------------------------------------------------------


def axis_step(
    q: float,
    qd: float,
    target: float,
    target_rate: float,
    v_max: float,
    a_max: float,
    dt: float,
) -> tuple[float, float]:
    """One cycle of a velocity/acceleration-limited follower of a desired value.

    Velocity command = feed-forward of the desired value's rate plus the fastest speed
    from which the axis can still stop at the target (sqrt(2 a e)), never more than the
    remaining error per cycle; then the acceleration limit; then the velocity limit.
    Semi-implicit Euler. Returns (q, qd) at t + dt.
    """  # noqa: D401
    e = target - q
    ae = abs(e)
    v_stop = min(math.sqrt(2.0 * a_max * ae), ae / dt)
    v_cmd = target_rate + (v_stop if e > 0.0 else -v_stop)
    if v_cmd > v_max:
        v_cmd = v_max
    elif v_cmd < -v_max:
        v_cmd = -v_max
    dv = v_cmd - qd
    lim = a_max * dt
    if dv > lim:
        dv = lim
    elif dv < -lim:
        dv = -lim
    qd_new = qd + dv
    return q + qd_new * dt, qd_new


def robot_step(
    robot: CylindricalRobot,
    q: tuple[float, float, float],
    qd: tuple[float, float, float],
    w: tuple[float, float, float],
    wd: tuple[float, float, float],
    dt: float,
) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """Advance the three axes of one robot by one cycle towards the desired vector w
    (rate wd), with its velocity/acceleration limits and hard position limits."""
    qn = [0.0, 0.0, 0.0]
    qdn = [0.0, 0.0, 0.0]
    for ax in range(3):
        lo, hi = robot.limits[ax]
        x, v = axis_step(
            q[ax], qd[ax], w[ax], wd[ax], robot.v_max[ax], robot.a_max[ax], dt
        )
        if x > hi:
            x, v = hi, 0.0
        elif x < lo:
            x, v = lo, 0.0
        qn[ax], qdn[ax] = x, v
    return (qn[0], qn[1], qn[2]), (qdn[0], qdn[1], qdn[2])
