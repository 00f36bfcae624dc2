"""TOML pipeline recipes (`pipelines/*.toml`) mapped onto the frozen stage configs.

```toml
[input]            # one of: frame = "folder" | cloud = "x.pcd" | depth/color/camera
frame = "data/sample_scans/box_bottle"
[output]
dir = "out/demo"
formats = ["obj", "mjcf"]     # extra exports next to hulls.json (optional)
preview = true
[ingest]  ...IngestConfig fields...
[filter]  ...FilterConfig fields...
[segment] ...SegmentConfig fields...
```
Relative paths are resolved against the folder the command runs in.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .config import FilterConfig, IngestConfig, config_from_mapping
from .errors import ConfigError

_TABLES = ("input", "output", "ingest", "filter", "segment", "replay")


@dataclass(frozen=True)
class Recipe:
    """A parsed recipe: inputs, output folder, and the stage configs."""

    name: str
    input: dict[str, str]
    out_dir: Path
    formats: tuple[str, ...]
    preview: bool
    ingest: IngestConfig
    filter: FilterConfig
    segment: Any
    extra: dict[str, Any] = field(default_factory=dict)


def load_recipe(path: str | Path) -> Recipe:
    """Read and validate a recipe; ConfigError naming the file and the key."""
    from .segment import SegmentConfig

    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: recipe not found")
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path}: not valid TOML ({exc})") from None
    unknown = sorted(set(doc) - set(_TABLES))
    if unknown:
        raise ConfigError(
            f"{path}: unknown table(s) {', '.join(unknown)}; valid: {', '.join(_TABLES)}"
        )
    inp = doc.get("input", {})
    keys = set(inp) - {"frame", "cloud", "depth", "color", "camera"}
    if keys:
        raise ConfigError(f"{path} [input]: unknown key(s) {', '.join(sorted(keys))}")
    if not inp:
        raise ConfigError(f"{path}: [input] needs frame, cloud or depth+camera")
    out = doc.get("output", {})
    keys = set(out) - {"dir", "formats", "preview"}
    if keys:
        raise ConfigError(f"{path} [output]: unknown key(s) {', '.join(sorted(keys))}")
    formats = out.get("formats", [])
    if not isinstance(formats, list) or not all(isinstance(f, str) for f in formats):
        raise ConfigError(f"{path} [output]: formats must be a list of strings")
    from .exchange.mesh_formats import FORMATS

    bad = [f for f in formats if f not in FORMATS]
    if bad:  # before any work is done, not after the hulls are written
        raise ConfigError(
            f"{path} [output]: unknown format(s) {', '.join(bad)}; "
            f"valid: {', '.join(FORMATS)}"
        )
    return Recipe(
        name=path.stem,
        input={k: str(v) for k, v in inp.items()},
        out_dir=Path(out.get("dir", f"out/{path.stem}")),
        formats=tuple(formats),
        preview=bool(out.get("preview", True)),
        ingest=config_from_mapping(
            IngestConfig, doc.get("ingest", {}), f"{path} [ingest]"
        ),
        filter=config_from_mapping(
            FilterConfig, doc.get("filter", {}), f"{path} [filter]"
        ),
        segment=config_from_mapping(
            SegmentConfig, doc.get("segment", {}), f"{path} [segment]"
        ),
        extra={k: v for k, v in doc.items() if k == "replay"},
    )
