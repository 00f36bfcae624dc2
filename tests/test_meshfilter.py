"""Self-filter with the URDF link meshes (live.meshfilter): compiled kernel = numpy
reference, the rendered arm removed, objects next to the hand kept, every link mesh
inside its padded polytope."""

from __future__ import annotations

import numpy as np
import pytest

from kinect2hull.errors import ConfigError
from kinect2hull.live.meshfilter import MeshSelfFilter, mesh_mask_reference
from kinect2hull.live.pipeline import LiveConfig, PrepareState, prepare
from kinect2hull.live.scene import ARM_ID, LiveScene, LiveSceneConfig, arm_mesh_poses
from kinect2hull.live.selffilter import RobotInView, SelfFilterConfig
from kinect2hull.live.sources import Frame
from kinect2hull.sim.replay import start_configuration


@pytest.fixture(scope="module")
def setup():
    robot = RobotInView.named("jaco")
    scene = LiveScene(LiveSceneConfig(scenario="box-bottle-static", arm_detail="full"),
                      robot=robot)  # fmt: skip
    model = robot.model
    qs = [model.configuration("home")]
    rng = np.random.default_rng(1)
    for obj in scene.scene.objects:  # the hand just above and beside each object
        c = np.asarray(obj.pose)[:3, 3]
        top = float(np.asarray(obj.mesh.vertices)[:, 2].max())
        for _ in range(2):
            off = rng.uniform([-0.1, -0.1, 0.04], [0.1, 0.1, 0.1])
            try:
                qs.append(start_configuration(model, c + [off[0], off[1], top + off[2]]))
            except ValueError:
                continue
    return robot, scene, qs, MeshSelfFilter(robot, "jaco")


def test_link_meshes_lie_inside_their_padded_polytopes(setup):
    robot, _, qs, flt = setup
    poses = arm_mesh_poses(flt.arm, qs[0], robot.model.base_transform)
    for k, (t, (_, _, v, _)) in enumerate(zip(poses, flt.arm[2], strict=True)):
        p = v @ t[:3, :3].T + t[:3, 3]  # world; the polytopes in a camera at identity
        eq = flt._planes[k, : flt._nplanes[k]]
        n = eq[:, :3] @ t[:3, :3].T
        d = eq[:, 3] - n @ t[:3, 3]
        # every vertex is at least the padding (1 cm) inside every plane
        assert np.max(p @ n.T + d) <= -0.01 + 1e-9


def test_mesh_filter_removes_the_arm_and_keeps_the_objects(setup):
    robot, scene, qs, flt = setup
    n_obj = len(scene.scene.objects)
    arm_n = arm_hit = obj_n = obj_hit = 0
    for k, q in enumerate(qs):
        r = scene.render(0.0, q, np.random.default_rng([2, k]))
        z = r.depth_raw / r.camera.depth_scale
        m = flt.mask(z, r.camera, q)
        if k < 2:  # the numpy reference tests every pixel against every link: slow
            np.testing.assert_array_equal(m, mesh_mask_reference(flt, z, r.camera, q))
        arm = (r.hit_id == ARM_ID) & (z > 0)
        obj = (r.hit_id >= 0) & (r.hit_id < n_obj) & (z > 0)
        arm_n += int(arm.sum())
        arm_hit += int((m & arm).sum())
        obj_n += int(obj.sum())
        obj_hit += int((m & obj).sum())
    assert len(qs) >= 4 and arm_n > 20000 and obj_n > 20000
    assert arm_hit / arm_n >= 0.995
    assert obj_hit / obj_n <= 0.005


def test_pipeline_uses_the_meshes_when_asked(setup):
    robot, scene, qs, _ = setup
    q = qs[1]
    r = scene.render(0.0, q, np.random.default_rng(9))
    f = Frame(0, 0.0, 0.0, r.depth_raw, r.camera, q=q)
    cap, _ = prepare(f, robot, PrepareState(), LiveConfig())
    meshes = LiveConfig(selffilter=SelfFilterConfig(geometry="meshes"))
    mesh, _ = prepare(f, robot, PrepareState(), meshes)
    arm = r.hit_id == ARM_ID
    # both remove the arm; the meshes hug it, so they remove fewer other pixels
    assert mesh.robot_mask[arm & (r.depth_raw > 0)].mean() >= 0.99
    assert (mesh.robot_mask & ~arm).sum() < (cap.robot_mask & ~arm).sum()


def test_meshes_need_a_robot_with_urdf_meshes():
    with pytest.raises(ConfigError, match="no URDF meshes"):
        MeshSelfFilter(RobotInView.named("ur5"), "ur5")
    with pytest.raises(ConfigError, match="geometry"):
        SelfFilterConfig(geometry="voxels")
