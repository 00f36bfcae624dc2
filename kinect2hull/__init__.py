"""kinect2hull: depth frames to convex hulls, distances and velocity constraints."""

__version__ = "0.1.0"

from .api import load_hulls  # noqa: E402,F401

__all__ = ["__version__", "load_hulls"]
