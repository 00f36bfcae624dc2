"""The robot self-filter in `batch`: each frame's joint state from a joint_states.csv.

The file is the one `kinect2hull live` plays with a recording
(`live.sources.read_joint_table`), by default `INPUT/joint_states.csv`, with either

- a header `t,q1,...,qn` (t in seconds): a frame's time is its TUM timestamp, or
  index / fps for the other layouts (as `live` plays them); a frame within
  JOINT_MATCH_S of a sample takes that sample, one between two samples at most
  JOINT_MAX_GAP_S apart the linear interpolation, any other frame has no joint state;
- a header `frame_id,q1,...,qn`: the row whose first entry is the frame's id.

A frame without a joint state is a failed frame (one line saying why), never guessed.
Each frame's q goes into its task hash, so changing the joint states recomputes
exactly the frames whose q changed. The filter is `live.selffilter.remove_robot`, the
same hook as `scan-to-hulls --robot R --q ...`.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .errors import ConfigError, DataError

JOINT_MATCH_S = 1e-3
"""A frame this close (s) to a joint-state sample takes that sample."""
JOINT_MAX_GAP_S = 0.25
"""Interpolate only between samples at most this far apart (s); a wider gap is no
joint state (a robot moves too far in it to be guessed)."""
JOINT_FILE = "joint_states.csv"
_TIME_KEYS = ("t", "t_s", "time", "stamp")
_ID_KEYS = ("frame_id", "frame")


@dataclass(frozen=True)
class BatchRobot:
    """`batch --robot`: which robot, where, and its joint states."""

    robot: str
    """"jaco" or "ur5" (kinect2hull.robots)."""
    base_xyz: tuple[float, float, float] | None = None
    """Base position in the world frame (m); None: the model's own base."""
    padding_m: float = 0.01
    """Self-filter padding (MoveIt's default)."""
    scale: float = 1.0
    """Self-filter scale (MoveIt's default)."""
    joint_states: str | None = None
    """The joint-state file; None: INPUT/joint_states.csv."""
    fps: float = 30.0
    """Frame rate giving the times of frames without timestamps (t column only)."""

    def __post_init__(self) -> None:
        if self.robot not in ("jaco", "ur5"):
            raise ConfigError(f"--robot: expected jaco or ur5, got {self.robot!r}")
        if not (np.isfinite(self.fps) and self.fps > 0):
            raise ConfigError(f"--fps: must be > 0, got {self.fps}")
        from .live.selffilter import SelfFilterConfig

        SelfFilterConfig(self.padding_m, self.scale)  # validates both

    def filter_doc(self) -> dict:
        """What the filter depends on (task hash and manifest), without q."""
        d = asdict(self)
        return {k: d[k] for k in ("robot", "base_xyz", "padding_m", "scale")}


def _view(doc: dict):
    from .live.selffilter import RobotInView

    base = None
    if doc.get("base_xyz") is not None:
        base = np.eye(4)
        base[:3, 3] = doc["base_xyz"]
    return RobotInView.named(doc["robot"], base)


def frame_joint_states(
    input_dir: Path, frames: list, cfg: BatchRobot
) -> dict[str, list[float] | str]:
    """frame_id -> its q (list of floats, rad) or the one-line reason it has none.

    A missing or malformed file, or one whose joint count is not the robot's, is a
    DataError for the whole batch (no frame could be filtered)."""
    from .live.sources import JointStream, frame_stamps, read_joint_table

    path = Path(cfg.joint_states) if cfg.joint_states else input_dir / JOINT_FILE
    if not path.is_file():
        raise DataError(
            f"{path}: joint states not found; --robot {cfg.robot} needs each frame's "
            "joint state (header t,q1,...,qn or frame_id,q1,...,qn)"
        )
    key, keys, q = read_joint_table(path)
    n = _view(cfg.filter_doc()).model.n_joints
    if q.shape[1] != n:
        raise DataError(
            f"{path}: {q.shape[1]} joint column(s), {cfg.robot} has {n} joints"
        )
    if not np.all(np.isfinite(q)):
        raise DataError(f"{path}: joint values must be finite")
    out: dict[str, list[float] | str] = {}
    if key.lower() in _ID_KEYS:
        rows: dict[str, np.ndarray] = {}
        for k, row in zip(keys, q, strict=True):
            if k in rows:
                raise DataError(f"{path}: frame id {k!r} appears twice")
            rows[k] = row
        for s in frames:
            hit = rows.get(s.frame_id)
            out[s.frame_id] = (
                hit.tolist()
                if hit is not None
                else f"no joint state for frame {s.frame_id} in {path}"
            )
        return out
    if key.lower() not in _TIME_KEYS:
        raise DataError(f"{path}: first column {key!r}: expected t (seconds) or frame_id")
    try:
        js = JointStream(np.array([float(k) for k in keys]), q, str(path))
    except ValueError:
        raise DataError(f"{path}: column {key!r} holds a non-number") from None
    for s, t in zip(frames, frame_stamps(input_dir, frames, cfg.fps), strict=True):
        out[s.frame_id] = _q_at(js, t, path)
    return out


def _q_at(js, t: float, path: Path) -> list[float] | str:
    near = int(np.argmin(np.abs(js.t - t)))
    if abs(js.t[near] - t) <= JOINT_MATCH_S:
        return js.q[near].tolist()
    if t < js.t[0] or t > js.t[-1]:
        return (
            f"no joint state at t = {t:.3f} s ({path} covers "
            f"{js.t[0]:.3f}-{js.t[-1]:.3f} s)"
        )
    i = int(np.searchsorted(js.t, t))
    gap = float(js.t[i] - js.t[i - 1])
    if gap > JOINT_MAX_GAP_S:
        return (
            f"no joint state at t = {t:.3f} s ({path}: samples {gap:.3f} s apart "
            f"around it, more than {JOINT_MAX_GAP_S} s)"
        )
    return js.at(t).tolist()


class CountingFilter:
    """The scan-to-hulls `robot_filter` hook at one q; `removed` counts its points."""

    def __init__(self, doc: dict, q: Any) -> None:
        from .live.selffilter import SelfFilterConfig

        self.view = _view(doc)
        self.q = np.asarray(q, dtype=np.float64)
        self.cfg = SelfFilterConfig(padding_m=doc["padding_m"], scale=doc["scale"])
        self.removed = 0

    def __call__(self, cloud):
        from .live.selffilter import remove_robot

        cloud, n = remove_robot(cloud, robot=self.view, q=self.q, cfg=self.cfg)
        self.removed += n
        return cloud, n
