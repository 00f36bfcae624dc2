"""Robot self-filter: capsule ray casting against geometry, arm pixels removed, pixels
next to the gripper kept (ground truth from the renderers)."""

from __future__ import annotations

import numpy as np
import pytest

from kinect2hull.camera import Camera
from kinect2hull.errors import ConfigError
from kinect2hull.live.render import capsule_depth
from kinect2hull.live.selffilter import RobotInView, SelfFilterConfig, self_filter_mask
from kinect2hull.robots import get_robot
from kinect2hull.robots.capsules import distance_to_segments
from kinect2hull.synth import SynthConfig, camera_for


def _cam() -> Camera:
    return Camera(160, 120, 131.25, 131.25, 79.5, 59.5)  # optical frame = world


def _backproject(cam: Camera, depth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    v, u = np.nonzero(depth > 0)
    z = depth[v, u]
    pts = np.stack([(u - cam.cx) * z / cam.fx, (v - cam.cy) * z / cam.fy, z], 1)
    return pts, np.stack([v, u], 1)


def test_capsule_depth_points_lie_on_the_capsule_surfaces():
    cam = _cam()
    rng = np.random.default_rng(3)
    segs = np.stack(
        [rng.uniform([-0.3, -0.2, 0.8], [0.3, 0.2, 1.6], (6, 3)),
         rng.uniform([-0.3, -0.2, 0.8], [0.3, 0.2, 1.6], (6, 3))], axis=1
    )  # fmt: skip
    segs[0, 1] = segs[0, 0]  # a ball
    rad = rng.uniform(0.02, 0.08, 6)
    depth, idx = capsule_depth(cam, segs, rad)
    pts, vu = _backproject(cam, depth)
    assert len(pts) > 500
    d = distance_to_segments(pts, segs[:, 0], segs[:, 1]) - rad[None, :]
    # each hit lies on the surface of the capsule it is labelled with, inside no other
    on = d[np.arange(len(pts)), idx[vu[:, 0], vu[:, 1]]]
    np.testing.assert_allclose(on, 0.0, atol=1e-5)
    assert d.min() > -1e-5
    # rays of pixels with no hit pass every capsule at more than its radius
    v, u = np.nonzero(depth == 0)
    rays = np.stack([(u - cam.cx) / cam.fx, (v - cam.cy) / cam.fy, np.ones(len(u))], 1)
    ts = np.linspace(0.5, 2.5, 400)
    samples = (rays[::40, None, :] * ts[None, :, None]).reshape(-1, 3)
    dm = distance_to_segments(samples, segs[:, 0], segs[:, 1]) - rad[None, :]
    assert dm.min() > -2e-3  # sampling step along the ray is 5 mm


def _scene_depth(cam, arm_segs, arm_rad, ball_c, ball_r, wall_z=1.6):
    """Exact depth of a wall, the arm's capsules and a ball; ids 0 wall, 1 arm, 2 ball."""
    w2c = cam.world2camera
    a_cam = arm_segs @ w2c[:3, :3].T + w2c[:3, 3]
    arm_d, _ = capsule_depth(cam, a_cam, arm_rad)
    bc = w2c[:3, :3] @ ball_c + w2c[:3, 3]
    ball_d, _ = capsule_depth(cam, np.array([[bc, bc]]), np.array([ball_r]))
    depth = np.full((cam.height, cam.width), wall_z)
    ids = np.zeros(depth.shape, dtype=int)
    for k, d in ((1, arm_d), (2, ball_d)):
        nearer = (d > 0) & (d < depth)
        depth[nearer] = d[nearer]
        ids[nearer] = k
    return depth, ids


def test_arm_removed_and_object_beside_the_gripper_kept():
    cam = camera_for(SynthConfig(width=320, height=240, fx=262.5, fy=262.5))
    robot = RobotInView.named("jaco")
    q = get_robot("jaco").configuration("home")
    segs, rad = robot.capsules_world(q)
    hand = segs[6]  # the hand capsule
    # a 3 cm ball whose surface is 2 cm beyond the padded arm (1 cm padding), beside
    # the hand and in view: march out from the hand centre along directions until the
    # gap is reached, keep the first direction whose line of sight is free
    ball_r, gap = 0.03, 0.01 + 0.02
    k = np.arange(200) + 0.5
    phi, th = np.arccos(1 - 2 * k / 200), np.pi * (1 + 5**0.5) * k
    dirs = np.stack([np.cos(th) * np.sin(phi), np.sin(th) * np.sin(phi), np.cos(phi)], 1)
    steps = np.arange(0.0, 0.4, 0.001)
    centre = None
    for dvec in dirs:
        c = hand.mean(axis=0) + steps[:, None] * dvec
        clear = (distance_to_segments(c, segs[:, 0], segs[:, 1]) - rad).min(axis=1)
        j = int(np.argmax(clear - ball_r >= gap))
        if clear[j] - ball_r < gap:
            continue
        los = cam.center_world + np.linspace(0, 1, 200)[:-20, None] * (
            c[j] - cam.center_world
        )
        sight = (distance_to_segments(los, segs[:, 0], segs[:, 1]) - rad).min()
        w2c = cam.world2camera
        u, v, _ = cam.project((w2c[:3, :3] @ c[j] + w2c[:3, 3])[None])
        inside = 20 < u[0] < cam.width - 20 and 20 < v[0] < cam.height - 20
        if sight > ball_r + 0.01 and inside:
            centre = c[j]
            break
    assert centre is not None
    depth, ids = _scene_depth(cam, segs, rad, centre, ball_r, wall_z=2.0)
    d_arm = (distance_to_segments(centre[None], segs[:, 0], segs[:, 1])[0] - rad).min()
    assert gap <= d_arm - ball_r <= gap + 0.002  # 2 cm beyond the padding, no more
    mask = self_filter_mask(depth, cam, segs, rad, SelfFilterConfig())
    assert (ids == 1).sum() > 300 and (ids == 2).sum() > 50
    assert mask[ids == 1].all()  # every arm pixel
    assert not mask[ids == 2].any()  # no pixel of the object beside the gripper
    # with 1 mm padding (exact surfaces: depth noise needs no more) the same holds
    m0 = self_filter_mask(depth, cam, segs, rad, SelfFilterConfig(padding_m=0.001))
    assert m0[ids == 1].all() and not m0[ids == 2].any()


def test_something_in_front_of_the_arm_is_kept():
    cam = _cam()
    segs = np.array([[[-0.2, 0.0, 1.2], [0.2, 0.0, 1.2]]])
    rad = np.array([0.05])
    depth, ids = _scene_depth(cam, segs, rad, np.array([0.0, 0.0, 0.9]), 0.03)
    mask = self_filter_mask(depth, cam, segs, rad)
    assert (ids == 2).sum() > 20
    assert not mask[ids == 2].any()
    assert mask[ids == 1].all()
    # the wall right behind the arm's edge, outside the padded capsule, is kept
    assert mask[ids == 0].mean() < 0.01


def test_rendered_frame_with_the_arm_meshes():
    """The synthetic Kinect with the JACO link meshes (or capsules when the meshes are
    not available): arm pixels removed, almost no object pixel."""
    from kinect2hull.live.scene import ARM_ID, LiveScene, LiveSceneConfig

    robot = RobotInView.named("jaco")
    scene = LiveScene(LiveSceneConfig(scenario="box-bottle-static"), robot=robot)
    q = get_robot("jaco").configuration("home")
    r = scene.render(0.0, q, np.random.default_rng(0))
    z = r.depth_raw / r.camera.depth_scale
    segs, rad = robot.capsules_world(q)
    mask = self_filter_mask(z, r.camera, segs, rad)
    arm = (r.hit_id == ARM_ID) & (z > 0)
    obj = (r.hit_id >= 0) & (r.hit_id < len(scene.scene.objects)) & (z > 0)
    assert arm.sum() > 2000 and obj.sum() > 5000
    assert mask[arm].mean() >= 0.995
    assert mask[obj].mean() <= 0.005


@pytest.mark.parametrize("shadow", [False, True])
def test_compiled_kernel_matches_the_numpy_reference(shadow):
    from kinect2hull.live.selffilter import self_filter_mask_reference

    cam = camera_for(SynthConfig(width=320, height=240, fx=262.5, fy=262.5))
    robot = RobotInView.named("jaco")
    model = get_robot("jaco")
    rng = np.random.default_rng(5)
    cfg = SelfFilterConfig(padding_m=0.015, scale=1.1, shadow=shadow)
    for _ in range(4):
        q = model.configuration("home") + rng.normal(0.0, 0.3, 6)
        segs, rad = robot.capsules_world(q)
        depth, _ = _scene_depth(cam, segs, rad, np.array([0.4, 0.0, 0.1]), 0.04)
        depth += rng.normal(0.0, 0.01, depth.shape)  # points in front, on and behind
        a = self_filter_mask(depth, cam, segs, rad, cfg)
        b = self_filter_mask_reference(depth, cam, segs, rad, cfg)
        assert a.sum() > 300
        assert np.count_nonzero(a != b) <= 3  # float32 rounding of the reference


def test_config_and_shape_errors():
    with pytest.raises(ConfigError, match="padding_m"):
        SelfFilterConfig(padding_m=-0.01)
    with pytest.raises(ConfigError, match="scale"):
        SelfFilterConfig(scale=0.0)
    cam = _cam()
    with pytest.raises(ValueError, match="does not match the camera"):
        self_filter_mask(np.zeros((10, 10)), cam, np.zeros((1, 2, 3)), np.ones(1))


def test_scan_to_hulls_with_the_robot_has_no_arm_hull(tmp_path):
    """Offline: scan-to-hulls with the robot self-filter on a frame with the arm in
    view (the hook `scan-to-hulls --robot jaco --q ...` uses)."""
    import functools

    from kinect2hull.config import FilterConfig, IngestConfig
    from kinect2hull.exchange.camera_json import write_camera
    from kinect2hull.exchange.images import write_depth_png
    from kinect2hull.live.run import arm_phantoms
    from kinect2hull.live.scene import LiveScene, LiveSceneConfig
    from kinect2hull.live.selffilter import remove_robot
    from kinect2hull.pipeline import resolve_frame, scan_to_hulls
    from kinect2hull.segment import SegmentConfig

    robot = RobotInView.named("jaco")
    scene = LiveScene(LiveSceneConfig(scenario="box-bottle-static"), robot=robot)
    q = get_robot("jaco").configuration("home")
    r = scene.render(0.0, q, np.random.default_rng(0))
    write_depth_png(tmp_path / "f" / "depth.png", r.depth_raw)
    write_camera(tmp_path / "f" / "camera.json", r.camera)
    inp = resolve_frame(tmp_path / "f")
    hook = functools.partial(remove_robot, robot=robot, q=q, cfg=SelfFilterConfig())
    found = {}
    for name, rf in (("plain", None), ("robot", hook)):
        s = scan_to_hulls(inp, tmp_path / name, IngestConfig(), FilterConfig(),
                          SegmentConfig(), 0, preview=False, robot_filter=rf)  # fmt: skip
        from kinect2hull.exchange.hulls_json import read_hulls

        hulls, _ = read_hulls(tmp_path / name / "hulls.json")
        found[name] = (s["objects"], arm_phantoms(hulls, robot, q))
    assert found["plain"][1] >= 1  # without the filter the arm becomes an obstacle
    assert found["robot"] == (len(scene.scene.objects), 0)


def test_scan_to_hulls_robot_needs_q(tmp_path):
    import subprocess
    import sys

    from kinect2hull.exchange.camera_json import write_camera
    from kinect2hull.exchange.images import write_depth_png

    write_depth_png(tmp_path / "depth.png", np.full((8, 8), 1000, dtype=np.uint16))
    write_camera(tmp_path / "camera.json", Camera(8, 8, 10.0, 10.0, 3.5, 3.5))
    p = subprocess.run(
        [sys.executable, "-m", "kinect2hull", "scan-to-hulls", str(tmp_path), "-o",
         str(tmp_path / "o"), "--robot", "jaco"],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert p.returncode == 2
    assert "--q: joint values are required" in p.stderr
