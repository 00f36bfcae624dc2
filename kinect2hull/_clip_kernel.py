"""Compiled path clipping for `FreeSpace.clip` (numba, `cache=True`).

The numpy version samples every path at every step and classifies all samples at once
(projection, depth lookups, the owner rules), although most paths stop at their first
few samples: on the TUM desk frame that was ~0.2 s of the carved completion's 0.4 s.
This kernel walks each path sample by sample and stops at its first blocked one, with
the same rules (`FreeSpace._classify`, `FreeSpace.clip`); `clip_reference` keeps the
numpy version, and tests/test_freespace.py checks the two against each other.
`free_beyond` is the per-point test of `FreeSpace.free_unfiltered` (the Monte-Carlo
samples of `hull_samples`), checked against `free_unfiltered_reference`.
"""

from __future__ import annotations

import numpy as np
from numba import njit

MODE_FREE = 0
"""Stop at seen-free samples only."""
MODE_OWNER = 1
"""Also stop on seen surfaces of other objects and at holes outside the object."""
MODE_SWEEP = 2
"""A sweep: beyond the part's own pixels only through space hidden behind something
nearer (`own_part`)."""


@njit(cache=True)
def free_beyond(xc, intr, shape, depth, tol):  # pragma: no cover - compiled
    """(n,) bool: optical-frame points (n, 3) `xc` in front of `depth` (h*w,) at their
    pixel by more than the band `tol[0] + tol[1] * sigma_z(z)`: `FreeSpace._project`
    and the test of `free_unfiltered`, per point in numpy's order of operations."""
    n = xc.shape[0]
    h, w = shape[0], shape[1]
    fx, fy, cx, cy = intr[0], intr[1], intr[2], intr[3]
    out = np.zeros(n, dtype=np.bool_)
    for i in range(n):
        z = xc[i, 2]
        if not z > 1e-6:
            continue
        zs = max(z, 1e-6)
        u = np.rint(fx * xc[i, 0] / zs + cx)
        v = np.rint(fy * xc[i, 1] / zs + cy)
        if not ((u >= 0) and (u < w) and (v >= 0) and (v < h)):
            continue
        d = np.float64(depth[int(v) * w + int(u)])
        s = z - 0.4
        band = tol[0] + tol[1] * (0.0012 + 0.0019 * (s * s))
        out[i] = (d > 0) and (d > z + band)
    return out


@njit(cache=True)
def longest_path(a, b):  # pragma: no cover - compiled
    """The largest |b - a| over the rows of (m, 3) `a`, `b` (m >= 1): the same
    roundings as np.linalg.norm(b - a, axis=1).max(), NaN when any row has one."""
    longest = -1.0
    for i in range(a.shape[0]):
        d0 = b[i, 0] - a[i, 0]
        d1 = b[i, 1] - a[i, 1]
        d2 = b[i, 2] - a[i, 2]
        r = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        if np.isnan(r):
            return r
        if r > longest:
            longest = r
    return longest


@njit(cache=True)
def clip_ends(
    a,
    b,
    n,
    rot,
    trans,
    intr,
    shape,
    depth,
    raw,
    near,
    owner,
    own,
    owner_id,
    tol,
    mode,
    neutral,
):  # pragma: no cover - compiled
    """(m, 3) end points a + keep * (b - a) of the clipped paths (`clip_paths`' keep,
    the same roundings as numpy's a + keep[:, None] * (b - a))."""
    keep = clip_paths(
        a, b, n, rot, trans, intr, shape, depth, raw, near, owner, own, owner_id, tol,
        mode, neutral,
    )  # fmt: skip
    out = np.empty_like(a)
    for i in range(a.shape[0]):
        for j in range(3):
            out[i, j] = a[i, j] + keep[i] * (b[i, j] - a[i, j])
    return out


@njit(cache=True)
def clip_paths(
    a,
    b,
    n,
    rot,
    trans,
    intr,
    shape,
    depth,
    raw,
    near,
    owner,
    own,
    owner_id,
    tol,
    mode,
    neutral,
):
    """(m,) fraction of each path a -> b to keep (see module doc).

    a, b : (m, 3) float64 world; n : samples per path; rot, trans : camera2world
    rotation and translation; intr : (fx, fy, cx, cy); shape : (h, w); depth : (h*w,)
    min-filtered depth; raw : (h*w,) unfiltered depth; near : (h*w,) unfiltered depth
    with holes given their nearest valid neighbour (`FreeSpace.near`, sweeps only);
    owner : (h*w,) int32 object id
    + 1; own : (h*w,) bool part mask; tol : (tol_m, tol_sigma).
    """
    m = a.shape[0]
    h, w = shape[0], shape[1]
    fx, fy, cx, cy = intr[0], intr[1], intr[2], intr[3]
    keep = np.zeros(m)
    for i in range(m):
        first = n
        reached = n
        for k in range(n):
            t = (k + 1) / n
            x0 = a[i, 0] + t * (b[i, 0] - a[i, 0]) - trans[0]
            x1 = a[i, 1] + t * (b[i, 1] - a[i, 1]) - trans[1]
            x2 = a[i, 2] + t * (b[i, 2] - a[i, 2]) - trans[2]
            xc = x0 * rot[0, 0] + x1 * rot[1, 0] + x2 * rot[2, 0]
            yc = x0 * rot[0, 1] + x1 * rot[1, 1] + x2 * rot[2, 1]
            z = x0 * rot[0, 2] + x1 * rot[1, 2] + x2 * rot[2, 2]
            zs = max(z, 1e-6)
            u = np.rint(fx * xc / zs + cx)
            v = np.rint(fy * yc / zs + cy)
            ok = (z > 1e-6) and (u >= 0) and (u < w) and (v >= 0) and (v < h)
            blk = False
            mine = False
            if ok:
                f = int(v) * w + int(u)
                band = tol[0] + tol[1] * (0.0012 + 0.0019 * (z - 0.4) ** 2)
                d = depth[f]
                blk = (d > 0) and (d > z + band)
                if mode == MODE_SWEEP:
                    mine = own[f]
                    dn = near[f]
                    hidden = (dn > 0) and (dn < z - band)
                    if not mine and not hidden:
                        blk = True
                    if mine and k >= neutral:
                        blk = True
                elif mode == MODE_OWNER:
                    mine = owner[f] == owner_id + 1
                    dr = raw[f]
                    if not mine and dr > 0 and abs(dr - z) <= band:
                        blk = True
                    if not mine and dr <= 0:
                        blk = True
            if mode == MODE_SWEEP and not ok:
                blk = True  # outside the image nothing is seen hidden
            if blk:
                first = k
                break
            if mode == MODE_SWEEP and not mine and reached == n:
                reached = k  # behind an occluder before the path was stopped
        if first > 0:
            keep[i] = first / n
        if mode == MODE_SWEEP and reached >= first:
            keep[i] = 0.0  # a sweep that never got behind an occluder does not move
    return keep
