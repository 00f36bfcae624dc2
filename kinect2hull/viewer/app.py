"""The browser viewer on viser: a local web page with the cloud, hulls, planes, camera
and (for replays) the arm moving along its trajectory.

- hulls: transparent meshes, one colour per object (`mesh_formats.object_rgb`, the
  colours of the exports), ids as labels (toggle) and shown when a hull is clicked;
- cloud: coloured by object, at most `content.MAX_POINTS` points (said on the page);
- planes: the support (grey) and other planar obstacles; camera: its frustum;
- replay: the arm's URDF link meshes placed by the URDF's kinematics at each row of
  trajectory.csv, a time slider and a play button, the nearest robot <-> hull contact
  (segment along its normal) and the clearance;
- batch: a frame slider.
`serve` binds 127.0.0.1 by default and stops after `timeout_s`; `export_html` writes a
self-contained page (viser's recording with its client inlined) that opens offline.
"""

from __future__ import annotations

import contextlib
import logging
import sys
import time
from pathlib import Path

import numpy as np

from ..errors import ConfigError, DataError
from ..exchange.mesh_formats import object_rgb
from ..tftree import matrix_to_quat
from .content import Content, Frame

log = logging.getLogger("kinect2hull")

HULL_OPACITY = 0.45
# no shadows anywhere: software WebGL (and weak GPUs) stay responsive with 200 hulls
_JACO = (
    "kinova_j2n6s300/j2n6s300_flattened.urdf",
    "kinova_j2n6s300/meshes",
    "root",
    tuple(f"j2n6s300_joint_{i}" for i in range(1, 7)),
)


def robots_dir() -> Path:
    """Where robot URDFs and meshes are: $KINECT2HULL_ROBOTS or the package's own."""
    from ..robots.assets import robots_dir as _dir

    return _dir()


def _wxyz(rot: np.ndarray) -> tuple[float, float, float, float]:
    x, y, z, w = matrix_to_quat(rot)
    return (float(w), float(x), float(y), float(z))


def _rgb255(obj: int) -> tuple[int, int, int]:
    c = object_rgb(np.array([obj]))[0]
    return tuple(int(round(255 * v)) for v in c)  # type: ignore[return-value]


class _Arm:
    """The JACO's URDF link meshes and their poses at joint values q."""

    def __init__(self) -> None:
        import trimesh

        from ..exchange.urdf_chain import read_urdf
        from ..sim.replay import ReplayConfig, demo_model

        root = robots_dir()
        if not (root / _JACO[0]).is_file():
            raise DataError(
                f"{root / _JACO[0]}: JACO URDF not found (set KINECT2HULL_ROBOTS)"
            )
        self.chain = read_urdf(root / _JACO[0])
        self.model = demo_model(ReplayConfig())
        files = {p.stem.lower(): p for p in (root / _JACO[1]).iterdir()}
        self.meshes = []
        for m in self.chain.collision_meshes:
            stem = Path(m.filename).stem.lower()
            if stem not in files:
                raise DataError(f"{root / _JACO[1]}: no mesh file for {m.filename}")
            tm = trimesh.load(files[stem], force="mesh")
            v = np.asarray(tm.vertices, dtype=np.float64) * m.scale
            v = v @ m.origin[:3, :3].T + m.origin[:3, 3]  # mesh -> link frame
            self.meshes.append(
                (m.link, v.astype(np.float32), np.asarray(tm.faces, np.uint32))
            )

    def link_poses(self, q: np.ndarray) -> dict[str, np.ndarray]:
        from ..exchange.urdf_chain import link_transform

        values = dict(zip(_JACO[3], np.asarray(q, dtype=np.float64), strict=True))
        b2w = self.model.base_transform
        links = {link for link, _, _ in self.meshes}
        return {
            ln: b2w @ link_transform(self.chain, _JACO[2], ln, values) for ln in links
        }

    def nearest_contact(self, hulls, q: np.ndarray):
        """(distance, point on hull, point on robot) of the closest pair, or None."""
        from ..api import distances
        from ..robots import collision_geometry

        if not hulls:
            return None
        geo = collision_geometry(self.model, np.asarray(q, dtype=np.float64))
        caps = np.c_[np.asarray(geo.capsules).reshape(-1, 6), geo.radii]
        d = distances(hulls, np.asarray(geo.points).reshape(-1, 3), capsules=caps)
        i, j = np.unravel_index(np.argmin(d.distance), d.distance.shape)
        return float(d.distance[i, j]), d.point_hull[i, j], d.point_query[i, j]


class Viewer:
    """Builds the scene of `content` on a viser server and keeps its GUI state."""

    def __init__(self, server, content: Content) -> None:
        self.server, self.content = server, content
        self.scene = server.scene
        self._frame_nodes: list = []
        self._label_nodes: list = []
        self.shown_frame = -1
        self.arm = None
        self.link_handles: dict[str, list] = {}
        self.scene.set_up_direction("+z")
        # no environment map and no shadow maps: prefiltering the map alone keeps a
        # software-WebGL page (headless Chromium, VMs) busy ~20 s before it draws
        self.scene.configure_environment_map(hdri=None)
        self.scene.configure_default_lights(enabled=True, cast_shadow=False)
        self._gui()
        self.show_frame(0)
        if content.kind == "replay":
            self._add_arm()
        self._initial_camera(content.frames[0])

    # ------------------------------------------------------------------ frames
    def show_frame(self, k: int) -> None:
        """Replace the drawn hull set by frame k's."""
        for h in self._frame_nodes:
            h.remove()
        self._frame_nodes, self._label_nodes = [], []
        fr = self.content.frames[k]
        sc, nodes = self.scene, self._frame_nodes
        for i, (poly, kind) in enumerate(fr.planes):
            tri = np.array([[0, j, j + 1] for j in range(1, len(poly) - 1)], np.uint32)
            col = (
                (150, 150, 150) if kind == "support" else (185, 185, 185)
            )  # greys: no hue
            nodes.append(
                sc.add_mesh_simple(
                    f"/frame/planes/{i}_{kind}",
                    poly.astype(np.float32),
                    tri,
                    color=col,
                    opacity=0.35,
                    cast_shadow=False,
                    receive_shadow=False,
                    side="double",
                )
            )
        if fr.points is not None and len(fr.points):
            cols = np.array(
                [_rgb255(o) if o >= 0 else (128, 128, 128) for o in fr.point_objects],
                dtype=np.uint8,
            )
            nodes.append(
                sc.add_point_cloud(
                    "/frame/cloud", fr.points.astype(np.float32), cols, point_size=0.004
                )
            )
        for h in fr.hulls:
            mesh = sc.add_mesh_simple(
                f"/frame/hulls/{h.id}",
                h.vertices.astype(np.float32),
                np.asarray(h.faces, dtype=np.uint32),
                color=_rgb255(h.object),
                opacity=HULL_OPACITY,
                cast_shadow=False,
                receive_shadow=False,
                flat_shading=True,
                side="double",
            )
            mesh.on_click(lambda _e, hid=h.id: setattr(self.selected, "value", hid))
            lab = sc.add_label(
                f"/frame/ids/{h.id}",
                h.id,
                position=tuple(h.centroid),
                visible=self.show_ids.value,
            )
            nodes += [mesh, lab]
            self._label_nodes.append(lab)
        if fr.camera is not None:
            cam = fr.camera
            c2w = np.asarray(cam.camera2world)
            nodes.append(
                sc.add_camera_frustum(
                    "/frame/camera",
                    fov=float(2 * np.arctan(cam.height / (2 * cam.fy))),
                    aspect=cam.width / cam.height,
                    thickness=0.004,
                    scale=0.15,
                    color=(40, 40, 40),
                    wxyz=_wxyz(c2w[:3, :3]),
                    position=tuple(c2w[:3, 3]),
                )
            )
        self.shown_frame = k

    # ------------------------------------------------------------------ arm
    def _add_arm(self) -> None:
        try:
            self.arm = _Arm()
        except DataError as exc:
            self.content.notes.append(f"arm not drawn: {exc}")
            log.warning("view: arm not drawn: %s", exc)
            return
        for n, (link, v, f) in enumerate(self.arm.meshes):
            h = self.scene.add_mesh_simple(
                f"/robot/{link}/{n}", v, f, color=(165, 165, 175), cast_shadow=False
            )
            self.link_handles.setdefault(link, []).append(h)
        self.set_step(0)

    def set_step(self, i: int) -> None:
        """Place the arm at row i of the selected trajectory; draw its nearest contact."""
        if self.arm is None:
            return
        tr = self.content.trajectories[self.traj_index]
        i = int(np.clip(i, 0, len(tr.t_s) - 1))
        poses = self.arm.link_poses(tr.q[i])
        for link, hs in self.link_handles.items():
            t = poses[link]
            for h in hs:
                h.wxyz, h.position = _wxyz(t[:3, :3]), tuple(t[:3, 3])
        hit = self.arm.nearest_contact(
            self.content.frames[self.shown_frame].hulls, tr.q[i]
        )
        if hit is not None:
            d, ph, pr = hit
            self.scene.add_line_segments(
                "/contact/normal",
                np.array([[ph, pr]], np.float32),
                colors=(255, 40, 40),
                line_width=3.0,
            )
            self.scene.add_label(
                "/contact/clearance", f"clearance {d:.3f} m", position=tuple(pr)
            )
        if self.clearance is not None:
            self.clearance.value = (
                f"t = {tr.t_s[i]:.2f} s, clearance {tr.min_distance_m[i]:.3f} m (csv)"
            )

    # ------------------------------------------------------------------ GUI
    def _gui(self) -> None:
        gui, c = self.server.gui, self.content
        lines = [
            f"**{c.kind}**: `{c.source}`",
            f"{len(c.frames)} hull set(s), {len(c.frames[0].hulls)} hull(s) in the first",
        ] + [f"- {n}" for n in c.notes]
        self.info = gui.add_markdown("\n\n".join(lines))
        self.show_ids = gui.add_checkbox(
            "hull ids", initial_value=len(c.frames[0].hulls) <= 40
        )
        self.show_ids.on_update(
            lambda _e: [
                setattr(lb, "visible", self.show_ids.value) for lb in self._label_nodes
            ]
        )
        self.selected = gui.add_text("selected hull", initial_value="", disabled=True)
        self.clearance = None
        self.traj_index = 0
        if len(c.frames) > 1:
            sl = gui.add_slider(
                "frame", min=0, max=len(c.frames) - 1, step=1, initial_value=0
            )
            sl.on_update(lambda _e: self.show_frame(int(sl.value)))
            self.frame_slider = sl
        if c.kind == "replay":
            names = [t.controller for t in c.trajectories]
            dd = gui.add_dropdown("controller", options=names, initial_value=names[0])
            n = len(c.trajectories[0].t_s)
            self.time_slider = gui.add_slider(
                "time step", min=0, max=n - 1, step=1, initial_value=0
            )
            self.play = gui.add_button("play / pause")
            self.clearance = gui.add_text("clearance", initial_value="", disabled=True)
            self._playing = False

            def on_dd(_e):
                self.traj_index = names.index(dd.value)
                self.time_slider.max = len(c.trajectories[self.traj_index].t_s) - 1
                self.set_step(int(self.time_slider.value))

            dd.on_update(on_dd)
            self.time_slider.on_update(
                lambda _e: self.set_step(int(self.time_slider.value))
            )
            self.play.on_click(lambda _e: setattr(self, "_playing", not self._playing))

    def tick(self, dt_s: float) -> None:
        """Advance a playing replay by dt_s of trajectory time (called by `serve`)."""
        if self.content.kind != "replay" or not getattr(self, "_playing", False):
            return
        tr = self.content.trajectories[self.traj_index]
        step = max(1, int(round(dt_s / max(float(np.median(np.diff(tr.t_s))), 1e-3))))
        nxt = int(self.time_slider.value) + step
        self.time_slider.value = 0 if nxt >= len(tr.t_s) else nxt

    def _initial_camera(self, fr: Frame) -> None:
        pts = [h.vertices for h in fr.hulls] or [np.zeros((1, 3))]
        allp = np.concatenate(pts)
        center = 0.5 * (allp.min(0) + allp.max(0))
        ext = max(float(np.linalg.norm(allp.max(0) - allp.min(0))), 0.3)
        if fr.camera is not None:  # a little behind the sensor, frustum in view
            eye = np.asarray(fr.camera.camera2world)[:3, 3]
            pos = center + 1.35 * (eye - center) + np.array([0.0, 0.0, 0.15])
        else:
            pos = center + ext * np.array([1.2, -1.2, 1.0])
        self.server.initial_camera.position = tuple(pos)
        self.server.initial_camera.look_at = tuple(center)


def _server(host: str, port: int):
    try:
        import viser
    except ImportError:  # pragma: no cover - a dependency; say how to get it
        raise ConfigError("kinect2hull view needs viser: pip install viser") from None
    # viser prints its banner on stdout even when not verbose; stdout is for --json
    with contextlib.redirect_stdout(sys.stderr):
        return viser.ViserServer(host=host, port=port, verbose=False)


def serve(
    content: Content,
    host: str = "127.0.0.1",
    port: int = 8080,
    timeout_s: float = 3600.0,
    on_ready=None,
) -> None:
    """Serve the viewer until `timeout_s` has passed or Ctrl-C. `on_ready(url)` is called
    once the scene is built."""
    server = _server(host, port)
    try:
        viewer = Viewer(server, content)
        url = f"http://{host}:{server.get_port()}"
        if on_ready is not None:
            on_ready(url)
        t_end = time.monotonic() + timeout_s
        last = time.monotonic()
        while time.monotonic() < t_end:
            time.sleep(0.05)
            now = time.monotonic()
            viewer.tick(now - last)
            last = now
    finally:
        with contextlib.redirect_stdout(sys.stderr):
            server.stop()


def export_html(content: Content, path: str | Path, max_steps: int = 300) -> Path:
    """Write a self-contained HTML recording of the scene (replays animate the arm over
    at most `max_steps` rows; batches step through the frames)."""
    from ..exchange.atomic import write_text_atomic

    server = _server("127.0.0.1", 0)
    try:
        viewer = Viewer(server, content)
        rec = server.get_scene_serializer()
        if content.kind == "replay" and viewer.arm is not None:
            tr = content.trajectories[0]
            rows = np.unique(
                np.linspace(0, len(tr.t_s) - 1, min(max_steps, len(tr.t_s))).astype(int)
            )
            for a, b in zip(rows[:-1], rows[1:], strict=True):
                viewer.set_step(int(b))
                rec.insert_sleep(float(tr.t_s[b] - tr.t_s[a]))
        elif len(content.frames) > 1:
            for k in range(1, len(content.frames)):
                rec.insert_sleep(1.0)
                viewer.show_frame(k)
        rec.insert_sleep(1.0)
        html = rec.as_html()
    finally:
        with contextlib.redirect_stdout(sys.stderr):
            server.stop()
    return write_text_atomic(path, html)


__all__ = ["Viewer", "export_html", "robots_dir", "serve"]
