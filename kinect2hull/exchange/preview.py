"""preview.png: the depth image with part labels, and a 3-D view of the cloud and hulls.

Headless (matplotlib Agg). Left panel: depth in grey with each labelled pixel tinted by
the colour of its hull; right panel: a subsample of the points and the hull faces,
seen from a fixed oblique angle, axes in metres (world frame). Same colours in both.
Planar obstacles (floor, walls, table tops) are drawn in the 3-D view as translucent
polygons coloured by kind, with their outline.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..hulls import Hull, PlanarObstacle
from .atomic import write_atomic

#: Colours of the planar obstacles by kind.
PLANE_COLORS = {
    "support": (0.55, 0.35, 0.15),
    "floor": (0.45, 0.45, 0.45),
    "wall": (0.25, 0.45, 0.75),
    "table": (0.75, 0.55, 0.25),
    "structure": (0.55, 0.25, 0.6),
}

_MAX_POINTS = 6000  # scatter subsample: enough to read shapes, fast to render


def _colors(n: int) -> np.ndarray:
    import matplotlib

    cmap = matplotlib.colormaps["tab20"]
    return np.array([cmap(i % 20) for i in range(max(n, 1))])[:, :3]


def write_preview(
    path: str | Path,
    depth_m: np.ndarray | None,
    labels: np.ndarray | None,
    points: np.ndarray | None,
    hulls: list[Hull],
    planes: tuple[PlanarObstacle, ...] | list[PlanarObstacle] = (),
) -> Path:
    """Write the preview picture atomically; returns `path`.

    depth_m : (h, w) metres (0 = none) or None. labels : (h, w) int index into `hulls`
    per pixel (-1 = none) or None. points : (n, 3) world points or None. planes :
    planar obstacles drawn as polygons.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    cols = _colors(len(hulls))
    has_img = depth_m is not None
    fig = plt.figure(figsize=(12 if has_img else 6.5, 5.2), dpi=100)
    if has_img:
        ax0 = fig.add_subplot(1, 2, 1)
        d = np.asarray(depth_m, dtype=np.float64)
        valid = d > 0
        lo, hi = np.percentile(d[valid], [2, 98]) if valid.any() else (0.0, 1.0)
        g = np.clip((d - lo) / max(hi - lo, 1e-9), 0, 1)
        rgb = np.repeat((1.0 - 0.8 * g)[..., None], 3, axis=2)
        rgb[~valid] = 0.0
        if labels is not None:
            lab = np.asarray(labels)
            m = lab >= 0
            rgb[m] = 0.35 * rgb[m] + 0.65 * cols[lab[m] % len(cols)]
        ax0.imshow(rgb, interpolation="nearest")
        ax0.set_title(f"depth + labels ({len(hulls)} hulls)")
        ax0.set_axis_off()
        ax = fig.add_subplot(1, 2, 2, projection="3d")
    else:
        ax = fig.add_subplot(1, 1, 1, projection="3d")
    allv = [h.vertices for h in hulls]
    if points is not None and len(points):
        p = np.asarray(points, dtype=np.float64)
        if len(p) > _MAX_POINTS:
            p = p[np.linspace(0, len(p) - 1, _MAX_POINTS).astype(np.int64)]
        ax.scatter(p[:, 0], p[:, 1], p[:, 2], s=0.3, c="k", alpha=0.4, depthshade=False)
        allv.append(p)
    # the view frames the objects (a room's floor or walls would shrink them to dots);
    # planes are drawn clipped to that box, those entirely outside it are counted
    if not allv:
        allv = [np.asarray(pl.polygon, dtype=np.float64).reshape(-1, 3) for pl in planes]
    lo = hi = None
    if allv:
        v = np.vstack(allv)
        lo, hi = v.min(axis=0), v.max(axis=0)
        mid, half = (lo + hi) / 2, max(float((hi - lo).max()) / 2 * 1.25, 0.05)
        lo, hi = mid - half, mid + half
    hidden_planes = 0
    for pl in planes:
        poly = np.asarray(pl.polygon, dtype=np.float64).reshape(-1, 3)
        if len(poly) < 3:
            continue
        if lo is not None:
            n = np.asarray(pl.normal, dtype=np.float64)
            centre = (lo + hi) / 2
            if abs(float(n @ centre + pl.offset)) > float(np.linalg.norm(hi - lo)) / 2:
                hidden_planes += 1
                continue
            poly = np.clip(poly, lo, hi)
        c = PLANE_COLORS.get(pl.kind, (0.5, 0.5, 0.5))
        ax.add_collection3d(
            Poly3DCollection(
                [poly], facecolor=(*c, 0.15), edgecolor=(*c, 0.9), linewidths=1.0
            )
        )
    for h, c in zip(hulls, cols, strict=False):
        tri = h.vertices[h.faces]
        ax.add_collection3d(
            Poly3DCollection(
                tri, facecolor=(*c, 0.35), edgecolor=(*c, 0.9), linewidths=0.3
            )
        )
    if lo is not None:
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_zlim(lo[2], hi[2])
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.view_init(elev=25, azim=-150)
    title = "cloud and hulls (world frame)"
    if len(planes):
        kinds = sorted({p.kind for p in planes})
        title += f"\n{len(planes)} planes: " + ", ".join(
            f"{sum(p.kind == k for p in planes)} {k}" for k in kinds
        )
        if hidden_planes:
            title += f" ({hidden_planes} outside this view)"
    ax.set_title(title)
    fig.tight_layout()

    def _save(tmp: Path) -> None:
        fig.savefig(tmp, format="png")

    try:
        return write_atomic(path, _save)
    finally:
        plt.close(fig)
