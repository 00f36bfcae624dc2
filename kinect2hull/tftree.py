"""A transform tree as ROS's tf2 keeps it: static and time-stamped parent->child edges.

An edge `parent -> child` holds `child2parent` (ROS `TransformStamped`: header.frame_id
is the parent, the transform maps child-frame coordinates into the parent frame).
`lookup(target, source, t_ns)` composes the edges between two frames of one tree into
`source2target`. Time-stamped edges are interpolated between the two samples that
bracket `t_ns` (linear translation, quaternion slerp), as tf2 does; a time outside an
edge's samples is an error (tf2 refuses to extrapolate), never a guess. Static edges
hold at every time. Frame names are compared without a leading "/" (ROS 1 style).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .errors import DataError


def _name(frame: str) -> str:
    return str(frame).lstrip("/")


def quat_to_matrix(q_xyzw: np.ndarray) -> np.ndarray:
    """(3, 3) rotation of a quaternion [x, y, z, w] (normalised first)."""
    x, y, z, w = np.asarray(q_xyzw, dtype=np.float64) / np.linalg.norm(q_xyzw)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def matrix_to_quat(rot: np.ndarray) -> np.ndarray:
    """Quaternion [x, y, z, w] (w >= 0) of a (3, 3) rotation (Shepperd's method)."""
    m = np.asarray(rot, dtype=np.float64)
    tr = np.trace(m)
    if tr > 0:
        s = 2.0 * np.sqrt(tr + 1.0)
        q = [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s,
             0.25 * s]  # fmt: skip
    else:
        i = int(np.argmax(np.diag(m)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + m[i, i] - m[j, j] - m[k, k])
        q = [0.0, 0.0, 0.0, (m[k, j] - m[j, k]) / s]
        q[i] = 0.25 * s
        q[j] = (m[j, i] + m[i, j]) / s
        q[k] = (m[k, i] + m[i, k]) / s
    q = np.array(q)
    return q if q[3] >= 0 else -q


def slerp(q0: np.ndarray, q1: np.ndarray, u: float) -> np.ndarray:
    """Spherical interpolation of unit quaternions [x, y, z, w], u in [0, 1]."""
    q0 = np.asarray(q0, dtype=np.float64) / np.linalg.norm(q0)
    q1 = np.asarray(q1, dtype=np.float64) / np.linalg.norm(q1)
    dot = float(q0 @ q1)
    if dot < 0:  # the shorter arc
        q1, dot = -q1, -dot
    if dot > 0.9995:  # nearly equal: normalised lerp is exact to ~1e-7 rad
        q = q0 + u * (q1 - q0)
        return q / np.linalg.norm(q)
    theta = np.arccos(dot)
    return (np.sin((1 - u) * theta) * q0 + np.sin(u * theta) * q1) / np.sin(theta)


def _transform(translation: np.ndarray, q_xyzw: np.ndarray) -> np.ndarray:
    out = np.eye(4)
    out[:3, :3] = quat_to_matrix(q_xyzw)
    out[:3, 3] = translation
    return out


@dataclass
class _Edge:
    parent: str
    static: bool
    times: list[int] = field(default_factory=list)
    translations: list[np.ndarray] = field(default_factory=list)
    quats: list[np.ndarray] = field(default_factory=list)


class TfTree:
    """Edges added with `add(parent, child, t_ns, translation, quat, static)`."""

    def __init__(self) -> None:
        self._edges: dict[str, _Edge] = {}
        self._sorted = True

    def add(
        self,
        parent: str,
        child: str,
        t_ns: int,
        translation: np.ndarray,
        quat_xyzw: np.ndarray,
        static: bool = False,
    ) -> None:
        """Add one sample of edge parent -> child (translation metres, unit quat)."""
        parent, child = _name(parent), _name(child)
        if parent == child:
            raise DataError(f"transform {parent} -> {child}: a frame is its own parent")
        edge = self._edges.get(child)
        if edge is None or (static and not edge.static):
            # a static edge replaces time-stamped samples of the same edge (tf2 keeps
            # static and dynamic edges apart; a frame with both is a recording error
            # that tf2 resolves the same way for lookups)
            edge = self._edges[child] = _Edge(parent, static)
        elif edge.parent != parent:
            raise DataError(
                f"frame {child!r} has two parents ({edge.parent!r} and {parent!r})"
            )
        if edge.static and not static:
            return  # the static edge stands (see above)
        t = np.asarray(translation, dtype=np.float64).reshape(3)
        q = np.asarray(quat_xyzw, dtype=np.float64).reshape(4)
        if not (np.isfinite(t).all() and np.isfinite(q).all() and np.linalg.norm(q) > 0):
            raise DataError(f"transform {parent} -> {child}: NaN, inf or zero quaternion")
        if edge.static:  # one value at all times; the latest wins, as in tf2
            edge.translations, edge.quats = [t], [q]
        else:
            edge.times.append(int(t_ns))
            edge.translations.append(t)
            edge.quats.append(q)
        self._sorted = False

    @property
    def frames(self) -> set[str]:
        return set(self._edges) | {e.parent for e in self._edges.values()}

    def _sort(self) -> None:
        if self._sorted:
            return
        for e in self._edges.values():
            if not e.static and len(e.times) > 1:
                order = np.argsort(np.asarray(e.times), kind="stable")
                e.times = [e.times[i] for i in order]
                e.translations = [e.translations[i] for i in order]
                e.quats = [e.quats[i] for i in order]
        self._sorted = True

    def chain(self, frame: str) -> list[str]:
        """[frame, its parent, ..., the root]."""
        out = [_name(frame)]
        while out[-1] in self._edges:
            out.append(self._edges[out[-1]].parent)
            if len(out) > len(self._edges) + 1:
                raise DataError(f"transform tree has a cycle through {frame!r}")
        return out

    def root(self, frame: str) -> str:
        """The root of the tree holding `frame`."""
        return self.chain(frame)[-1]

    def _edge_at(self, child: str, t_ns: int) -> np.ndarray:
        e = self._edges[child]
        if e.static:
            return _transform(e.translations[-1], e.quats[-1])
        times = e.times
        if not times[0] <= t_ns <= times[-1]:
            raise DataError(
                f"no transform {e.parent} -> {child} at t = {t_ns * 1e-9:.9f} s "
                f"(recorded from {times[0] * 1e-9:.9f} to {times[-1] * 1e-9:.9f} s; "
                "not extrapolated)"
            )
        j = int(np.searchsorted(times, t_ns, side="left"))
        if times[j] == t_ns:
            return _transform(e.translations[j], e.quats[j])
        t0, t1 = times[j - 1], times[j]
        u = (t_ns - t0) / (t1 - t0)
        trans = (1 - u) * e.translations[j - 1] + u * e.translations[j]
        return _transform(trans, slerp(e.quats[j - 1], e.quats[j], u))

    def _to_root(self, frame: str, t_ns: int) -> tuple[str, np.ndarray]:
        out = np.eye(4)
        chain = self.chain(frame)
        for child in chain[:-1]:
            out = self._edge_at(child, t_ns) @ out
        return chain[-1], out

    def lookup(self, target: str, source: str, t_ns: int) -> np.ndarray:
        """(4, 4) source2target at time t_ns; DataError when the frames are not
        connected or a time-stamped edge on the way has no sample around t_ns."""
        self._sort()
        target, source = _name(target), _name(source)
        known = self.frames
        for f in (source, target):
            if f not in known:
                raise DataError(
                    f"frame {f!r} is not in the transform tree (frames: "
                    f"{', '.join(sorted(known)) or 'none'})"
                )
        r_s, s2r = self._to_root(source, t_ns)
        r_t, t2r = self._to_root(target, t_ns)
        if r_s != r_t:
            raise DataError(
                f"frames {source!r} and {target!r} are in unconnected trees (roots "
                f"{r_s!r}, {r_t!r})"
            )
        r2t = np.eye(4)
        r2t[:3, :3] = t2r[:3, :3].T
        r2t[:3, 3] = -t2r[:3, :3].T @ t2r[:3, 3]
        return r2t @ s2r
