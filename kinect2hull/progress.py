"""Progress of long work, reported without printing from the library.

Library code wraps a loop in a task and advances it:

    with progress.task("coacd", total=len(meshes), unit="object") as bar:
        for ...:
            bar.update(1)

Nothing is shown unless a front end installed a sink (`set_sink`): the CLI installs a
tqdm bar on stderr (see `kinect2hull.cli.progress`). Only the outermost task of a
thread is shown, so a batch shows one bar, not one per frame and stage; nested tasks
(the CoACD runs inside a batch frame) are silent. Worker processes have no sink.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any, Protocol


class Bar(Protocol):
    """What a task yields: `update(n)` and `set_postfix_str(text)`."""

    def update(self, n: int = 1) -> Any: ...

    def set_postfix_str(self, s: str = "", refresh: bool = True) -> Any: ...

    def close(self) -> Any: ...


class _Null:
    def update(self, n: int = 1) -> None:
        return None

    def set_postfix_str(self, s: str = "", refresh: bool = True) -> None:
        return None

    def close(self) -> None:
        return None


SinkFactory = Callable[[str, "int | None", str], Bar]
_sink: SinkFactory | None = None
_depth = threading.local()


def set_sink(factory: SinkFactory | None) -> SinkFactory | None:
    """Install `factory(desc, total, unit) -> Bar` (None: no progress); returns the
    previous one."""
    global _sink
    old, _sink = _sink, factory
    return old


@contextmanager
def task(desc: str, total: int | None = None, unit: str = "it") -> Iterator[Bar]:
    """A unit of long work with `total` steps (None: unknown)."""
    depth = getattr(_depth, "n", 0)
    bar: Bar = _sink(desc, total, unit) if (_sink is not None and depth == 0) else _Null()
    _depth.n = depth + 1
    try:
        yield bar
    finally:
        _depth.n = depth
        bar.close()
