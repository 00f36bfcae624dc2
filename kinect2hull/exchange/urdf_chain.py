"""A tiny URDF kinematic-chain reader and evaluator (joints and collision meshes only).

Enough of URDF to check a robot model against its published description: joints
(`origin xyz/rpy`, `axis`, `type`, `limit`) and the `<collision>` meshes of each link.
It is a reference for tests and measuring tools, not a general URDF library: no
mimic joints, no xacro, no inertials.

Conventions (URDF spec): a joint's transform is `parent2child = origin · motion(q)`
where `motion` rotates by q about `axis` (revolute, continuous) or translates by q
along it (prismatic); `rpy` are fixed-axis roll-pitch-yaw, `R = Rz(yaw) Ry(pitch)
Rx(roll)`. Lengths in metres, angles in radians.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import DataError
from ..transforms import rotation_about_axis

_JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")


@dataclass(frozen=True)
class UrdfJoint:
    """One `<joint>`.

    name, type, parent, child : str, as in the file.
    origin : (4, 4) float64, parent2joint transform at q = 0 (metres).
    axis : (3,) float64, unit axis in the joint frame ([0, 0, 0] for fixed joints).
    lower, upper : float, position limits (rad or m); -inf/inf when absent or
        continuous.
    velocity : float, velocity limit (rad/s or m/s); inf when absent.
    """

    name: str
    type: str
    parent: str
    child: str
    origin: np.ndarray
    axis: np.ndarray
    lower: float
    upper: float
    velocity: float


@dataclass(frozen=True)
class UrdfMesh:
    """One `<collision>` (or `<visual>`) mesh of a link.

    link : str. filename : str, the URI as written. origin : (4, 4) link2mesh
    transform (mesh coordinates → link frame). scale : (3,) float64.
    """

    link: str
    filename: str
    origin: np.ndarray
    scale: np.ndarray


@dataclass(frozen=True)
class UrdfChain:
    """The parsed robot: joints by child link, and collision meshes."""

    name: str
    joints: tuple[UrdfJoint, ...]
    collision_meshes: tuple[UrdfMesh, ...]
    visual_meshes: tuple[UrdfMesh, ...]

    def joint(self, name: str) -> UrdfJoint:
        """The joint called `name`; DataError listing the joints if there is none."""
        for j in self.joints:
            if j.name == name:
                return j
        names = ", ".join(j.name for j in self.joints)
        raise DataError(f"URDF {self.name}: no joint {name!r} (joints: {names})")


def rpy_to_matrix(rpy: np.ndarray) -> np.ndarray:
    """(3, 3) rotation for URDF roll-pitch-yaw: `Rz(yaw) @ Ry(pitch) @ Rx(roll)`."""
    r, p, y = (float(v) for v in rpy)
    cr, sr, cp, sp, cy, sy = (
        np.cos(r),
        np.sin(r),
        np.cos(p),
        np.sin(p),
        np.cos(y),
        np.sin(y),
    )
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    return rz @ ry @ rx


def _floats(text: str | None, default: tuple[float, ...], what: str) -> np.ndarray:
    if text is None:
        return np.array(default, dtype=np.float64)
    try:
        vals = np.array([float(v) for v in text.split()], dtype=np.float64)
    except ValueError:
        raise DataError(f"URDF: {what} is not numeric: {text!r}") from None
    if vals.shape != (len(default),):
        raise DataError(f"URDF: {what} expects {len(default)} numbers, got {text!r}")
    return vals


def _origin(elem: ET.Element | None, what: str) -> np.ndarray:
    out = np.eye(4)
    if elem is None:
        return out
    out[:3, :3] = rpy_to_matrix(_floats(elem.get("rpy"), (0.0, 0.0, 0.0), f"{what} rpy"))
    out[:3, 3] = _floats(elem.get("xyz"), (0.0, 0.0, 0.0), f"{what} xyz")
    return out


def _meshes(root: ET.Element, tag: str) -> tuple[UrdfMesh, ...]:
    out = []
    for link in root.findall("link"):
        for el in link.findall(tag):
            mesh = el.find("geometry/mesh")
            if mesh is None:
                continue
            out.append(
                UrdfMesh(
                    link=link.get("name", ""),
                    filename=mesh.get("filename", ""),
                    origin=_origin(el.find("origin"), f"link {link.get('name')} {tag}"),
                    scale=_floats(mesh.get("scale"), (1.0, 1.0, 1.0), "mesh scale"),
                )
            )
    return tuple(out)


def parse_urdf(text: str) -> UrdfChain:
    """Parse URDF XML text into a UrdfChain; DataError on malformed joints."""
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise DataError(f"URDF: not valid XML ({exc})") from None
    if root.tag != "robot":
        raise DataError(f"URDF: root element is <{root.tag}>, expected <robot>")
    joints = []
    # only direct children: <transmission>/<gazebo> blocks also hold <joint> tags
    for el in root.findall("joint"):
        name = el.get("name", "")
        jtype = el.get("type", "")
        if jtype not in _JOINT_TYPES:
            raise DataError(f"URDF: joint {name!r} has unknown type {jtype!r}")
        parent, child = el.find("parent"), el.find("child")
        if parent is None or child is None:
            raise DataError(f"URDF: joint {name!r} lacks <parent> or <child>")
        axis = _floats(
            None if el.find("axis") is None else el.find("axis").get("xyz"),
            (1.0, 0.0, 0.0),
            f"joint {name} axis",
        )
        if jtype == "fixed":
            axis = np.zeros(3)
        else:
            norm = np.linalg.norm(axis)
            if norm == 0.0:
                raise DataError(f"URDF: joint {name!r} has a zero axis")
            axis = axis / norm
        lim = el.find("limit")
        lower, upper, vel = -np.inf, np.inf, np.inf
        if lim is not None:
            if jtype in ("revolute", "prismatic"):
                lower = float(lim.get("lower", "0"))
                upper = float(lim.get("upper", "0"))
            if lim.get("velocity") is not None:
                vel = float(lim.get("velocity"))
        joints.append(
            UrdfJoint(
                name=name,
                type=jtype,
                parent=parent.get("link", ""),
                child=child.get("link", ""),
                origin=_origin(el.find("origin"), f"joint {name} origin"),
                axis=axis,
                lower=lower,
                upper=upper,
                velocity=vel,
            )
        )
    return UrdfChain(
        name=root.get("name", ""),
        joints=tuple(joints),
        collision_meshes=_meshes(root, "collision"),
        visual_meshes=_meshes(root, "visual"),
    )


def read_urdf(path: str | Path) -> UrdfChain:
    """Read and parse a URDF file; DataError naming the file if it cannot be read."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise DataError(f"{path}: cannot read URDF ({exc.strerror})") from None
    try:
        return parse_urdf(text)
    except DataError as exc:
        raise DataError(f"{path}: {exc}") from None


def chain_joints(chain: UrdfChain, root: str, tip: str) -> tuple[UrdfJoint, ...]:
    """The joints from link `root` down to link `tip`, in order; DataError if unlinked."""
    by_child = {j.child: j for j in chain.joints}
    path = []
    link = tip
    while link != root:
        joint = by_child.get(link)
        if joint is None:
            raise DataError(f"URDF {chain.name}: link {tip!r} is not below {root!r}")
        path.append(joint)
        link = joint.parent
    return tuple(reversed(path))


def joint_motion(joint: UrdfJoint, value: float) -> np.ndarray:
    """(4, 4) joint-frame motion for one joint value (rad or m)."""
    out = np.eye(4)
    if joint.type in ("revolute", "continuous"):
        out[:3, :3] = rotation_about_axis(joint.axis, value)
    elif joint.type == "prismatic":
        out[:3, 3] = joint.axis * value
    elif joint.type == "fixed":
        pass
    else:
        raise DataError(
            f"URDF: joint {joint.name!r} of type {joint.type} is not supported"
        )
    return out


def link_transform(
    chain: UrdfChain, root: str, tip: str, joint_values: Mapping[str, float]
) -> np.ndarray:
    """(4, 4) tip2root transform (tip-frame coordinates → root frame) at `joint_values`.

    joint_values : joint name → value (rad or m); moving joints on the path that are
    missing count as 0.
    """
    out = np.eye(4)
    for joint in chain_joints(chain, root, tip):
        out = out @ joint.origin
        if joint.type != "fixed":
            out = out @ joint_motion(joint, float(joint_values.get(joint.name, 0.0)))
    return out
