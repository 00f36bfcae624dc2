"""The small exact QP of the sliding filter: the closest point of a polyhedron.

    u* = argmin ||u - u_d||²  s.t.  N u >= b          (u: k <= 6 variables)

This is REFERENCE §7's filtered twist after the metric change u = W v (see
`control.sliding`): one binding plane gives the projection onto it, two the
intersection line, more a cone; an empty polyhedron is reported as infeasible.

Solved exactly by the dual active-set method of Goldfarb & Idnani (Math. Programming
27, 1983) specialised to an identity Hessian: start at the unconstrained optimum
u_d, add the most violated constraint, take the primal step in the null space of the
active normals and the dual step along N_A⁺ n, and drop a constraint whose
multiplier would turn negative. Every iterate is the exact optimum of the
constraints added so far, the active normals stay linearly independent (a normal in
their span is handled by a dual-only step), so duplicate and degenerate constraints
are fine, and termination is finite. Infeasibility is detected exactly as the
method's "no step possible" case.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: Constraint violation accepted as satisfied (units of b, i.e. of u). The filter's
#: u is a twist in rad/s-equivalents; 1e-10 is ~1e-11 m/s at L = 0.1 m.
FEAS_TOL = 1e-10
#: A normal whose component outside the span of the active normals is below this
#: (relative to its norm) is treated as linearly dependent on them.
DEP_TOL = 1e-10

STATUS_OPTIMAL = "optimal"
STATUS_INFEASIBLE = "infeasible"
STATUS_MAX_ITER = "max_iterations"


@dataclass(frozen=True)
class QPResult:
    """Solution of `project_polyhedron`.

    u : (k,) the minimiser (u_d itself when nothing binds; the last iterate when
        infeasible — callers decide what to do then).
    active : (a,) int64 indices (into the rows of N) of the binding constraints at
        the optimum, a <= k, with linearly independent normals.
    multipliers : (a,) float64 >= 0, Lagrange multipliers of `active`
        (u* = u_d + N[active]ᵀ multipliers).
    status : "optimal" | "infeasible" | "max_iterations".
    iterations : int, constraint additions + drops.
    """

    u: np.ndarray
    active: np.ndarray
    multipliers: np.ndarray
    status: str
    iterations: int

    @property
    def feasible(self) -> bool:
        return self.status == STATUS_OPTIMAL


def project_polyhedron(
    u_d: np.ndarray, normals: np.ndarray, rhs: np.ndarray, max_iterations: int = 100
) -> QPResult:
    """Closest point to u_d (k,) of {u : normals @ u >= rhs}, exactly.

    normals : (m, k) float64 constraint rows (any scale; zero rows allowed: they are
    feasible iff rhs <= 0). rhs : (m,). Returns a `QPResult`.
    """
    u_d = np.asarray(u_d, dtype=np.float64).reshape(-1)
    k = u_d.shape[0]
    nrm = np.asarray(normals, dtype=np.float64).reshape(-1, k)
    b = np.asarray(rhs, dtype=np.float64).reshape(-1)
    m = nrm.shape[0]
    if b.shape[0] != m:
        raise ValueError(f"rhs: expected ({m},), got {b.shape}")
    empty = np.zeros(0, dtype=np.int64)
    if m == 0:
        return QPResult(u_d.copy(), empty, np.zeros(0), STATUS_OPTIMAL, 0)
    # unit rows: tolerances then mean the same for every constraint
    scale = np.sqrt((nrm * nrm).sum(axis=1))
    zero = scale < 1e-300
    if zero.any():
        if np.any(zero & (b > FEAS_TOL)):
            return QPResult(u_d.copy(), empty, np.zeros(0), STATUS_INFEASIBLE, 0)
        keep = np.flatnonzero(~zero)
        if keep.size == 0:  # only zero rows, all satisfied: nothing constrains u
            return QPResult(u_d.copy(), empty, np.zeros(0), STATUS_OPTIMAL, 0)
        nn = nrm[keep] / scale[keep, None]
        bb = b[keep] / scale[keep]
    else:
        keep = None
        nn = nrm / scale[:, None]
        bb = b / scale

    def _result(u: np.ndarray, act: list[int], lam: np.ndarray, status: str, it: int):
        idx = np.array(act, dtype=np.int64)
        return QPResult(u, idx if keep is None else keep[idx], lam.copy(), status, it)

    u = u_d.copy()
    act: list[int] = []  # rows of nn
    lam = np.zeros(0)
    it = 0
    while True:
        slack = nn @ u - bb
        if act:
            slack[act] = np.inf  # active ones hold with equality
        p = int(slack.argmin())
        if slack[p] >= -FEAS_TOL:
            return _result(u, act, lam, STATUS_OPTIMAL, it)
        n_p = nn[p]
        lam_p = 0.0  # multiplier of the constraint being added
        while True:  # step 2 of Goldfarb-Idnani until p is added
            it += 1
            if it > max_iterations:
                return _result(u, act, lam, STATUS_MAX_ITER, it)
            viol = bb[p] - float(n_p @ u)  # > 0 while p is violated
            if act:
                na = nn[act]  # (a, k)
                # r = N_A⁺ n_p (dual direction), z = n_p - N_Aᵀ r (primal direction)
                r = np.linalg.solve(na @ na.T, na @ n_p)
                z = n_p - na.T @ r
                zz = float(z @ z)
                t2 = viol / zz if zz > DEP_TOL**2 else np.inf
                pos = r > 1e-14
                if pos.any():
                    ratios = np.where(pos, lam / np.where(pos, r, 1.0), np.inf)
                    j = int(ratios.argmin())
                    t1 = float(ratios[j])
                else:
                    j, t1 = -1, np.inf
            else:  # nothing active: the step is along n_p alone, no dual direction
                r = None
                z = n_p
                zz = float(z @ z)
                t2 = viol / zz if zz > DEP_TOL**2 else np.inf
                j, t1 = -1, np.inf
            t = min(t1, t2)
            if not math.isfinite(t):
                return _result(u, act, lam, STATUS_INFEASIBLE, it)
            if math.isfinite(t2):
                u = u + t * z
            if r is not None:
                lam = lam - t * r
            lam_p += t
            if t2 <= t1:  # full step: p becomes active
                act.append(p)
                lam = np.concatenate((lam, (lam_p,)))
                break
            # partial step: drop the blocking constraint j and retry p
            del act[j]
            lam = np.concatenate((lam[:j], lam[j + 1 :]))
