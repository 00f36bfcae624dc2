"""Python API for other programs: load a hull set written by kinect2hull.

```
import kinect2hull
hulls = kinect2hull.load_hulls("out/demo/hulls.json")   # list[kinect2hull.hulls.Hull]
inside = hulls[0].contains(points)                      # plane test, world frame, metres
```
"""

from __future__ import annotations

from pathlib import Path

from .errors import DataError
from .hulls import Hull


def load_hulls(path: str | Path) -> list[Hull]:
    """The hulls of a hulls.json file, or of the hulls.json inside a result folder.

    Each `Hull` has vertices (k, 3), outward faces (m, 3), deduplicated planes (p, 4)
    with `n . x + d <= 0` inside, centroid, volume and provenance `meta` (method,
    completion, margin). World frame, metres. Raises DataError on unreadable files.
    """
    from .exchange.hulls_json import read_hulls

    p = Path(path)
    if p.is_dir():
        p = p / "hulls.json"
        if not p.is_file():
            raise DataError(f"{path}: folder holds no hulls.json")
    hulls, _ = read_hulls(p)
    return hulls
