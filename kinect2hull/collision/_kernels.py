"""Compiled GJK / EPA kernels on vertex sets (numba, `cache=True`).

Every shape is handed to the kernels as its *core*: a (k, 3) vertex array whose convex
hull is the shape without its radius (a point, a segment, a polytope). The support
function of a core is the vertex of largest dot product, so termination can be
decided exactly by vertex indices rather than by tolerances. Radii are added by the
caller (`gjk.py`), which is exact for sphere-swept shapes.

Conventions (pair A, B; B is the hull in batched queries):
- `out[0]` signed core distance (metres), negative when the cores overlap;
- `out[1:4]` point on core A, `out[4:7]` point on core B;
- `out[7:10]` unit normal pointing from B toward A, so that
  `point_a - point_b == distance * normal` in both the separated and overlapping case.

References: Gilbert, Johnson, Keerthi 1988 (GJK); Montanari, Petrinic, Barbieri,
ACM TOG 2017 (signed-volumes sub-algorithm, S1D/S2D/S3D); van den Bergen 2001 and
Ericson 2005 ch. 9 (EPA, termination by repeated support points).
"""

from __future__ import annotations

import numpy as np
from numba import njit

STATUS_SEPARATED = 0  # GJK converged; cores disjoint or touching (distance >= 0)
STATUS_OVERLAP = 1  # cores overlap; depth from EPA (distance <= 0)
STATUS_MAX_ITERATIONS = 2  # an iteration bound was hit; result is the best bound reached
STATUS_SKIPPED = 3  # batched query: broadphase proved the pair beyond activation

# GJK stops when ||v||^2 - v.w <= _GJK_REL_TOL ||v||^2: the distance is then known to a
# relative 1e-13. For polytopes it usually stops earlier on a repeated support vertex.
_GJK_REL_TOL = 1e-13
# ||v|| below this fraction of the simplex size is "origin on the simplex" (float64
# rounding of the Minkowski points is ~1e-16 of their size).
_GJK_ZERO_REL = 1e-13
# EPA face growth accepted as converged, relative to the polytope size.
_EPA_REL_TOL = 1e-12
#: The broadphase skips a pair only when its lower bound exceeds activation_m by this
#: much: the bounds are rounded like any float64 result (~1e-16 of the coordinates),
#: so a pair at exactly the activation distance (e.g. touching with activation 0) is
#: still evaluated. 1 nm is far below any sensor or model resolution.
SKIP_SLACK_M = 1e-9


@njit(cache=True, inline="always")
def _support(verts, dx, dy, dz):
    best = -np.inf
    bi = 0
    for i in range(verts.shape[0]):
        s = verts[i, 0] * dx + verts[i, 1] * dy + verts[i, 2] * dz
        if s > best:
            best = s
            bi = i
    return bi


@njit(cache=True, inline="always")
def _cp(dst, i, src, j):
    dst[i, 0] = src[j, 0]
    dst[i, 1] = src[j, 1]
    dst[i, 2] = src[j, 2]


@njit(cache=True, inline="always")
def _cpo(dst, i, off, src, j):
    dst[i, off] = src[j, 0]
    dst[i, off + 1] = src[j, 1]
    dst[i, off + 2] = src[j, 2]


@njit(cache=True, inline="always")
def _s1d(W, i, j, lam):
    """Closest point of segment W[i]W[j] to the origin; writes lam, returns the mask."""
    tx = W[j, 0] - W[i, 0]
    ty = W[j, 1] - W[i, 1]
    tz = W[j, 2] - W[i, 2]
    tt = tx * tx + ty * ty + tz * tz
    if tt <= 0.0:
        lam[i] = 1.0
        return 1 << i
    u = -(W[i, 0] * tx + W[i, 1] * ty + W[i, 2] * tz) / tt
    if u <= 0.0:
        lam[i] = 1.0
        return 1 << i
    if u >= 1.0:
        lam[j] = 1.0
        return 1 << j
    lam[i] = 1.0 - u
    lam[j] = u
    return (1 << i) | (1 << j)


@njit(cache=True, inline="always")
def _point_dist2(W, lam, mask):
    x = 0.0
    y = 0.0
    z = 0.0
    for s in range(4):
        if mask & (1 << s):
            x += lam[s] * W[s, 0]
            y += lam[s] * W[s, 1]
            z += lam[s] * W[s, 2]
    return x * x + y * y + z * z


@njit(cache=True, inline="always")
def _same_sign(a, b):
    return (a > 0.0 and b > 0.0) or (a < 0.0 and b < 0.0)


@njit(cache=True)
def _s2d(W, i, j, k, lam, scr):
    """Signed-volumes S2D (Montanari 2017, alg. 3) on triangle W[i]W[j]W[k]."""
    e1x = W[j, 0] - W[i, 0]
    e1y = W[j, 1] - W[i, 1]
    e1z = W[j, 2] - W[i, 2]
    e2x = W[k, 0] - W[i, 0]
    e2y = W[k, 1] - W[i, 1]
    e2z = W[k, 2] - W[i, 2]
    nx = e1y * e2z - e1z * e2y
    ny = e1z * e2x - e1x * e2z
    nz = e1x * e2y - e1y * e2x
    nn = nx * nx + ny * ny + nz * nz
    if nn > 0.0:
        # projection of the origin onto the triangle's plane
        t = (W[i, 0] * nx + W[i, 1] * ny + W[i, 2] * nz) / nn
        px = t * nx
        py = t * ny
        pz = t * nz
        # project on the coordinate plane of largest area (cyclic axes keep the sign)
        ax = abs(nx)
        ay = abs(ny)
        az = abs(nz)
        if ax >= ay and ax >= az:
            a0, a1, mu = 1, 2, nx
        elif ay >= az:
            a0, a1, mu = 2, 0, ny
        else:
            a0, a1, mu = 0, 1, nz
        p = (px, py, pz)
        q0 = p[a0]
        q1 = p[a1]
        xi, yi = W[i, a0], W[i, a1]
        xj, yj = W[j, a0], W[j, a1]
        xk, yk = W[k, a0], W[k, a1]
        ci = (xj - q0) * (yk - q1) - (xk - q0) * (yj - q1)
        cj = (xk - q0) * (yi - q1) - (xi - q0) * (yk - q1)
        ck = (xi - q0) * (yj - q1) - (xj - q0) * (yi - q1)
        si = _same_sign(mu, ci)
        sj = _same_sign(mu, cj)
        sk = _same_sign(mu, ck)
        if si and sj and sk:
            lam[i] = ci / mu
            lam[j] = cj / mu
            lam[k] = ck / mu
            return (1 << i) | (1 << j) | (1 << k)
    else:
        si = False
        sj = False
        sk = False
    # origin's projection outside (or triangle degenerate): best of the edges whose
    # opposite vertex has a coordinate of the wrong sign
    best = np.inf
    best_mask = 0
    b0 = 0.0
    b1 = 0.0
    b2 = 0.0
    tmp = scr[0]
    for e in range(3):
        if e == 0:
            if si:
                continue
            u, v = j, k
        elif e == 1:
            if sj:
                continue
            u, v = k, i
        else:
            if sk:
                continue
            u, v = i, j
        for q in range(4):
            tmp[q] = 0.0
        m = _s1d(W, u, v, tmp)
        d2 = _point_dist2(W, tmp, m)
        if d2 < best:
            best = d2
            best_mask = m
            b0 = tmp[i]
            b1 = tmp[j]
            b2 = tmp[k]
    lam[i] = b0
    lam[j] = b1
    lam[k] = b2
    return best_mask


@njit(cache=True, inline="always")
def _vol(ax, ay, az, bx, by, bz, cx, cy, cz, dx, dy, dz):
    """6x signed volume of tetrahedron abcd."""
    ux, uy, uz = bx - ax, by - ay, bz - az
    vx, vy, vz = cx - ax, cy - ay, cz - az
    wx, wy, wz = dx - ax, dy - ay, dz - az
    return ux * (vy * wz - vz * wy) + uy * (vz * wx - vx * wz) + uz * (vx * wy - vy * wx)


@njit(cache=True, inline="always")
def _vol_rep(W, r):
    """6x signed volume of W[0..3] with vertex r replaced by the origin."""
    ax, ay, az = (0.0, 0.0, 0.0) if r == 0 else (W[0, 0], W[0, 1], W[0, 2])
    bx, by, bz = (0.0, 0.0, 0.0) if r == 1 else (W[1, 0], W[1, 1], W[1, 2])
    cx, cy, cz = (0.0, 0.0, 0.0) if r == 2 else (W[2, 0], W[2, 1], W[2, 2])
    dx, dy, dz = (0.0, 0.0, 0.0) if r == 3 else (W[3, 0], W[3, 1], W[3, 2])
    return _vol(ax, ay, az, bx, by, bz, cx, cy, cz, dx, dy, dz)


@njit(cache=True)
def _s3d(W, lam, scr):
    """Signed-volumes S3D (Montanari 2017, alg. 4) on tetrahedron W[0..3].

    lam_r = C_r / det with C_r the volume with vertex r replaced by the origin
    (Cramer's rule on [W; 1] lam = [0; 1]); all signs equal det's sign means the
    origin is inside. Otherwise only faces opposite a vertex of wrong sign are searched.
    """
    det = _vol(
        W[0, 0], W[0, 1], W[0, 2], W[1, 0], W[1, 1], W[1, 2],
        W[2, 0], W[2, 1], W[2, 2], W[3, 0], W[3, 1], W[3, 2],
    )  # fmt: skip
    c0 = _vol_rep(W, 0)
    c1 = _vol_rep(W, 1)
    c2 = _vol_rep(W, 2)
    c3 = _vol_rep(W, 3)
    s0 = _same_sign(det, c0)
    s1 = _same_sign(det, c1)
    s2 = _same_sign(det, c2)
    s3 = _same_sign(det, c3)
    if s0 and s1 and s2 and s3:
        lam[0] = c0 / det
        lam[1] = c1 / det
        lam[2] = c2 / det
        lam[3] = c3 / det
        return 15
    best = np.inf
    best_mask = 0
    tmp = scr[1]
    bl = scr[2]
    for q in range(4):
        bl[q] = 0.0
    for r in range(4):
        if r == 0:
            if s0:
                continue
            f0, f1, f2 = 1, 2, 3
        elif r == 1:
            if s1:
                continue
            f0, f1, f2 = 0, 2, 3
        elif r == 2:
            if s2:
                continue
            f0, f1, f2 = 0, 1, 3
        else:
            if s3:
                continue
            f0, f1, f2 = 0, 1, 2
        for q in range(4):
            tmp[q] = 0.0
        m = _s2d(W, f0, f1, f2, tmp, scr)
        d2 = _point_dist2(W, tmp, m)
        if d2 < best:
            best = d2
            best_mask = m
            for q in range(4):
                bl[q] = tmp[q]
    for q in range(4):
        lam[q] = bl[q]
    return best_mask


@njit(cache=True, inline="always")
def _gjk(A, B, max_iter, W, lam, scr, stop_lb, d0x=0.0, d0y=0.0, d0z=0.0):
    """GJK on cores A (na, 3), B (nb, 3). Returns (status, n_simplex, iterations).

    (d0x, d0y, d0z): optional warm-start direction from B toward A (e.g. from B's
    centre to A's point nearest it); the first simplex point is then the Minkowski
    support point in -d0 instead of A[0] - B[0], which saves iterations (all-pairs
    bench: ~25 % less time). Zero: the cold start.

    Workspace W (4, 12): per simplex point, columns 0-2 the Minkowski point w = a - b,
    3-5 a, 6-8 b, 10-11 the vertex indices of a and b (as floats, exact).
    On return the simplex holds n_simplex points with
    barycentric weights lam; status OVERLAP means the origin lies in (or within
    rounding of) the simplex, so the cores intersect or touch. Status SKIPPED: the
    lower bound v.w / |v| proved the distance larger than `stop_lb` (inf: never).
    """
    for s in range(4):
        lam[s] = 0.0
    ia0 = 0
    ib0 = 0
    if d0x != 0.0 or d0y != 0.0 or d0z != 0.0:
        ia0 = _support(A, -d0x, -d0y, -d0z)
        ib0 = _support(B, d0x, d0y, d0z)
    _cpo(W, 0, 3, A, ia0)
    _cpo(W, 0, 6, B, ib0)
    for c in range(3):
        W[0, c] = W[0, 3 + c] - W[0, 6 + c]
    W[0, 10] = ia0
    W[0, 11] = ib0
    lam[0] = 1.0
    n = 1
    vx, vy, vz = W[0, 0], W[0, 1], W[0, 2]
    vv = vx * vx + vy * vy + vz * vz
    it = 0
    while True:
        if it >= max_iter:
            return STATUS_MAX_ITERATIONS, n, it
        it += 1
        # size of the simplex for the "origin reached" test
        size2 = 0.0
        for s in range(n):
            q = W[s, 0] * W[s, 0] + W[s, 1] * W[s, 1] + W[s, 2] * W[s, 2]
            if q > size2:
                size2 = q
        if vv <= (_GJK_ZERO_REL * _GJK_ZERO_REL) * size2 or vv == 0.0:
            return STATUS_OVERLAP, n, it
        ia = _support(A, -vx, -vy, -vz)
        ib = _support(B, vx, vy, vz)
        wx = A[ia, 0] - B[ib, 0]
        wy = A[ia, 1] - B[ib, 1]
        wz = A[ia, 2] - B[ib, 2]
        dup = False
        for s in range(n):
            if W[s, 10] == ia and W[s, 11] == ib:
                dup = True
        vw = vx * wx + vy * wy + vz * wz
        if vw > 0.0 and vw * vw > stop_lb * stop_lb * vv:
            return STATUS_SKIPPED, n, it
        if dup or vv - vw <= _GJK_REL_TOL * vv:
            return STATUS_SEPARATED, n, it
        # append and reduce with signed volumes
        _cpo(W, n, 3, A, ia)
        _cpo(W, n, 6, B, ib)
        W[n, 0] = wx
        W[n, 1] = wy
        W[n, 2] = wz
        W[n, 10] = ia
        W[n, 11] = ib
        n += 1
        for s in range(4):
            lam[s] = 0.0
        if n == 2:
            mask = _s1d(W, 0, 1, lam)
        elif n == 3:
            mask = _s2d(W, 0, 1, 2, lam, scr)
        else:
            mask = _s3d(W, lam, scr)
        # compact the simplex to the kept vertices
        m = 0
        for s in range(n):
            if mask & (1 << s):
                if m != s:
                    for c in range(12):
                        W[m, c] = W[s, c]
                    lam[m] = lam[s]
                m += 1
        for s in range(m, 4):
            lam[s] = 0.0
        n = m
        nx = 0.0
        ny = 0.0
        nz = 0.0
        for s in range(n):
            nx += lam[s] * W[s, 0]
            ny += lam[s] * W[s, 1]
            nz += lam[s] * W[s, 2]
        nvv = nx * nx + ny * ny + nz * nz
        if n == 4:
            return STATUS_OVERLAP, n, it
        if nvv >= vv:
            # no progress: rounding floor reached; keep the better of the two
            vx, vy, vz, vv = nx, ny, nz, nvv
            return STATUS_SEPARATED, n, it
        vx, vy, vz, vv = nx, ny, nz, nvv


@njit(cache=True)
def _face_plane(V, a, b, c, cx, cy, cz, N, D, f):
    """Unit outward normal of triangle (a, b, c); flips winding away from (cx,cy,cz).

    Returns the possibly reordered (a, b, c) and False when the triangle is degenerate.
    """
    e1x = V[b, 0] - V[a, 0]
    e1y = V[b, 1] - V[a, 1]
    e1z = V[b, 2] - V[a, 2]
    e2x = V[c, 0] - V[a, 0]
    e2y = V[c, 1] - V[a, 1]
    e2z = V[c, 2] - V[a, 2]
    nx = e1y * e2z - e1z * e2y
    ny = e1z * e2x - e1x * e2z
    nz = e1x * e2y - e1y * e2x
    ln = np.sqrt(nx * nx + ny * ny + nz * nz)
    if ln <= 0.0:
        N[f, 0] = 0.0
        N[f, 1] = 0.0
        N[f, 2] = 0.0
        D[f] = np.inf
        return a, b, c, False
    nx /= ln
    ny /= ln
    nz /= ln
    if nx * (V[a, 0] - cx) + ny * (V[a, 1] - cy) + nz * (V[a, 2] - cz) < 0.0:
        nx, ny, nz = -nx, -ny, -nz
        b, c = c, b
    N[f, 0] = nx
    N[f, 1] = ny
    N[f, 2] = nz
    D[f] = nx * V[a, 0] + ny * V[a, 1] + nz * V[a, 2]
    return a, b, c, True


@njit(cache=True)
def _epa(A, B, W, n, max_iter, out, scr):
    """Penetration depth of overlapping cores from GJK's final simplex. Returns status.

    Writes `out` as described in the module docstring (distance = -depth <= 0).
    """
    maxv = max_iter + 4
    maxf = 2 * maxv + 8
    V = np.zeros((maxv, 3))
    VA = np.zeros((maxv, 3))
    VB = np.zeros((maxv, 3))
    VIA = np.zeros(maxv, np.int64)
    VIB = np.zeros(maxv, np.int64)
    for s in range(n):
        for c in range(3):
            V[s, c] = W[s, c]
            VA[s, c] = W[s, 3 + c]
            VB[s, c] = W[s, 6 + c]
        VIA[s] = int(W[s, 10])
        VIB[s] = int(W[s, 11])
    nv = n
    # scale for tolerances
    scale = 0.0
    for i in range(A.shape[0]):
        for c in range(3):
            scale = max(scale, abs(A[i, c]))
    for i in range(B.shape[0]):
        for c in range(3):
            scale = max(scale, abs(B[i, c]))
    ext = 0.0
    for s in range(nv):
        for c in range(3):
            ext = max(ext, abs(V[s, c]))
    tol = _EPA_REL_TOL * max(scale, 1e-300)

    # --- blow the simplex up to a tetrahedron (touching / degenerate GJK exits) ---
    dirs = np.zeros((14, 3))
    flat_normal = np.zeros(3)
    flat_normal[2] = 1.0
    while nv < 4:
        nd = 0
        if nv == 1:
            for c in range(3):
                dirs[nd, c] = 1.0
                nd += 1
                dirs[nd, c] = -1.0
                nd += 1
        elif nv == 2:
            tx = V[1, 0] - V[0, 0]
            ty = V[1, 1] - V[0, 1]
            tz = V[1, 2] - V[0, 2]
            # a vector not parallel to t
            if abs(tx) <= abs(ty) and abs(tx) <= abs(tz):
                ex, ey, ez = 1.0, 0.0, 0.0
            elif abs(ty) <= abs(tz):
                ex, ey, ez = 0.0, 1.0, 0.0
            else:
                ex, ey, ez = 0.0, 0.0, 1.0
            p1x, p1y, p1z = ty * ez - tz * ey, tz * ex - tx * ez, tx * ey - ty * ex
            p2x, p2y, p2z = ty * p1z - tz * p1y, tz * p1x - tx * p1z, tx * p1y - ty * p1x
            flat_normal[0], flat_normal[1], flat_normal[2] = p1x, p1y, p1z
            for k in range(6):
                ang = np.pi * k / 3.0
                ca = np.cos(ang)
                sa = np.sin(ang)
                dirs[nd, 0] = ca * p1x + sa * p2x
                dirs[nd, 1] = ca * p1y + sa * p2y
                dirs[nd, 2] = ca * p1z + sa * p2z
                nd += 1
        else:
            e1x, e1y, e1z = V[1, 0] - V[0, 0], V[1, 1] - V[0, 1], V[1, 2] - V[0, 2]
            e2x, e2y, e2z = V[2, 0] - V[0, 0], V[2, 1] - V[0, 1], V[2, 2] - V[0, 2]
            qx = e1y * e2z - e1z * e2y
            qy = e1z * e2x - e1x * e2z
            qz = e1x * e2y - e1y * e2x
            flat_normal[0], flat_normal[1], flat_normal[2] = qx, qy, qz
            dirs[0, 0], dirs[0, 1], dirs[0, 2] = qx, qy, qz
            dirs[1, 0], dirs[1, 1], dirs[1, 2] = -qx, -qy, -qz
            nd = 2
        best_gain = 0.0
        bia = -1
        bib = -1
        for k in range(nd):
            dx, dy, dz = dirs[k, 0], dirs[k, 1], dirs[k, 2]
            ln = np.sqrt(dx * dx + dy * dy + dz * dz)
            if ln <= 0.0:
                continue
            dx /= ln
            dy /= ln
            dz /= ln
            ia = _support(A, dx, dy, dz)
            ib = _support(B, -dx, -dy, -dz)
            wx = A[ia, 0] - B[ib, 0]
            wy = A[ia, 1] - B[ib, 1]
            wz = A[ia, 2] - B[ib, 2]
            # gain: extent beyond the current affine hull along this direction
            g = (wx - V[0, 0]) * dx + (wy - V[0, 1]) * dy + (wz - V[0, 2]) * dz
            if nv == 3:
                g = abs(g)
            if g > best_gain:
                best_gain = g
                bia = ia
                bib = ib
        if bia < 0 or best_gain <= tol:
            # The Minkowski difference of the cores is flat (e.g. two segments, a point
            # and a segment) and holds the origin: core depth is 0, normal off the flat.
            lnn = np.sqrt(flat_normal[0] ** 2 + flat_normal[1] ** 2 + flat_normal[2] ** 2)
            # witnesses: GJK's (already in out[1:7]); they coincide up to rounding
            out[0] = 0.0
            if lnn > 0.0:
                out[7] = flat_normal[0] / lnn
                out[8] = flat_normal[1] / lnn
                out[9] = flat_normal[2] / lnn
            else:
                out[7], out[8], out[9] = 0.0, 0.0, 1.0
            return STATUS_OVERLAP
        V[nv, 0] = A[bia, 0] - B[bib, 0]
        V[nv, 1] = A[bia, 1] - B[bib, 1]
        V[nv, 2] = A[bia, 2] - B[bib, 2]
        _cp(VA, nv, A, bia)
        _cp(VB, nv, B, bib)
        VIA[nv] = bia
        VIB[nv] = bib
        nv += 1

    # --- initial tetrahedron, faces oriented away from its centroid ---
    F = np.zeros((maxf, 3), np.int64)
    N = np.zeros((maxf, 3))
    D = np.full(maxf, np.inf)
    alive = np.zeros(maxf, np.bool_)
    cx = 0.25 * (V[0, 0] + V[1, 0] + V[2, 0] + V[3, 0])
    cy = 0.25 * (V[0, 1] + V[1, 1] + V[2, 1] + V[3, 1])
    cz = 0.25 * (V[0, 2] + V[1, 2] + V[2, 2] + V[3, 2])
    tri = ((0, 1, 2), (0, 3, 1), (0, 2, 3), (1, 3, 2))
    nf = 0
    for t in tri:
        a, b, c, good = _face_plane(V, t[0], t[1], t[2], cx, cy, cz, N, D, nf)
        F[nf, 0], F[nf, 1], F[nf, 2] = a, b, c
        alive[nf] = True
        nf += 1

    edges = np.zeros((3 * maxf, 2), np.int64)
    status = STATUS_MAX_ITERATIONS
    best_f = 0
    for _ in range(max_iter):
        best_f = -1
        bd = np.inf
        for f in range(nf):
            if alive[f] and D[f] < bd:
                bd = D[f]
                best_f = f
        if best_f < 0:
            break
        nx, ny, nz = N[best_f, 0], N[best_f, 1], N[best_f, 2]
        ia = _support(A, nx, ny, nz)
        ib = _support(B, -nx, -ny, -nz)
        wx = A[ia, 0] - B[ib, 0]
        wy = A[ia, 1] - B[ib, 1]
        wz = A[ia, 2] - B[ib, 2]
        dup = False
        for s in range(nv):
            if VIA[s] == ia and VIB[s] == ib:
                dup = True
        if dup or (wx * nx + wy * ny + wz * nz) - bd <= tol:
            status = STATUS_OVERLAP  # converged: face plane supports the difference
            break
        if nv >= maxv:
            break
        V[nv, 0], V[nv, 1], V[nv, 2] = wx, wy, wz
        _cp(VA, nv, A, ia)
        _cp(VB, nv, B, ib)
        VIA[nv] = ia
        VIB[nv] = ib
        # remove faces visible from w; collect their directed edges
        ne = 0
        for f in range(nf):
            if not alive[f]:
                continue
            a = F[f, 0]
            vis = (
                N[f, 0] * (wx - V[a, 0])
                + N[f, 1] * (wy - V[a, 1])
                + N[f, 2] * (wz - V[a, 2])
            )
            if vis > 0.5 * tol or f == best_f:
                alive[f] = False
                for e in range(3):
                    edges[ne, 0] = F[f, e]
                    edges[ne, 1] = F[f, (e + 1) % 3]
                    ne += 1
        # horizon = edges whose reverse was not removed; new faces keep their winding
        overflow = False
        for e in range(ne):
            u = edges[e, 0]
            v = edges[e, 1]
            interior = False
            for g in range(ne):
                if edges[g, 0] == v and edges[g, 1] == u:
                    interior = True
                    break
            if interior:
                continue
            slot = -1
            for f in range(nf):
                if not alive[f]:
                    slot = f
                    break
            if slot < 0:
                if nf >= maxf:
                    overflow = True
                    break
                slot = nf
                nf += 1
            F[slot, 0], F[slot, 1], F[slot, 2] = u, v, nv
            alive[slot] = True
            # plane from the winding (no re-orientation: the horizon fixes it)
            e1x, e1y, e1z = V[v, 0] - V[u, 0], V[v, 1] - V[u, 1], V[v, 2] - V[u, 2]
            e2x, e2y, e2z = wx - V[u, 0], wy - V[u, 1], wz - V[u, 2]
            qx = e1y * e2z - e1z * e2y
            qy = e1z * e2x - e1x * e2z
            qz = e1x * e2y - e1y * e2x
            ln = np.sqrt(qx * qx + qy * qy + qz * qz)
            if ln > 0.0:
                N[slot, 0], N[slot, 1], N[slot, 2] = qx / ln, qy / ln, qz / ln
                D[slot] = (qx * V[u, 0] + qy * V[u, 1] + qz * V[u, 2]) / ln
            else:
                N[slot, :] = 0.0
                D[slot] = np.inf  # sliver: never chosen, removed once visible
        nv += 1
        if overflow:
            status = STATUS_MAX_ITERATIONS
            break

    if best_f < 0:
        best_f = 0
    f = best_f
    d = max(D[f], 0.0) if np.isfinite(D[f]) else 0.0
    nx, ny, nz = N[f, 0], N[f, 1], N[f, 2]
    # barycentric coordinates of the origin's projection d*n on the face; a facet of
    # the difference may be split into coplanar triangles, and the projection lies in
    # only one of them: search the (near-)ties for it
    px, py, pz = d * nx, d * ny, d * nz
    a, b, c = F[f, 0], F[f, 1], F[f, 2]
    l = _barycentric(V, a, b, c, px, py, pz, scr)
    miss = _miss(V, a, b, c, l, px, py, pz)
    if miss > tol:
        for g in range(nf):
            if not alive[g] or g == f or abs(D[g] - D[f]) > 8.0 * tol:
                continue
            if N[g, 0] * nx + N[g, 1] * ny + N[g, 2] * nz < 1.0 - 1e-9:
                continue
            ga, gb, gc = F[g, 0], F[g, 1], F[g, 2]
            lg = _barycentric(V, ga, gb, gc, px, py, pz, scr)
            mg = _miss(V, ga, gb, gc, lg, px, py, pz)
            if mg < miss:
                miss = mg
                a, b, c, l = ga, gb, gc, lg
                if mg <= tol:
                    break
    for k in range(3):
        out[1 + k] = l[0] * VA[a, k] + l[1] * VA[b, k] + l[2] * VA[c, k]
        out[4 + k] = l[0] * VB[a, k] + l[1] * VB[b, k] + l[2] * VB[c, k]
    out[0] = -d
    # A - B crosses the face with outward normal n: A must move along -n to separate
    out[7], out[8], out[9] = -nx, -ny, -nz
    return status


@njit(cache=True)
def _miss(V, a, b, c, l, px, py, pz):
    """Distance between sum(l * V[abc]) and p."""
    qx = l[0] * V[a, 0] + l[1] * V[b, 0] + l[2] * V[c, 0] - px
    qy = l[0] * V[a, 1] + l[1] * V[b, 1] + l[2] * V[c, 1] - py
    qz = l[0] * V[a, 2] + l[1] * V[b, 2] + l[2] * V[c, 2] - pz
    return np.sqrt(qx * qx + qy * qy + qz * qz)


@njit(cache=True)
def _barycentric(V, a, b, c, px, py, pz, scr):
    """Clamped barycentric coordinates of p in triangle abc (closest point if outside)."""
    W3 = np.zeros((4, 3))
    for k in range(3):
        W3[0, k] = V[a, k]
        W3[1, k] = V[b, k]
        W3[2, k] = V[c, k]
    W3[0, 0] -= px
    W3[0, 1] -= py
    W3[0, 2] -= pz
    W3[1, 0] -= px
    W3[1, 1] -= py
    W3[1, 2] -= pz
    W3[2, 0] -= px
    W3[2, 1] -= py
    W3[2, 2] -= pz
    lam = np.zeros(4)
    _s2d(W3, 0, 1, 2, lam, scr)
    return lam


@njit(cache=True)
def core_distance(
    A, B, max_iter, ws, ws_lam, scr, out, stop_lb, d0x=0.0, d0y=0.0, d0z=0.0
):
    """Signed distance between cores A (na, 3) and B (nb, 3); fills out (10,).

    d0x, d0y, d0z : optional GJK warm-start direction (see `_gjk`).

    Returns (status, gjk_iterations). With status SKIPPED (distance proved > stop_lb)
    `out` is not filled.
    """
    status, n, it = _gjk(A, B, max_iter, ws, ws_lam, scr, stop_lb, d0x, d0y, d0z)
    if status == STATUS_SKIPPED:
        return status, it
    pax = 0.0
    pay = 0.0
    paz = 0.0
    pbx = 0.0
    pby = 0.0
    pbz = 0.0
    for s in range(n):
        pax += ws_lam[s] * ws[s, 3]
        pay += ws_lam[s] * ws[s, 4]
        paz += ws_lam[s] * ws[s, 5]
        pbx += ws_lam[s] * ws[s, 6]
        pby += ws_lam[s] * ws[s, 7]
        pbz += ws_lam[s] * ws[s, 8]
    out[1], out[2], out[3] = pax, pay, paz
    out[4], out[5], out[6] = pbx, pby, pbz
    if status == STATUS_OVERLAP:
        return _epa(A, B, ws, n, max_iter, out, scr), it
    dx, dy, dz = pax - pbx, pay - pby, paz - pbz
    d = np.sqrt(dx * dx + dy * dy + dz * dz)
    out[0] = d
    if d > 0.0:
        out[7], out[8], out[9] = dx / d, dy / d, dz / d
        if n == 3:
            # face contact: the simplex plane's normal is exact to rounding whatever
            # the distance, whereas (pa - pb) / d loses eps |W| / d
            e1x = ws[1, 0] - ws[0, 0]
            e1y = ws[1, 1] - ws[0, 1]
            e1z = ws[1, 2] - ws[0, 2]
            e2x = ws[2, 0] - ws[0, 0]
            e2y = ws[2, 1] - ws[0, 1]
            e2z = ws[2, 2] - ws[0, 2]
            qx = e1y * e2z - e1z * e2y
            qy = e1z * e2x - e1x * e2z
            qz = e1x * e2y - e1y * e2x
            lq = np.sqrt(qx * qx + qy * qy + qz * qz)
            if lq > 0.0:
                c = (qx * out[7] + qy * out[8] + qz * out[9]) / lq
                if abs(c) > 1.0 - 1e-6:
                    sg = 1.0 if c > 0.0 else -1.0
                    out[7], out[8], out[9] = sg * qx / lq, sg * qy / lq, sg * qz / lq
    else:
        out[7], out[8], out[9] = 0.0, 0.0, 1.0
    return status, it


@njit(cache=True)
def pair_distance(A, ra, B, rb, max_iter, out):
    """Signed distance of sphere-swept cores (A, ra), (B, rb); fills out (10,).

    Radii are removed exactly: the swept shapes' Minkowski difference is the cores'
    one dilated by ra + rb. Returns (status, iterations).
    """
    ws = np.zeros((4, 12))
    ws_lam = np.zeros(4)
    scr = np.zeros((4, 4))
    status, it = core_distance(A, B, max_iter, ws, ws_lam, scr, out, np.inf)
    _add_radii(out, ra, rb)
    return status, it


@njit(cache=True, inline="always")
def _add_radii(out, ra, rb):
    out[0] -= ra + rb
    for k in range(3):
        out[1 + k] -= ra * out[7 + k]
        out[4 + k] += rb * out[7 + k]


@njit(cache=True, inline="always")
def _seg_point_vec(p0, p1, cx, cy, cz):
    """Vector from point c to the nearest point of segment p0p1."""
    tx, ty, tz = p1[0] - p0[0], p1[1] - p0[1], p1[2] - p0[2]
    tt = tx * tx + ty * ty + tz * tz
    u = 0.0
    if tt > 0.0:
        u = ((cx - p0[0]) * tx + (cy - p0[1]) * ty + (cz - p0[2]) * tz) / tt
        u = min(max(u, 0.0), 1.0)
    return p0[0] + u * tx - cx, p0[1] + u * ty - cy, p0[2] + u * tz - cz


@njit(cache=True)
def _point_in_planes(planes, px, py, pz, out):
    """Exact depth of a point inside a polytope from its H-representation.

    planes (q, 4): unit outward normals n and offsets c, n.x + c <= 0 inside. Returns
    False (out untouched) when the point is outside some plane. The projection on the
    nearest plane lies on the hull (every other plane is at least as far), so it is the
    hull's witness point.
    """
    best = -np.inf
    bi = -1
    for q in range(planes.shape[0]):
        s = planes[q, 0] * px + planes[q, 1] * py + planes[q, 2] * pz + planes[q, 3]
        if s > 0.0:
            return False
        if s > best:
            best = s
            bi = q
    if bi < 0:
        return False
    out[0] = best
    out[1], out[2], out[3] = px, py, pz
    out[4] = px - best * planes[bi, 0]
    out[5] = py - best * planes[bi, 1]
    out[6] = pz - best * planes[bi, 2]
    # the way out of the hull is along the nearest facet's outward normal
    out[7], out[8], out[9] = planes[bi, 0], planes[bi, 1], planes[bi, 2]
    return True


@njit(cache=True)
def batch_query(
    hverts, hoff, hplanes, hpoff, hcenter, hradius, hlo, hhi, prims, prim_r,
    activation_m, max_iter, out_d, out_pa, out_pb, out_n, out_status,
):  # fmt: skip
    """Distances between every primitive (segment cores, (P, 2, 3), radii (P,)) and
    every hull (packed vertices hverts, offsets hoff (H+1,); packed planes hplanes,
    offsets hpoff, a hull without planes has none).

    A pair is reported (distance, witnesses, normal) iff its distance is <= activation_m,
    otherwise it reads status SKIPPED, distance +inf. Work is skipped only when a lower
    bound on its distance exceeds activation_m: first the larger of the bounding-sphere
    bound (segment-to-centre distance - radii) and the AABB-gap bound, then GJK's own
    lower bound v.w/|v| as it iterates; all are <= the true distance, so no pair
    closer than activation_m is ever skipped. A point core found inside a hull with
    planes gets its exact depth from the planes instead of EPA.
    """
    P = prims.shape[0]
    H = hoff.shape[0] - 1
    ws = np.zeros((4, 12))
    ws_lam = np.zeros(4)
    scr = np.zeros((4, 4))
    out = np.zeros(10)
    for p in range(P):
        seg = prims[p]
        r = prim_r[p]
        is_point = (
            seg[0, 0] == seg[1, 0] and seg[0, 1] == seg[1, 1] and seg[0, 2] == seg[1, 2]
        )
        core = seg[:1] if is_point else seg
        lo0 = min(seg[0, 0], seg[1, 0]) - r
        lo1 = min(seg[0, 1], seg[1, 1]) - r
        lo2 = min(seg[0, 2], seg[1, 2]) - r
        hi0 = max(seg[0, 0], seg[1, 0]) + r
        hi1 = max(seg[0, 1], seg[1, 1]) + r
        hi2 = max(seg[0, 2], seg[1, 2]) + r
        for h in range(H):
            # centre -> nearest segment point: the sphere bound and GJK's warm start
            qx, qy, qz = _seg_point_vec(
                seg[0], seg[1], hcenter[h, 0], hcenter[h, 1], hcenter[h, 2]
            )
            lb = np.sqrt(qx * qx + qy * qy + qz * qz) - hradius[h] - r
            g0 = max(hlo[h, 0] - hi0, lo0 - hhi[h, 0], 0.0)
            g1 = max(hlo[h, 1] - hi1, lo1 - hhi[h, 1], 0.0)
            g2 = max(hlo[h, 2] - hi2, lo2 - hhi[h, 2], 0.0)
            lb = max(lb, np.sqrt(g0 * g0 + g1 * g1 + g2 * g2))
            if lb > activation_m + SKIP_SLACK_M:
                out_d[p, h] = np.inf
                out_status[p, h] = STATUS_SKIPPED
                continue
            B = hverts[hoff[h] : hoff[h + 1]]
            inside = False
            if is_point and hpoff[h + 1] > hpoff[h]:
                inside = _point_in_planes(
                    hplanes[hpoff[h] : hpoff[h + 1]], seg[0, 0], seg[0, 1], seg[0, 2], out
                )
            if inside:
                st = STATUS_OVERLAP
            else:
                st, _ = core_distance(
                    core, B, max_iter, ws, ws_lam, scr, out,
                    activation_m + r + SKIP_SLACK_M, qx, qy, qz,
                )  # fmt: skip
            if st == STATUS_SKIPPED:
                out_d[p, h] = np.inf
                out_status[p, h] = STATUS_SKIPPED
                continue
            _add_radii(out, r, 0.0)
            if out[0] > activation_m:
                # reported iff within activation, whichever bound stopped it
                out_d[p, h] = np.inf
                out_status[p, h] = STATUS_SKIPPED
                continue
            out_d[p, h] = out[0]
            for k in range(3):
                out_pa[p, h, k] = out[1 + k]
                out_pb[p, h, k] = out[4 + k]
                out_n[p, h, k] = out[7 + k]
            out_status[p, h] = st


@njit(cache=True)
def query_all(
    hverts, hoff, hplanes, hpoff, hcenter, hradius, hlo, hhi,
    caps, cap_r, pts, pt_r, activation_m, max_iter,
):  # fmt: skip
    """`batch_query` for capsules (k, 2, 3) + radii (k,) and points (m, 3) + radii (m,),
    allocating its outputs (one compiled call per control cycle, no Python overhead).

    Returns (ok, distance, point_a, point_b, normal, status, nearest, nearest_d);
    ok is False (outputs undefined) when an input holds NaN/inf or a negative radius.
    """
    k = caps.shape[0]
    m = pts.shape[0]
    P = k + m
    H = hoff.shape[0] - 1
    prims = np.zeros((P, 2, 3))
    radii = np.zeros(P)
    ok = True
    for i in range(k):
        radii[i] = cap_r[i]
        for e in range(2):
            for c in range(3):
                prims[i, e, c] = caps[i, e, c]
    for i in range(m):
        radii[k + i] = pt_r[i]
        for c in range(3):
            prims[k + i, 0, c] = pts[i, c]
            prims[k + i, 1, c] = pts[i, c]
    for i in range(P):
        if not (radii[i] >= 0.0 and np.isfinite(radii[i])):
            ok = False
        for e in range(2):
            for c in range(3):
                if not np.isfinite(prims[i, e, c]):
                    ok = False
    out_d = np.full((P, H), np.inf)
    out_pa = np.full((P, H, 3), np.nan)
    out_pb = np.full((P, H, 3), np.nan)
    out_n = np.full((P, H, 3), np.nan)
    out_status = np.full((P, H), STATUS_SKIPPED, np.int8)
    nearest = np.full(P, -1, np.int64)
    nearest_d = np.full(P, np.inf)
    if not ok:
        return ok, out_d, out_pa, out_pb, out_n, out_status, nearest, nearest_d
    batch_query(
        hverts, hoff, hplanes, hpoff, hcenter, hradius, hlo, hhi, prims, radii,
        activation_m, max_iter, out_d, out_pa, out_pb, out_n, out_status,
    )  # fmt: skip
    for i in range(P):
        for h in range(H):
            if out_d[i, h] < nearest_d[i]:
                nearest_d[i] = out_d[i, h]
                nearest[i] = h
    return ok, out_d, out_pa, out_pb, out_n, out_status, nearest, nearest_d
