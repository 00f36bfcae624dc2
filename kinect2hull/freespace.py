"""Seen-free space of one depth image: where the camera saw through, and how far a
completion may go before it enters it.

A Kinect pixel with a valid depth d says that the ray through it met nothing nearer
than d: every point on that ray at depth z < d - band is empty ("seen free"). The band
is the sensor's noise, `tol_m + tol_sigma * sigma_z(z)` (sigma_z of Nguyen et al. 2012,
the same band as wcseg's line-of-sight test), and the depth image is first min-filtered
over `erode_px` pixels (`free_depth_image`), so a point a pixel or two beside an
object's silhouette is never called free because of silhouette rounding or mixed
pixels. Everything else is *unknown*: pixels without depth, points behind the measured
surface (the object's own back, or an occluder's shadow), points outside the image.
Hidden parts of objects may only lie in unknown space; completion (extrusion, drops to
the support, growth into occluded regions) is therefore clipped per point at the first
seen-free sample of its path (`FreeSpace.clip`). Paths that sweep sideways into occluded
space also stop on a *seen surface of something else* (a sample within the band of the
measured depth at a pixel that is not the object's own: the table next to an object's
foot, a neighbour's face), since a surface the camera sees is not hidden space, and at
pixels without depth outside the object's mask (mostly the IR projector's shadow: the
camera sees that background, it is just not lit; documented limit: an object standing
in another's projector shadow is not completed into it). Drops to the support ignore
both rules, as the support is where they end.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .camera import Camera
from .lineofsight import kinect_sigma_z_m


def _min_valid(depth_m: np.ndarray, r: int) -> tuple[np.ndarray, np.ndarray]:
    """(min, bad): the smallest *valid* depth within (2r+1)^2 pixels of each pixel
    (inf where there is none) as float32, and the (h, w) mask of pixels without a
    valid depth of their own (NaN, inf, 0 and negative: no return)."""
    import cv2

    d = np.asarray(depth_m, dtype=np.float32)
    bad = ~((d > 0) & (d < np.inf))
    big = d.copy()
    big[bad] = np.inf
    if r > 0:
        k = np.ones((2 * r + 1, 2 * r + 1), np.uint8)
        big = cv2.erode(big, k, borderType=cv2.BORDER_REPLICATE)
    return big, bad


def free_depth_image(depth_m: np.ndarray, erode_px: int) -> np.ndarray:
    """(h, w) float32: each valid pixel's depth replaced by the smallest *valid* depth
    within (2r+1)^2 pixels; 0 where the pixel itself has no depth (unknown).

    The min filter pulls an object's depth a few pixels over its silhouette (so a
    point just beside it is never free), but unlike `wcseg.free_space_image` a missing
    neighbour does not make a valid pixel unknown: Kinect frames have many isolated
    holes, and spreading them would leave the space in front of most surfaces unknown.
    """
    big, bad = _min_valid(depth_m, erode_px)
    big[bad] = 0.0
    return big


HOLE_EDGE_PX = 2
"""How far (pixels) a hole's nearest valid depth is looked for (`FreeSpace.near`): the
flying-pixel and edge filters take about one pixel off each side of a depth jump."""


def hole_near_image(raw: np.ndarray, r: int) -> np.ndarray:
    """(h, w) float32: `raw` where it has depth, elsewhere the smallest valid depth
    within (2r+1)^2 pixels (0 when there is none)."""
    big, bad = _min_valid(raw, r)
    out = np.asarray(raw, dtype=np.float32).copy()
    out[bad] = big[bad]
    out[~np.isfinite(out)] = 0.0
    return out


@dataclass(frozen=True)
class FreeSpace:
    """The seen-free space of one frame.

    depth : (h, w) float32 min-filtered depth in metres (0 = no return), the output of
        `free_depth_image`, camera (optical) frame depth z.
    camera : intrinsics and camera2world of the frame.
    tol_m, tol_sigma : the noise band `tol_m + tol_sigma * sigma_z(z)`, metres.
    """

    depth: np.ndarray
    camera: Camera
    tol_m: float
    tol_sigma: float
    raw: np.ndarray | None = None
    """(h, w) float32 unfiltered depth (metres) for the seen-surface test."""
    owner: np.ndarray | None = None
    """(h, w) int32 object id + 1 of each pixel (0 none), dilated over the object's
    sparse pixels; with `raw`, what `clip(owner_id=...)` calls its own surface."""

    @cached_property
    def near(self) -> np.ndarray:
        """(h, w) float32: the unfiltered depth (`raw`), with each pixel without depth
        given the nearest valid depth within `HOLE_EDGE_PX` pixels (0 if none).

        The edge filters remove the pixels of every depth jump, so the boundary between
        an occluder and the surface it hides is a seam of holes. A sweep behind the
        occluder (`clip` with `own_part`) treats such a hole as hidden by its nearer
        neighbour, instead of stopping at it; a wider hole (no depth over a patch, the
        projector's shadow) still stops it beyond `HOLE_EDGE_PX`."""
        if self.raw is None:
            return np.zeros((1, 1), np.float32)
        return hole_near_image(self.raw, HOLE_EDGE_PX)

    def _project(self, x: np.ndarray):
        cam = self.camera
        r = cam.camera2world[:3, :3]
        xc = (x - cam.camera2world[:3, 3]) @ r  # world -> optical frame (R^T (x - t))
        z = xc[:, 2]
        h, w = self.depth.shape
        zs = np.maximum(z, 1e-6)
        u = np.rint(cam.fx * xc[:, 0] / zs + cam.cx)
        v = np.rint(cam.fy * xc[:, 1] / zs + cam.cy)
        ok = (z > 1e-6) & (u >= 0) & (u < w) & (v >= 0) & (v < h)
        flat = (np.where(ok, v, 0.0) * w + np.where(ok, u, 0.0)).astype(np.int64)
        return z, ok, flat, self.band(z)

    def band(self, z: np.ndarray) -> np.ndarray:
        """The noise band at depths `z` (wcseg's): `tol_m + tol_sigma * sigma_z(z)`."""
        return self.tol_m + self.tol_sigma * kinect_sigma_z_m(z)

    def blocked(
        self,
        points_world: np.ndarray,
        owner_id: int | None,
        own_part: np.ndarray | None = None,
    ) -> np.ndarray:
        return self._classify(points_world, owner_id, own_part)[0]

    def _classify(
        self,
        points_world: np.ndarray,
        owner_id: int | None,
        own_part: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """(n,) bool: where a completion path must stop.

        Always at seen-free samples. With `owner_id` (object index) also on a seen
        surface not of that object and at pixels without depth outside its mask.
        With `own_part` ((h*w,) bool, the part's own dilated pixel mask) the pixels of
        the part count as its own (`clip` then treats the path as a sweep).
        """
        x = np.asarray(points_world, dtype=np.float64).reshape(-1, 3)
        z, ok, flat, band = self._project(x)
        d = self.depth.reshape(-1).take(flat).astype(np.float64)
        out = ok & (d > 0) & (d > z + band)
        if owner_id is None or self.raw is None or self.owner is None:
            return out, np.zeros(len(out), dtype=bool)
        dr = self.raw.reshape(-1).take(flat).astype(np.float64)
        mine = self.owner.reshape(-1).take(flat) == owner_id + 1
        if own_part is not None:
            # a sweep: beyond the part's own pixels it goes on only through space hidden
            # behind something nearer (an occluder), never over seen surfaces or holes
            mine = own_part.take(flat)
            dn = self.near.reshape(-1).take(flat).astype(np.float64)
            hidden = (dn > 0) & (dn < z - band)
            # (outside the image nothing is seen to hide anything: a sweep stops)
            return out | ~ok | (~mine & ~hidden), ok & mine
        out |= ok & (dr > 0) & (np.abs(dr - z) <= band) & ~mine
        # a pixel without depth beside an object is mostly the IR projector's shadow
        # on the background (the camera sees that surface, unlit): no path enters it
        out |= ok & (dr <= 0) & ~mine
        return out, ok & mine

    def part_mask(
        self, pixels: np.ndarray, depth_m: np.ndarray | None = None
    ) -> np.ndarray:
        """(h*w,) bool: a part's own pixels for its sweeps (`clip` with `own_part`):
        `pixel_mask` of its `pixels`, without the pixels that show a surface nearer
        than the part's nearest point (`depth_m`: its points' depths along the optical
        axis; None keeps the whole closed mask) by more than the noise band.

        The mask is closed over the sparse (downsampled) pixels, so beside an occluder
        it reaches over the occluder's edge. There the pixel shows the occluder, not the
        part: a sweep that counted it as the part's own would stop after its neutral
        steps (a cylinder whose front is hidden behind a box, seen only by part of its
        top, then stayed that part of its top), where it is in fact behind the occluder
        and goes on into its shadow."""
        cam = self.camera
        mask, box = _pixel_mask_box(pixels, cam.width, cam.height)
        if self.raw is None or depth_m is None or len(depth_m) == 0 or box is None:
            return mask
        z0 = float(np.min(depth_m))
        band = float(self.band(np.array([z0]))[0])
        v0, v1, u0, u1 = box  # the mask is all inside its box
        d = self.raw.reshape(cam.height, cam.width)[v0:v1, u0:u1]
        crop = mask.reshape(cam.height, cam.width)[v0:v1, u0:u1]  # a view of mask
        crop[(d > 0) & (d < z0 - band)] = False
        return mask

    def hidden_by_other(self, points_world: np.ndarray, owner_id: int) -> np.ndarray:
        """(n,) bool: points behind a surface (unfiltered depth nearer by more than the
        band) that is not object `owner_id`'s (its `owner` pixels)."""
        x = np.asarray(points_world, dtype=np.float64).reshape(-1, 3)
        if self.raw is None or self.owner is None or len(x) == 0:
            return np.zeros(len(x), dtype=bool)
        z, ok, flat, band = self._project(x)
        dr = self.raw.reshape(-1).take(flat).astype(np.float64)
        other = self.owner.reshape(-1).take(flat) != owner_id + 1
        return ok & (dr > 0) & (dr < z - band) & other

    def free(self, points_world: np.ndarray) -> np.ndarray:
        """(n,) bool: world points the camera saw to be empty (beyond the band)."""
        return self.blocked(points_world, None)

    def free_unfiltered(self, points_world: np.ndarray) -> np.ndarray:
        """(n,) bool: as `free`, but against the unfiltered depth (`raw`, when given):
        a point just beside a silhouette, over the background, is free, as the
        benchmark's ground truth counts it."""
        x = np.asarray(points_world, dtype=np.float64).reshape(-1, 3)
        cam = self.camera
        # `_project`'s rotation in numpy, the rest per point compiled (same roundings)
        xc = (x - cam.camera2world[:3, 3]) @ cam.camera2world[:3, :3]
        k = self._kernel_images
        return _kernel().free_beyond(
            np.ascontiguousarray(xc),
            k["intr"],
            k["shape"],
            k["raw"] if self.raw is not None else k["depth"],
            k["tol"],
        )

    def free_unfiltered_reference(self, points_world: np.ndarray) -> np.ndarray:
        """`free_unfiltered` in numpy (`_project`): the kernel's reference."""
        depth = self.raw if self.raw is not None else self.depth
        x = np.asarray(points_world, dtype=np.float64).reshape(-1, 3)
        z, ok, flat, band = self._project(x)
        d = depth.reshape(-1).take(flat).astype(np.float64)
        return ok & (d > 0) & (d > z + band)

    def clip(
        self,
        starts: np.ndarray,
        ends: np.ndarray,
        step_m: float,
        owner_id: int | None = None,
        own_part: np.ndarray | None = None,
        max_steps: int = 96,
        neutral_steps: int = 3,
    ) -> np.ndarray:
        """(n, 3) end points of the segments starts -> ends cut before free space
        (and, with `owner_id` / `own_part`, where `blocked` says so).

        Each segment is sampled every ~`step_m` (at most `max_steps` samples, the same
        count for all segments of the call) and ends at its last sample before the
        first seen-free one (its start when the first sample is free already; its end
        when none is). One step of `step_m` is the resolution of the cut. Compiled
        (`_clip_kernel`, each path walked to its first blocked sample);
        `clip_reference` is the same in numpy.
        """
        ck = _kernel()
        a = np.ascontiguousarray(starts, dtype=np.float64).reshape(-1, 3)
        b = np.ascontiguousarray(ends, dtype=np.float64).reshape(-1, 3)
        if len(a) == 0:
            return b.copy()
        # `_paths`' sample count, the longest path measured in the kernel
        length = ck.longest_path(a, b)
        n = int(np.clip(np.ceil(length / max(step_m, 1e-6)), 1, max_steps))
        plain = owner_id is None or self.raw is None or self.owner is None
        mode = ck.MODE_FREE if plain else (
            ck.MODE_SWEEP if own_part is not None else ck.MODE_OWNER)  # fmt: skip
        k = self._kernel_images
        return ck.clip_ends(
            a,
            b,
            n,
            k["rot"],
            k["trans"],
            k["intr"],
            k["shape"],
            k["depth"],
            k["raw"],
            self._kernel_near if mode == ck.MODE_SWEEP else k["none_f32"],
            k["owner"],
            k["none_bool"] if own_part is None else _flat(own_part, np.bool_),
            -1 if owner_id is None else int(owner_id),
            k["tol"],
            mode,
            int(neutral_steps),
        )

    @cached_property
    def _kernel_images(self) -> dict:
        """The frame's arrays as `_clip_kernel` takes them (contiguous, flat, of its
        dtypes; a 1-element dummy for a missing image), made once per frame."""
        cam = self.camera
        c2w = np.asarray(cam.camera2world, np.float64)
        return {
            "rot": np.ascontiguousarray(c2w[:3, :3]),
            "trans": np.ascontiguousarray(c2w[:3, 3]),
            "intr": np.array([cam.fx, cam.fy, cam.cx, cam.cy], np.float64),
            "shape": np.array(self.depth.shape, np.int64),
            "depth": _flat(self.depth, np.float32),
            "raw": _flat(self.raw, np.float32),
            "owner": _flat(self.owner, np.int32),
            "tol": np.array([self.tol_m, self.tol_sigma], np.float64),
            "none_f32": _flat(None, np.float32),
            "none_bool": _flat(None, np.bool_),
        }

    @cached_property
    def _kernel_near(self) -> np.ndarray:
        """`near` flat for the kernel (sweeps only; made on the first sweep)."""
        return _flat(self.near, np.float32)

    def clip_reference(
        self,
        starts: np.ndarray,
        ends: np.ndarray,
        step_m: float,
        owner_id: int | None = None,
        own_part: np.ndarray | None = None,
        max_steps: int = 96,
        neutral_steps: int = 3,
    ) -> np.ndarray:
        """`clip` in numpy, every sample of every path at once (the compiled kernel's
        reference, tests/test_freespace.py)."""
        a, b, n = _paths(starts, ends, step_m, max_steps)
        if len(a) == 0:
            return b.copy()
        t = np.arange(1, n + 1, dtype=np.float64) / n
        keep = np.ones(len(a))
        rows = np.arange(len(a))
        if own_part is not None:
            # only points that leave their own pixels within the neutral samples can
            # sweep: test those samples for every path first, the rest only for them
            m = min(n, neutral_steps + 1)
            x = a[:, None, :] + t[None, :m, None] * (b - a)[:, None, :]
            blk, mine = self._classify(x.reshape(-1, 3), owner_id, own_part)
            leaves = (~mine.reshape(len(a), m)).any(axis=1)
            keep[~leaves] = 0.0
            rows = np.flatnonzero(leaves)
        if len(rows):
            a_, b_ = a[rows], b[rows]
            x = a_[:, None, :] + t[None, :, None] * (b_ - a_)[:, None, :]
            blk, mine = self._classify(x.reshape(-1, 3), owner_id, own_part)
            free = blk.reshape(len(rows), n)
            stay = np.zeros(len(rows), dtype=bool)
            if own_part is not None:
                inside = mine.reshape(len(rows), n)
                free |= inside & (np.arange(n) >= neutral_steps)[None, :]
                first_block = np.where(free.any(axis=1), np.argmax(free, axis=1), n)
                # a sweep that never got behind an occluder does not move at all
                occluded = ~free & ~inside
                reached = np.where(occluded.any(axis=1), np.argmax(occluded, axis=1), n)
                stay = reached >= first_block
            first = np.where(free.any(axis=1), np.argmax(free, axis=1), n)
            k = np.where(first > 0, t[np.maximum(first - 1, 0)], 0.0)
            k[stay] = 0.0
            keep[rows] = k
        return a + keep[:, None] * (b - a)


def _flat(x, dtype) -> np.ndarray:
    """A contiguous 1-D array of `x` in `dtype` for the kernel (1 dummy if None)."""
    if x is None:
        return np.zeros(1, dtype)
    return np.ascontiguousarray(x, dtype).reshape(-1)


def _kernel():
    """The compiled kernels (numba is imported on the first clip, not with the
    module)."""
    from . import _clip_kernel

    return _clip_kernel


def _paths(starts, ends, step_m: float, max_steps: int):
    """(a, b, n): the segments as (m, 3) float64 and the samples per segment (one per
    ~`step_m` of the longest, 1 to `max_steps`)."""
    a = np.asarray(starts, dtype=np.float64).reshape(-1, 3)
    b = np.asarray(ends, dtype=np.float64).reshape(-1, 3)
    if len(a) == 0:
        return a, b, 0
    length = float(np.linalg.norm(b - a, axis=1).max())
    return a, b, int(np.clip(np.ceil(length / max(step_m, 1e-6)), 1, max_steps))


def owner_image(objects, width: int, height: int) -> np.ndarray:
    """(height, width) int32: object index + 1 of each pixel (0 none); `objects` are
    `segment.ObjectCloud`s (their `object` index and flat `pixel_index`).

    Object clouds are voxel-downsampled, so their pixels are sparse (about one per 2x2
    block at 1 m); a 5x5 maximum filter closes the mask (and widens it by two pixels,
    inside the free-space test's own min-filter band).
    """
    import cv2

    img = np.zeros(width * height, dtype=np.float32)
    for obj in objects:
        pix = obj.pixel_index[(obj.pixel_index >= 0) & (obj.pixel_index < img.size)]
        img[pix] = obj.object + 1
    img = cv2.dilate(img.reshape(height, width), np.ones((5, 5), np.uint8))
    return img.astype(np.int32)


def pixel_mask(
    pixels: np.ndarray, width: int, height: int, grow_px: int = 2
) -> np.ndarray:
    """(height * width,) bool: the pixels of a (voxel-downsampled, so sparse) point set,
    closed by a (2 grow_px + 1)^2 maximum filter on its bounding box."""
    return _pixel_mask_box(pixels, width, height, grow_px)[0]


def _pixel_mask_box(
    pixels: np.ndarray, width: int, height: int, grow_px: int = 2
) -> tuple[np.ndarray, tuple[int, int, int, int] | None]:
    """`pixel_mask` and the box (v0, v1, u0, u1) of the image it set (None: empty)."""
    import cv2

    out = np.zeros(width * height, dtype=bool)
    pix = np.asarray(pixels, dtype=np.int64)
    pix = pix[(pix >= 0) & (pix < out.size)]
    if len(pix) == 0:
        return out, None
    v, u = np.divmod(pix, width)
    v0, v1 = max(int(v.min()) - grow_px, 0), min(int(v.max()) + grow_px + 1, height)
    u0, u1 = max(int(u.min()) - grow_px, 0), min(int(u.max()) + grow_px + 1, width)
    crop = np.zeros((v1 - v0, u1 - u0), np.uint8)
    crop[v - v0, u - u0] = 1
    k = np.ones((2 * grow_px + 1, 2 * grow_px + 1), np.uint8)
    crop = cv2.dilate(crop, k)
    img = out.reshape(height, width)
    img[v0:v1, u0:u1] = crop.astype(bool)
    return out, (v0, v1, u0, u1)
