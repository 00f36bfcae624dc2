"""kinect2hull: depth frames to convex hulls, distances and velocity constraints."""

__version__ = "0.1.0"

from .api import (  # noqa: E402,F401
    Distances,
    HullsConfig,
    distances,
    hulls_from_depth,
    load_hulls,
    save_hulls,
)
from .hulls import Hull, HullSet  # noqa: E402,F401

__all__ = [
    "Distances",
    "Hull",
    "HullSet",
    "HullsConfig",
    "__version__",
    "control",
    "distances",
    "hulls_from_depth",
    "load_hulls",
    "save_hulls",
]


def __getattr__(name: str):
    # `kinect2hull.control` (the controllers' step functions) on first use, so that
    # `import kinect2hull` stays light (no numba kernels, no robot models).
    if name == "control":
        import importlib

        return importlib.import_module(".control", __name__)
    raise AttributeError(f"module 'kinect2hull' has no attribute {name!r}")
