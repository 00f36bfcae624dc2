"""What every velocity controller sees and returns: one interface for all three.

A controller is a module with `step(params, state, inputs) -> (outputs, state)` and
`initial_state(params, q)`. `params` is a frozen config plus the robot model,
`state` a frozen dataclass the caller threads through, `inputs` the joint values,
the operator's twist and the environment of that cycle.

Twists are (6,) rows [v; ω] in the robot base frame, v the velocity of the tool point
(m/s), ω the angular velocity (rad/s), as `robots.dh.jacobian` defines them. The
world frame of a scene is the base frame of the robot (the demo: JACO base, z up).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..collision import HullSet


def _frozen(a: Any, shape: tuple[int, ...] | None = None, name: str = "") -> np.ndarray:
    arr = np.array(a, dtype=np.float64)
    if shape is not None and arr.shape != shape:
        raise ValueError(f"{name}: expected shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: holds NaN or inf")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True)
class HalfSpace:
    """A planar obstacle: everything with `normal · x + offset < 0` is solid.

    normal : (3,) unit vector into the free side, world frame. offset : metres.
    exclude_links : link indices (0 = base) never checked against it (e.g. the base
        and shoulder of an arm mounted on the table).
    name : label used in the per-cycle report.
    polygon : (k, 3) convex polygon on the plane bounding it (a wall, a table top of
        hulls.json's "planes"), or None for an infinite plane. A bounded plane limits
        only points whose projection lies within the polygon grown by the activation
        distance.
    """

    normal: np.ndarray
    offset_m: float
    exclude_links: tuple[int, ...] = ()
    name: str = "plane"
    polygon: np.ndarray | None = None

    def __post_init__(self) -> None:
        n = _frozen(self.normal, (3,), "HalfSpace.normal")
        norm = float(np.linalg.norm(n))
        if not norm > 0:
            raise ValueError("HalfSpace.normal: must be non-zero")
        object.__setattr__(self, "normal", _frozen(n / norm))
        object.__setattr__(self, "offset_m", float(self.offset_m) / norm)
        if self.polygon is not None:
            poly = _frozen(np.asarray(self.polygon, dtype=np.float64).reshape(-1, 3))
            if len(poly) < 3:
                raise ValueError("HalfSpace.polygon: needs at least 3 vertices")
            object.__setattr__(self, "polygon", poly)

    def in_bounds(self, points: np.ndarray, margin_m: float) -> np.ndarray:
        """(n,) bool: points whose projection lies within the polygon grown by
        margin_m (all True for an infinite plane)."""
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        if self.polygon is None:
            return np.ones(len(pts), dtype=bool)
        from ..hulls import polygon_edge_distance

        return polygon_edge_distance(self.polygon, self.normal, pts) <= margin_m


def half_spaces(planes, exclude_links: tuple[int, ...] = (0, 1)) -> tuple[HalfSpace, ...]:
    """HalfSpaces of planar obstacles (`kinect2hull.hulls.PlanarObstacle`, e.g. a
    HullSet's `planes`), bounded by their polygons and named by their ids; the base and
    shoulder links (mounted on the support) are excluded as for `table`."""
    return tuple(
        HalfSpace(
            np.asarray(p.normal, dtype=np.float64),
            float(p.offset),
            tuple(exclude_links),
            str(p.id),
            np.asarray(p.polygon, dtype=np.float64),
        )
        for p in planes
    )


def table(height_m: float = 0.0, exclude_links: tuple[int, ...] = (0, 1)) -> HalfSpace:
    """The table top z = height_m as a half-space obstacle (world z up)."""
    return HalfSpace(np.array([0.0, 0.0, 1.0]), -float(height_m), exclude_links, "table")


@dataclass(frozen=True)
class VirtualZone:
    """A virtual object with up to six components (seed §3.2.1, "Objects").

    While the tool point is inside the axis-aligned box [lo, hi] (world, metres), the
    effector twist must satisfy `normals @ v >= 0` — e.g. rows ±e4, ±e5 forbid
    rotations about x and y so the effector stays upright in that zone.
    normals : (r, 6) rows in twist space [v; ω]. name : report label.
    """

    lo: np.ndarray
    hi: np.ndarray
    normals: np.ndarray
    name: str = "zone"

    def __post_init__(self) -> None:
        object.__setattr__(self, "lo", _frozen(self.lo, (3,), "VirtualZone.lo"))
        object.__setattr__(self, "hi", _frozen(self.hi, (3,), "VirtualZone.hi"))
        nrm = np.array(self.normals, dtype=np.float64).reshape(-1, 6)
        object.__setattr__(self, "normals", _frozen(nrm, None, "VirtualZone.normals"))


def upright_zone(lo: Any, hi: Any, name: str = "upright") -> VirtualZone:
    """A zone in which rotations about world x and y are forbidden."""
    rows = np.zeros((4, 6))
    rows[0, 3], rows[1, 3], rows[2, 4], rows[3, 4] = 1.0, -1.0, 1.0, -1.0
    return VirtualZone(np.asarray(lo, float), np.asarray(hi, float), rows, name)


@dataclass(frozen=True)
class Environment:
    """The obstacles of one cycle: hulls (world frame), planes and virtual zones."""

    hullset: HullSet | None = None
    planes: tuple[HalfSpace, ...] = ()
    zones: tuple[VirtualZone, ...] = ()


@dataclass(frozen=True)
class ControlInputs:
    """One cycle's inputs. q : (n,) joint values (rad). twist_cmd : (6,) operator's
    commanded twist [v; ω] (m/s, rad/s), base frame. env : the obstacles."""

    q: np.ndarray
    twist_cmd: np.ndarray
    env: Environment = field(default_factory=Environment)


@dataclass(frozen=True)
class ControlOutputs:
    """One cycle's result.

    qdot : (n,) joint velocities to send (rad/s), within the velocity limits.
    twist_filtered : (6,) the twist the controller asked for (sliding: v*).
    twist_executed : (6,) J(q) qdot, what the effector actually does.
    min_distance_m : smallest signed distance robot ↔ obstacles this cycle (+inf none).
    nearest_normal : (3,) world normal of that closest contact (hull → robot), zeros
        when none.
    active : labels of the limitations that bound the motion this cycle.
    n_candidates : limitations gathered (within their activation ranges).
    status : "ok" | "infeasible" | "stopped" | controller-specific word.
    scale : overall speed scale applied (velocity limits, servo scaling), 1 = none.
    sigma_min : smallest singular value of the scaled Jacobian (rows [v / L; ω]).
    """

    qdot: np.ndarray
    twist_filtered: np.ndarray
    twist_executed: np.ndarray
    min_distance_m: float
    nearest_normal: np.ndarray
    active: tuple[str, ...]
    n_candidates: int
    status: str
    scale: float
    sigma_min: float
    active_normals: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    """(a, 3) world normals of the active *obstacle* limitations (for metrics)."""

    @property
    def n_active(self) -> int:
        return len(self.active)
