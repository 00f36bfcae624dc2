"""Recorded depth sequences: find the frames of a folder in one of three layouts.

1. a folder of frame folders (each a frame folder as `scan-to-hulls` takes);
2. numbered depth/colour pairs with one `camera.json` beside them
   (`depth_000.png` + `color_000.png`, `000_depth.png`, or `depth/000.png` +
   `color/000.png`);
3. a TUM RGB-D sequence: `depth.txt` and `rgb.txt` (timestamp + file per line) or an
   associations file (`rgb_ts rgb_file depth_ts depth_file`), depth scale 5000. A
   `camera.json` in the folder wins; otherwise TUM's recommended default intrinsics
   (fx = fy = 525, cx = 319.5, cy = 239.5) are used.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from ..errors import DataError
from .images import COLOR_NAMES, DEPTH_NAMES

_IMG = (".png", ".tif", ".tiff", ".pgm")
_COL = (".png", ".jpg", ".jpeg", ".ppm")
TUM_CAMERA = {
    "width": 640,
    "height": 480,
    "fx": 525.0,
    "fy": 525.0,
    "cx": 319.5,
    "cy": 239.5,
    "depth_scale": 5000.0,
    "depth_trunc_m": 4.0,
}
TUM_MAX_DT_S = 0.02  # colour/depth association tolerance (TUM's associate.py default)


@dataclass(frozen=True)
class FrameSpec:
    """One frame of a sequence: id, files, and a camera dict for when `camera` is None."""

    frame_id: str
    depth: Path
    color: Path | None
    camera: Path | None
    camera_doc: dict | None = None


def _number(name: str) -> str | None:
    m = re.findall(r"\d+(?:\.\d+)?", name)
    return m[-1] if m else None


def _read_list(path: Path) -> list[tuple[float, str]]:
    out = []
    for ln, line in enumerate(
        path.read_text(encoding="utf-8", errors="replace").splitlines(), 1
    ):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        parts = line.split()
        try:
            out.append((float(parts[0]), parts[1]))
        except (ValueError, IndexError):
            raise DataError(
                f"{path}:{ln}: expected 'timestamp filename', got {line!r}"
            ) from None
    return out


def _tum(folder: Path) -> list[FrameSpec]:
    cam = folder / "camera.json"
    cam_path = cam if cam.is_file() else None
    doc = None if cam_path else dict(TUM_CAMERA)
    assoc = next((p for p in sorted(folder.glob("assoc*.txt"))), None)
    pairs: list[tuple[str, Path, Path | None]] = []
    if assoc is not None:
        for ln, line in enumerate(assoc.read_text(encoding="utf-8").splitlines(), 1):
            parts = line.split()
            if not parts or parts[0].startswith("#"):
                continue
            if len(parts) < 4:
                raise DataError(
                    f"{assoc}:{ln}: expected 'rgb_ts rgb_file depth_ts depth_file'"
                )
            pairs.append((parts[2], folder / parts[3], folder / parts[1]))
    else:
        depth = _read_list(folder / "depth.txt")
        rgb = _read_list(folder / "rgb.txt") if (folder / "rgb.txt").is_file() else []
        rgb_ts = [t for t, _ in rgb]
        for t, f in depth:
            col = None
            if rgb_ts:
                j = min(range(len(rgb_ts)), key=lambda i: abs(rgb_ts[i] - t))
                if abs(rgb_ts[j] - t) <= TUM_MAX_DT_S:
                    col = folder / rgb[j][1]
            pairs.append((f"{t:.6f}", folder / f, col))
    return [FrameSpec(fid, d, c, cam_path, doc) for fid, d, c in pairs]


def discover_frames(folder: str | Path) -> list[FrameSpec]:
    """The frames of a sequence folder, sorted by frame id; DataError if none."""
    folder = Path(folder)
    if not folder.is_dir():
        raise DataError(f"{folder}: sequence folder not found")
    if (folder / "depth.txt").is_file() or any(folder.glob("assoc*.txt")):
        frames = _tum(folder)
    else:
        subs = [
            p
            for p in sorted(folder.iterdir())
            if p.is_dir() and any((p / n).is_file() for n in DEPTH_NAMES)
        ]
        if subs:
            frames = []
            for p in subs:
                col = next((p / n for n in COLOR_NAMES if (p / n).is_file()), None)
                dep = next(p / n for n in DEPTH_NAMES if (p / n).is_file())
                cam = (
                    p / "camera.json"
                    if (p / "camera.json").is_file()
                    else folder / "camera.json"
                )
                frames.append(FrameSpec(p.name, dep, col, cam))
        else:
            frames = _numbered(folder)
    if not frames:
        raise DataError(
            f"{folder}: no frames found (expected frame folders, numbered "
            "depth/colour images with camera.json, or a TUM depth.txt)"
        )
    ids = [f.frame_id for f in frames]
    if len(set(ids)) != len(ids):
        raise DataError(f"{folder}: duplicate frame ids")
    return sorted(frames, key=lambda f: f.frame_id)


def _numbered(folder: Path) -> list[FrameSpec]:
    cam = folder / "camera.json"
    dirs = [folder / "depth", folder]
    out = []
    for d in dirs:
        if not d.is_dir():
            continue
        files = [
            p
            for p in sorted(d.iterdir())
            if p.suffix.lower() in _IMG
            and (d.name == "depth" or "depth" in p.stem.lower())
        ]
        for p in files:
            num = _number(p.stem)
            if num is None:
                continue
            col = None
            for cand in _colour_candidates(p, d):
                if cand.is_file():
                    col = cand
                    break
            out.append(FrameSpec(num, p, col, cam))
        if out:
            break
    if out and not cam.is_file():
        raise DataError(f"{folder}: numbered depth images need a camera.json beside them")
    return out


def _colour_candidates(depth: Path, d: Path) -> list[Path]:
    stem = depth.stem
    cands = []
    for word in ("color", "colour", "rgb"):
        s = re.sub("depth", word, stem, flags=re.IGNORECASE)
        for ext in _COL:
            cands.append(depth.with_name(s + ext))
            if d.name == "depth":
                cands.append(d.parent / word / (stem + ext))
    return cands
