"""The CoACD path: completed object -> watertight voxel mesh -> CoACD parts -> hulls.

CoACD (Wei et al., SIGGRAPH 2022) decomposes a triangle mesh, so each object cloud is
first turned into a solid:

1. Completion as in `completion.py` ("extrude"), but per point instead of per hull:
   each denoised point is extruded along the object's horizontal viewing direction by
   the thickness T of the whole object, and for objects standing on the support plane
   every occupied cell is dropped to the plane. This is rasterised into an occupancy
   grid aligned with the plane (`coacd_voxel_m`), closed morphologically (one voxel) and
   hole-filled, and widened by the silhouette growth.
2. The boundary faces between occupied and empty voxels form a closed, consistently
   oriented (watertight) surface; `check_closed` verifies every directed edge has its
   reverse before CoACD sees it (CoACD's own manifold preprocessing handles the edges
   where voxels touch diagonally).
3. CoACD runs seeded and silenced in a spawned subprocess (Open3D and OpenMP objects
   do not survive fork; a segfault in CoACD on a bad mesh kills the child, not the
   caller, and becomes a DataError naming the object).
4. Each CoACD part becomes a hull through `hullops.bounded_hull` (margin, vertex cap).
"""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
import time

import numpy as np
from scipy import ndimage

from .camera import Camera
from .completion import complete_points
from .errors import DataError
from .hullops import bounded_hull
from .hulls import Hull
from .pieces import Decomposition, denoise

# grid cap: a 0.5 m object at 5 mm is 100^3 = 1e6 cells; beyond that the voxel grows
_MAX_CELLS = 2_000_000


def _frame(support_plane: np.ndarray | None, view_dir: np.ndarray) -> np.ndarray:
    """(3, 3) rows (dir, across, up): plane-aligned axes, dir = horizontal view."""
    up = (
        np.array([0.0, 0.0, 1.0])
        if support_plane is None
        else np.asarray(support_plane[:3])
    )
    up = up / np.linalg.norm(up)
    d = view_dir - (view_dir @ up) * up
    if np.linalg.norm(d) < 1e-6:
        d = np.cross(up, [1.0, 0.0, 0.0])
        if np.linalg.norm(d) < 1e-6:
            d = np.cross(up, [0.0, 1.0, 0.0])
    d = d / np.linalg.norm(d)
    return np.vstack([d, np.cross(up, d), up])


def voxel_surface(occ: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Closed outward surface of an occupancy grid: (k, 3) lattice vertices, (m, 3) faces.

    Vertices are integer lattice corners (voxel (i, j, k) spans [i, i+1] x ...). Each
    face between an occupied and an empty voxel becomes two triangles, counter-clockwise
    seen from the empty side.
    """
    pad = np.pad(occ.astype(bool), 1)
    quads = []
    # corner offsets of the face square of a voxel on its +axis side, CCW seen from +axis
    sq = {
        0: np.array([[1, 0, 0], [1, 1, 0], [1, 1, 1], [1, 0, 1]]),
        1: np.array([[0, 1, 0], [0, 1, 1], [1, 1, 1], [1, 1, 0]]),
        2: np.array([[0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]]),
    }
    for ax in range(3):
        nxt = np.roll(pad, -1, axis=ax)
        prv = np.roll(pad, 1, axis=ax)
        pos = np.argwhere(pad & ~nxt)  # face on the +ax side
        neg = np.argwhere(pad & ~prv)  # face on the -ax side
        base = sq[ax]
        if len(pos):
            quads.append(pos[:, None, :] + base[None, :, :])
        if len(neg):
            shift = np.zeros(3, dtype=np.int64)
            shift[ax] = -1
            quads.append(neg[:, None, :] + (base + shift)[None, ::-1, :])
    if not quads:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    q = np.concatenate(quads)  # (nq, 4, 3)
    flat = q.reshape(-1, 3)
    uniq, inv = np.unique(flat, axis=0, return_inverse=True)
    idx = inv.reshape(-1, 4)
    faces = np.vstack([idx[:, [0, 1, 2]], idx[:, [0, 2, 3]]]).astype(np.int64)
    return (uniq - 1).astype(np.float64), faces  # undo the padding


def _taubin(vertices: np.ndarray, faces: np.ndarray, iterations: int) -> np.ndarray:
    """Taubin (lambda/mu) smoothing: removes the voxel staircase, which CoACD would
    otherwise read as concavity, without the shrinkage of plain Laplacian smoothing.
    Moves vertices only, so the surface stays closed."""
    if iterations <= 0:
        return vertices
    import trimesh

    tm = trimesh.Trimesh(vertices, faces, process=False)
    trimesh.smoothing.filter_taubin(tm, lamb=0.5, nu=0.53, iterations=int(iterations))
    return np.asarray(tm.vertices, dtype=np.float64)


def check_closed(faces: np.ndarray) -> bool:
    """True when every directed edge (a, b) of the triangles has a matching (b, a)."""
    f = np.asarray(faces, dtype=np.int64)
    if len(f) == 0:
        return False
    e = np.vstack([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    n = int(f.max()) + 1
    fwd = np.sort(e[:, 0] * n + e[:, 1])
    rev = np.sort(e[:, 1] * n + e[:, 0])
    return bool(np.array_equal(fwd, rev))


def object_mesh(
    points: np.ndarray,
    camera: Camera,
    support_plane: np.ndarray | None,
    config,
) -> tuple[np.ndarray, np.ndarray, dict]:
    """Watertight mesh (world vertices, faces) of one completed object, plus meta."""

    pts = denoise(
        np.asarray(points, dtype=np.float64), config.denoise_k, camera.center_world
    )
    eye = camera.center_world
    z = (pts - eye) @ camera.camera2world[:3, 2]
    pixel_m = float(np.median(z)) / camera.fx
    base = None
    if support_plane is not None:
        base = float((pts @ support_plane[:3]).min() + support_plane[3])
    # T, growth and drop rule exactly as for a wcseg part made of the whole object
    _, info = complete_points(
        pts, eye, support_plane, config.completion_params(), pixel_m, base_height_m=base
    )
    view = pts.mean(axis=0) - eye
    rot = _frame(support_plane, view / np.linalg.norm(view))
    if support_plane is not None:
        origin = -support_plane[3] * np.asarray(support_plane[:3])  # a point on the plane
    else:
        origin = np.zeros(3)
    q = (pts - origin) @ rot.T  # (dir, across, up)
    t = info["completion_thickness_m"] if config.completion != "none" else 0.0
    g = info.get("silhouette_growth_m", 0.0)
    vox = float(config.coacd_voxel_m)
    steps = np.arange(0.0, t + 1e-12, vox / 2.0) if t > 0 else np.zeros(1)
    ext = (q[:, None, :] + steps[None, :, None] * np.array([1.0, 0.0, 0.0])).reshape(
        -1, 3
    )
    lo = ext.min(axis=0) - np.array([0.0, g, 0.0]) - 2 * vox
    hi = ext.max(axis=0) + np.array([0.0, g, g]) + 2 * vox
    dropped = bool(info.get("completion_dropped_to_plane", False))
    if dropped:
        lo[2] = -config.ground_below_m
    while np.prod(np.ceil((hi - lo) / vox)) > _MAX_CELLS:
        vox *= 1.25
    shape = np.ceil((hi - lo) / vox).astype(np.int64)
    occ = np.zeros(tuple(shape), dtype=bool)
    ijk = np.clip(np.floor((ext - lo) / vox).astype(np.int64), 0, shape - 1)
    occ[ijk[:, 0], ijk[:, 1], ijk[:, 2]] = True
    occ = ndimage.binary_closing(occ, structure=np.ones((3, 3, 3)), iterations=1) | occ
    grow = int(np.ceil(g / vox))
    if grow > 0:  # silhouette growth across the view and upward
        occ = ndimage.binary_dilation(occ, structure=np.ones((1, 3, 1)), iterations=grow)
        up = np.zeros((1, 1, 3), dtype=bool)
        up[0, 0, :2] = True  # a cell also fills the one above it
        occ = ndimage.binary_dilation(occ, structure=up, iterations=grow)
    if dropped:  # everything under an occupied cell down to the plane
        occ = np.flip(np.logical_or.accumulate(np.flip(occ, axis=2), axis=2), axis=2)
    occ = ndimage.binary_fill_holes(occ)
    lab, n = ndimage.label(occ)
    if n > 1:  # keep the largest solid; specks would become phantom parts
        sizes = np.bincount(lab.ravel())[1:]
        occ = lab == (1 + int(np.argmax(sizes)))
    v, f = voxel_surface(occ)
    if not check_closed(f):
        raise DataError("coacd: voxel mesh of the object is not closed (internal error)")
    world = (lo + v * vox) @ rot + origin
    world = _taubin(world, f, config.coacd_smooth_iterations)
    meta = dict(info)
    meta["mesh_voxel_m"] = vox
    meta["mesh_watertight"] = True
    return world, f, meta


def _coacd_worker(conn, meshes, params: dict) -> None:  # runs in the spawned child
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)  # CoACD's C++ logger writes to stdout: keep the caller's clean
    import coacd

    coacd.set_log_level("error")
    for i, (v, f) in enumerate(meshes):
        conn.send(("start", i))
        parts = coacd.run_coacd(coacd.Mesh(v, f), **params)
        conn.send(("parts", i, [(np.asarray(pv), np.asarray(pf)) for pv, pf in parts]))
    conn.send(("done",))
    conn.close()


def _crash_worker(conn, meshes, params: dict) -> None:  # for tests of the guard
    conn.send(("start", 0))
    os.kill(os.getpid(), signal.SIGSEGV)


def run_coacd_guarded(
    meshes: list[tuple[np.ndarray, np.ndarray]],
    params: dict,
    timeout_s: float,
    worker=_coacd_worker,
) -> list[list[tuple[np.ndarray, np.ndarray]]]:
    """CoACD on each mesh in a spawned subprocess; crash or timeout -> DataError."""
    ctx = mp.get_context("spawn")
    parent, child = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=worker, args=(child, meshes, params), daemon=True)
    proc.start()
    child.close()
    out: list = [None] * len(meshes)
    current = -1
    deadline = time.monotonic() + timeout_s
    from . import progress

    bar_cm = progress.task("coacd", total=len(meshes), unit="object")
    bar = bar_cm.__enter__()  # closed in the `finally` below
    try:
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                raise DataError(
                    f"coacd: timed out after {timeout_s:.0f} s on object {current} "
                    "(raise coacd_timeout_s or the threshold)"
                )
            msg = None
            if parent.poll(min(left, 0.5)):
                try:
                    msg = parent.recv()
                except EOFError:  # the child closed its end: it exited or died
                    proc.join(timeout=5)
            if msg is None:
                if proc.is_alive():
                    continue
                code = proc.exitcode
                sig = ""
                if code is not None and code < 0:
                    sig = f" ({signal.Signals(-code).name})"
                raise DataError(
                    f"coacd: crashed{sig} on object {current}'s mesh "
                    f"(exit code {code}); try --method wcseg or a larger "
                    "--coacd-threshold"
                )
            if msg[0] == "start":
                current = msg[1]
            elif msg[0] == "parts":
                out[msg[1]] = msg[2]
                bar.update(1)
            elif msg[0] == "done":
                break
    finally:
        bar_cm.__exit__(None, None, None)
        if proc.is_alive():
            proc.kill()
        proc.join(timeout=5)
        parent.close()
    return out


def coacd_objects(
    objects, camera: Camera, support_plane, config, rng: np.random.Generator
):
    """The "coacd" method of `segment.decompose_objects_labeled` (same result type)."""

    seed = int(rng.integers(2**31 - 1))
    params = {
        "threshold": float(config.coacd_threshold),
        "max_convex_hull": int(config.max_hulls),
        "preprocess_mode": "auto",
        "seed": seed,
    }
    todo, metas, skipped = [], [], []
    labels: dict[int, np.ndarray] = {}
    objs = sorted(objects, key=lambda o: o.object)
    for obj in objs:
        if len(obj.points_world) < config.min_object_points:
            skipped.append(
                f"object {obj.object}: {len(obj.points_world)} points < min_object_points"
            )
            labels[obj.object] = -np.ones(len(obj.points_world), dtype=np.int64)
            continue
        v, f, meta = object_mesh(obj.points_world, camera, support_plane, config)
        todo.append((obj, v, f))
        metas.append(meta)
    results = run_coacd_guarded(
        [(v, f) for _, v, f in todo], params, config.coacd_timeout_s
    )
    hulls: list[Hull] = []
    for (obj, _, _), meta, parts in zip(todo, metas, results, strict=True):
        cand = []
        for pv, _pf in parts or []:
            if len(pv) >= 4:
                cand.append(np.asarray(pv, dtype=np.float64))
        if not cand:
            skipped.append(f"object {obj.object}: coacd returned no part")
            labels[obj.object] = -np.ones(len(obj.points_world), dtype=np.int64)
            continue
        # point labels: the part whose hull is nearest (max plane distance smallest)
        raw_hulls = []
        for i, pv in enumerate(cand):
            try:
                raw_hulls.append(
                    (i, bounded_hull(pv, "tmp", obj.object, max_vertices=10**6))
                )
            except DataError as exc:
                skipped.append(f"object {obj.object} coacd part {i}: {exc}")
        if not raw_hulls:
            labels[obj.object] = -np.ones(len(obj.points_world), dtype=np.int64)
            continue
        dist = np.stack([h.signed_distance_bound(obj.points_world) for _, h in raw_hulls])
        raw = np.argmin(dist, axis=0).astype(np.int64)
        # parts that hold no observed point are completion volume only (behind the
        # object): fold each into the part with the nearest centroid, so it stays covered
        # without becoming a separate piece that touches nothing that was seen
        used = np.bincount(raw, minlength=len(raw_hulls)) > 0
        cent0 = np.array([h.centroid for _, h in raw_hulls])
        for i in np.flatnonzero(~used):
            j = int(
                np.flatnonzero(used)[
                    np.argmin(np.linalg.norm(cent0[used] - cent0[i], axis=1))
                ]
            )
            cand[raw_hulls[j][0]] = np.vstack(
                [cand[raw_hulls[j][0]], cand[raw_hulls[i][0]]]
            )
        keep = np.flatnonzero(used)
        remap = -np.ones(len(raw_hulls), dtype=np.int64)
        remap[keep] = np.arange(len(keep))
        raw = remap[raw]
        raw_hulls = [raw_hulls[i] for i in keep]
        cent = np.array([h.centroid for _, h in raw_hulls])
        up = (
            np.array([0, 0, 1.0])
            if support_plane is None
            else np.asarray(support_plane[:3])
        )
        order = np.lexsort((np.arange(len(raw_hulls)), np.round(cent @ up, 6)))
        rank = np.argsort(order)  # inverse permutation
        lab = rank[raw]
        for k, j in enumerate(order):
            pv = cand[raw_hulls[j][0]]
            sel = lab == k
            pix = obj.pixel_index[sel]
            m = {
                "method": "coacd",
                "margin_m": float(config.margin_m),
                "max_vertices": int(config.max_vertices),
                "part": int(k),
                "n_pixels": int(np.count_nonzero(pix >= 0)),
                "organised": bool(np.any(obj.pixel_index >= 0)),
                "coacd_threshold": float(config.coacd_threshold),
                "coacd_seed": seed,
                "labels": "per-point labels: Decomposition.labels[object] == part",
            }
            m.update(meta)
            hulls.append(
                bounded_hull(
                    pv,
                    f"obj{obj.object}-p{k}",
                    obj.object,
                    margin_m=config.margin_m,
                    max_vertices=config.max_vertices,
                    n_points=int(sel.sum()),
                    meta=m,
                )
            )
        labels[obj.object] = lab
    return Decomposition(hulls, labels, skipped)
