"""The arcs of a contour the demo's tool point follows, and their legs.

A reachable stretch of an offset contour (`sim.replay_script`) is entered where a
descent is clear (`sim.reach.Approaches`), which need not be its start: from there it
is followed back (clockwise) to its first sample, then (over the part just followed,
adding nothing to the contour followed) counter-clockwise to its last, and back to the
lift nearest that end. Each such leg becomes one contour phase.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .reach import Waypoint


@dataclass(frozen=True)
class Leg:
    """One contour phase of an arc: from aim parameter s_start over length (aim
    polygon), CCW (1) or CW (-1), adding arc_m of tool path to the contour followed."""

    s_start: float
    length_aim: float
    direction: int
    arc_m: float
    s_samples: np.ndarray
    tilt_samples: np.ndarray
    path_m: float  # tool path length of the leg (offset contour)


@dataclass(frozen=True)
class Arc:
    contour: str
    object: int
    aim: np.ndarray
    z: float
    start: Waypoint  # via point above the entry
    low: Waypoint  # descent target
    end: Waypoint  # via point the lift goes to
    arc_m: float
    legs: tuple[Leg, ...]
    footprint: np.ndarray


def make_leg(s_aim, tilts, sel, length, direction, arc_m, i_from, path_m) -> Leg:
    return Leg(
        float(s_aim[i_from]),
        float(length),
        direction,
        arc_m,
        s_aim[sel],
        tilts[sel],
        float(path_m),
    )


def open_legs(b, pts, nrm, qs, tilts, z, idx, k_start, via, s_aim, ds, per_aim):
    """The legs of an open arc (samples idx, n of them) entered at idx[k_start]:
    clockwise back to its first sample, then (over the part just followed, adding
    nothing) counter-clockwise to its last, and back to the lift nearest that end (the
    entry's own via point is always one). Returns (legs, via point of the lift)."""
    n = len(idx)

    def span(k0, k1):  # tool path and aim length from sample k0 to k1 > k0
        return (
            float(ds[idx[k0:k1]].sum()),
            float((s_aim[idx[k1]] - s_aim[idx[k0]]) % per_aim),
        )

    legs = []
    if k_start > 0:  # back to the first sample, then return to the entry
        arc, la = span(0, k_start)
        sel = idx[: k_start + 1]
        legs.append(make_leg(s_aim, tilts, sel, la, -1, arc, idx[k_start], arc))
        if k_start < n - 1:
            legs.append(make_leg(s_aim, tilts, sel, la, 1, 0.0, idx[0], arc))
    if k_start < n - 1:
        arc, la = span(k_start, n - 1)
        legs.append(make_leg(s_aim, tilts, idx[k_start:], la, 1, arc, idx[k_start], arc))
        k_far, lo, step = n - 1, k_start, -1
    else:
        k_far, lo, step = 0, k_start, 1
    end, k_end = via, k_start
    for k in range(k_far, lo, step):  # the lift nearest the far end
        res, _ = b.approach(pts, nrm, qs, tilts, int(idx[k]), z, True)
        if res is not None:
            end, k_end = res[1], k
            break
    if k_end != k_far:  # back from the far end to the lift (adds nothing)
        k0, k1 = sorted((k_end, k_far))
        back, la = span(k0, k1)
        legs.append(
            make_leg(s_aim, tilts, idx[k0 : k1 + 1], la, step, 0.0, idx[k_far], back)
        )
    return legs, end
