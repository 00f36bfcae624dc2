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
from .validate import check_known_keys, did_you_mean

_TABLES = ("input", "output", "ingest", "filter", "segment", "replay")
_INPUT_KEYS = ("frame", "cloud", "depth", "color", "camera")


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
    except (OSError, tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path}: not valid TOML ({exc})") from None
    check_known_keys(doc, _TABLES, str(path))
    for name, table in doc.items():
        if not isinstance(table, dict):
            raise ConfigError(f"{path} [{name}]: expected a table, got {table!r}")
    inp = doc.get("input", {})
    check_known_keys(inp, _INPUT_KEYS, f"{path} [input]")
    for k, v in inp.items():
        if not isinstance(v, str) or not v:
            raise ConfigError(f"{path} [input] {k}: must be a path string, got {v!r}")
    if not ({"frame", "cloud", "depth"} & set(inp)):
        raise ConfigError(f"{path}: [input] needs frame, cloud or depth+camera")
    if len({"frame", "cloud", "depth"} & set(inp)) > 1:
        raise ConfigError(f"{path} [input]: give only one of frame, cloud, depth")
    out = doc.get("output", {})
    check_known_keys(out, ("dir", "formats", "preview"), f"{path} [output]")
    if not isinstance(out.get("dir", "x"), str) or not out.get("dir", "x"):
        raise ConfigError(f"{path} [output] dir: must be a path string")
    if not isinstance(out.get("preview", True), bool):
        raise ConfigError(
            f"{path} [output] preview: must be true or false, got {out['preview']!r}"
        )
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
        extra=(
            {"replay": check_replay_table(doc["replay"], f"{path} [replay]")}
            if "replay" in doc
            else {}
        ),
    )


REPLAY_KEYS = ("demo", "controllers", "gifs")


def check_replay_table(table: Any, where: str) -> dict[str, Any]:
    """The [replay] table checked before any work: {"demo", "controllers" (tuple),
    "gifs"} with only the keys given; ConfigError naming the key otherwise."""
    from .control import CONTROLLERS
    from .replay_stage import DEMOS

    if not isinstance(table, dict):
        raise ConfigError(f"{where}: expected a table, got {table!r}")
    check_known_keys(table, REPLAY_KEYS, where)
    out: dict[str, Any] = {}
    if "demo" in table:
        demo = table["demo"]
        if demo not in DEMOS:
            raise ConfigError(
                f"{where} demo: unknown {demo!r}{did_you_mean(demo, DEMOS)}; "
                f"known: {', '.join(DEMOS)}"
            )
        out["demo"] = demo
    if "controllers" in table:
        ctrl = table["controllers"]
        if not isinstance(ctrl, list) or not ctrl:
            raise ConfigError(
                f"{where} controllers: must be a non-empty list of names, got {ctrl!r}"
            )
        for c in ctrl:
            if not isinstance(c, str) or c not in CONTROLLERS:
                raise ConfigError(
                    f"{where} controllers: unknown {c!r}{did_you_mean(c, CONTROLLERS)}; "
                    f"known: {', '.join(CONTROLLERS)}"
                )
        out["controllers"] = tuple(ctrl)
    if "gifs" in table:
        valid = ("all", "none", *CONTROLLERS)
        if table["gifs"] not in valid:
            raise ConfigError(
                f"{where} gifs: must be one of {', '.join(valid)}, got {table['gifs']!r}"
            )
        out["gifs"] = table["gifs"]
    return out
