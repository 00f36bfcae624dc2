"""The tiny URDF chain evaluator (kinect2hull.exchange.urdf_chain)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from kinect2hull.errors import DataError
from kinect2hull.exchange.urdf_chain import (
    chain_joints,
    link_transform,
    parse_urdf,
    read_urdf,
    rpy_to_matrix,
)

TWO_LINK = """<robot name="two">
  <link name="a"/><link name="b"/><link name="c"/><link name="d"/>
  <joint name="j1" type="revolute"><parent link="a"/><child link="b"/>
    <origin xyz="0 0 1" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="2" velocity="3" effort="1"/></joint>
  <joint name="j2" type="prismatic"><parent link="b"/><child link="c"/>
    <origin xyz="1 0 0" rpy="1.5707963267948966 0 0"/><axis xyz="0 0 2"/>
    <limit lower="0" upper="0.5" velocity="0.1" effort="1"/></joint>
  <joint name="fix" type="fixed"><parent link="c"/><child link="d"/>
    <origin xyz="0 0 0.25"/></joint>
</robot>"""


def test_two_link_chain_by_hand():
    chain = parse_urdf(TWO_LINK)
    assert [j.name for j in chain_joints(chain, "a", "d")] == ["j1", "j2", "fix"]
    t = link_transform(chain, "a", "d", {"j1": np.pi / 2, "j2": 0.1})
    # j1 turns x onto y: the prismatic joint sits at (0, 1, 1); its z (after roll
    # π/2) is the old -y, turned by j1 onto +x; d is 0.1 + 0.25 along it
    np.testing.assert_allclose(t[:3, 3], [0.35, 1.0, 1.0], atol=1e-12)
    j1 = chain.joint("j1")
    assert (j1.lower, j1.upper, j1.velocity) == (-1.0, 2.0, 3.0)
    np.testing.assert_allclose(chain.joint("j2").axis, [0, 0, 1])


def test_rpy_is_fixed_axis_xyz():
    r, p, y = 0.1, 0.2, 0.3
    cx, sx, cy, sy, cz, sz = (
        np.cos(r),
        np.sin(r),
        np.cos(p),
        np.sin(p),
        np.cos(y),
        np.sin(y),
    )
    rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    np.testing.assert_allclose(rpy_to_matrix([r, p, y]), rz @ ry @ rx)


def test_reads_the_shipped_urdfs_with_collision_meshes():
    data = Path(__file__).parent / "data" / "robots"
    jaco = read_urdf(data / "kinova_j2n6s300" / "j2n6s300_flattened.urdf")
    # <joint> tags inside <transmission> are not joints
    assert len([j for j in jaco.joints if j.name == "j2n6s300_joint_1"]) == 1
    assert jaco.joint("j2n6s300_joint_1").type == "continuous"
    assert any(m.filename.endswith("arm.dae") for m in jaco.collision_meshes)
    ur5 = read_urdf(data / "ur5" / "ur5_flattened.urdf")
    assert {m.link for m in ur5.collision_meshes} >= {"upper_arm_link", "wrist_3_link"}


def test_errors():
    with pytest.raises(DataError, match="not valid XML"):
        parse_urdf("<robot")
    with pytest.raises(DataError, match="unknown type"):
        parse_urdf('<robot name="r"><joint name="j" type="ball"/></robot>')
    with pytest.raises(DataError, match="is not below"):
        chain_joints(parse_urdf(TWO_LINK), "c", "a")
    with pytest.raises(DataError, match="no joint 'x'"):
        parse_urdf(TWO_LINK).joint("x")
    with pytest.raises(DataError, match="cannot read URDF"):
        read_urdf("/nonexistent/robot.urdf")
