"""Run manifests: what went in (with sha256), the resolved config, seed, versions,
per-stage timings and counts. Pure bookkeeping; the writer is exchange.atomic."""

from __future__ import annotations

import hashlib
import platform
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any

from . import __version__

SCHEMA = "kinect2hull.manifest/1"
_PACKAGES = (
    "numpy",
    "scipy",
    "open3d-cpu",
    "open3d",
    "trimesh",
    "coacd",
    "python-fcl",
    "click",
)


def sha256_file(path: str | Path) -> str:
    """Hex sha256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def package_versions() -> dict[str, str]:
    """Versions of kinect2hull and the libraries that shape its results."""
    out = {"kinect2hull": __version__, "python": platform.python_version()}
    for name in _PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            continue
    return out


@dataclass
class Manifest:
    """Accumulates a run's record; `to_dict` gives the manifest.json document."""

    command: str
    seed: int
    inputs: list[dict[str, Any]] = field(default_factory=list)
    config: dict[str, Any] = field(default_factory=dict)
    stages: list[dict[str, Any]] = field(default_factory=list)
    outputs: list[str] = field(default_factory=list)

    def add_input(self, role: str, path: str | Path) -> None:
        p = Path(path)
        self.inputs.append(
            {
                "role": role,
                "path": str(p),
                "bytes": p.stat().st_size,
                "sha256": sha256_file(p),
            }
        )

    @contextmanager
    def stage(self, name: str):
        """Time a stage; the body fills the yielded dict with counts."""
        rec: dict[str, Any] = {"name": name}
        t0 = time.perf_counter()
        try:
            yield rec
        finally:
            rec["seconds"] = round(time.perf_counter() - t0, 6)
            self.stages.append(rec)

    def to_dict(self) -> dict[str, Any]:
        return {
            "schema": SCHEMA,
            "command": self.command,
            "seed": self.seed,
            "inputs": self.inputs,
            "config": self.config,
            "versions": package_versions(),
            "stages": self.stages,
            "outputs": sorted(self.outputs),
        }
