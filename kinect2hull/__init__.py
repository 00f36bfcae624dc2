"""kinect2hull: depth frames to convex hulls, distances and velocity constraints."""

__version__ = "0.1.0"

# The public names are imported on first use (PEP 562), so `import kinect2hull` and
# `kinect2hull --help` do not load scipy, Open3D or numba: name -> defining module.
_LAZY = {
    "Distances": ".api",
    "HullsConfig": ".api",
    "distances": ".api",
    "hulls_from_depth": ".api",
    "load_hulls": ".api",
    "save_hulls": ".api",
    "Hull": ".hulls",
    "HullSet": ".hulls",
}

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
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(_LAZY[name], __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'kinect2hull' has no attribute {name!r}")
